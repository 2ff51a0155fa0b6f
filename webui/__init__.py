"""The viser operator UI: a client of the server's HTTP and WebSocket API."""
