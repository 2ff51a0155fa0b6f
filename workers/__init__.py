"""Job functions (import recording, build dataset, train, cluster, fit utility, adapt) and queue wiring.

Jobs take IDs and call the same service functions as the HTTP routes (``store``); they land with the
service issue. Today the dataset builder runs from the CLI (``alignav dataset build``).
"""
