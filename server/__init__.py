"""The HTTP/WebSocket API (``alignav.server``): the FastAPI app, a router per resource, settings validated at
start-up, auth and metrics. The command line is ``alignav.cli``; the work itself is the service layer
(``alignav.store``) and the jobs (``alignav.workers``)."""
