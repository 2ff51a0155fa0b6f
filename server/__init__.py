"""The service's outer layer: the CLI now; the FastAPI app, routers and settings as the service issue lands."""
