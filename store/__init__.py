"""What lasts: recordings on disk, robot profiles, datasets, the metadata DB, the artifact store and the model
registry. The service layer here is what both the HTTP routes and the job workers call."""
