"""What lasts: recordings read from disk, robot profiles, datasets (and, later, the metadata DB,
artifact store and model registry). The service functions here are what HTTP routes and workers call."""
