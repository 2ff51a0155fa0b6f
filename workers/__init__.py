"""Job functions (build dataset, train, cluster, fit utility, adapt) and the queue that runs them.

Jobs take IDs and call the same service layer as the HTTP routes (``alignav.store``), in ``alignav serve``'s
in-process consumers or in ``alignav worker`` processes on other machines.
"""
