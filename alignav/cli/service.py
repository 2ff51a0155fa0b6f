"""``alignav serve`` and ``alignav worker``: the API and the job consumers. Neither imports the simulator,
the UI or the benchmarks."""

from __future__ import annotations

import argparse

from .common import add_store_args


def serve(args: argparse.Namespace) -> int:
    from alignav.server.serve import serve as run_server
    return run_server(args.host, args.port, data_dir=args.data_dir, queue_url=args.queue_url, db_url=args.db_url,
                      workers=args.workers)


def worker(args: argparse.Namespace) -> int:
    from alignav.server.serve import worker as run_worker
    return run_worker(args.threads, data_dir=args.data_dir, queue_url=args.queue_url, db_url=args.db_url)


def register(sub: argparse._SubParsersAction) -> None:
    sv = sub.add_parser("serve", help="the HTTP/WebSocket API (docs at /docs) with in-process job workers",
                        description="Serve the API. Tokens come from ALIGNAV_TOKENS (role:token,...; roles robot, "
                        "operator, admin); without it an admin token is made in DATA_DIR/admin.token.")
    sv.add_argument("--host", default="127.0.0.1", help="bind address (default loopback only)")
    sv.add_argument("--port", type=int, default=8000, help="default 8000")
    sv.add_argument("--workers", type=int, help="in-process job consumers (env ALIGNAV_WORKERS; default 1; "
                    "0 leaves jobs to 'alignav worker' processes)")
    add_store_args(sv)
    sv.set_defaults(func=serve)

    wk = sub.add_parser("worker", help="job consumers only: run on other machines against a shared queue and store",
                        description="Consume jobs (build dataset, train, cluster, fit utility) from the queue. Point "
                        "--data-dir at the artifact store the API uses, --db-url at its metadata DB.")
    wk.add_argument("--threads", type=int, default=1, help="jobs run at once by this process")
    add_store_args(wk)
    wk.set_defaults(func=worker)
