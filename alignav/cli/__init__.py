"""The ``alignav`` command line: one module per command group, each importing what it needs only when it
runs, so that ``alignav --help`` answers at once and ``alignav serve`` loads no simulator or UI.

    alignav sim worlds | show | record          the pybullet simulator and its worlds
    alignav bag info BAG                        topics, types, counts, rates of any ROS 1/2 bag
    alignav dataset build | show                STERLING datasets from bags
    alignav train sterling DATASET --out MODEL  self-supervised terrain representations
    alignav cluster MODEL DATASET               k-means clusters for the operator to rank
    alignav utility MODEL --ranking '[[2], [0, 3], [1]]'
    alignav bench foundation | representation | ipt | navigation | patern | planning | serving | live-view
    alignav serve [--host --port --data-dir]    the HTTP/WebSocket API with in-process job workers
    alignav worker [--data-dir --queue-url]     job consumers only (for other machines, e.g. on Redis)
    alignav ui --server URL --token T           the operator UI (viser, in a browser)
    alignav demo                                the main job: server, workers, UI and a simulated robot

Expected failures (bad files, bad specs) print one line ``error: ...`` and exit with status 2.
"""

from __future__ import annotations

import argparse
import logging
import sys

from alignav import __version__
from alignav.models.errors import AlignavError

from . import bench, data, demo, service, sim, social, training, ui

GROUPS = (sim, data, training, bench, service, ui, demo, social)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="alignav", formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__,
        description="Preference-aligned robot navigation (STERLING, PATERN): simulate and record, build terrain "
                    "datasets, train, cluster, rank, plan, serve, benchmark.")
    parser.add_argument("--version", action="version", version=f"alignav {__version__}")
    parser.add_argument("--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR"),
                        help="what the service and workers log to stderr (default INFO)")
    sub = parser.add_subparsers(dest="command", required=True)
    for group in GROUPS:
        group.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=args.log_level, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    if args.log_level != "DEBUG":  # httpx logs every request at INFO: a benchmark's clients would log thousands
        logging.getLogger("httpx").setLevel(logging.WARNING)
    try:
        return int(args.func(args) or 0)
    except (AlignavError, FileExistsError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
