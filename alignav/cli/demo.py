"""``alignav demo``: the main job, everything on one machine with embedded defaults."""

from __future__ import annotations

import argparse
from pathlib import Path


def demo(args: argparse.Namespace) -> int:
    from alignav.server.demo import run_demo
    return run_demo(Path(args.data_dir), port=args.port, ui_port=args.ui_port, world=args.world, robots=args.robots,
                    duration_s=args.duration, epochs=args.epochs, seed=args.seed, fresh=args.fresh,
                    exit_after_s=args.exit_after)


def register(sub: argparse._SubParsersAction) -> None:
    d = sub.add_parser("demo", help="the main job: API server + workers, operator UI and a simulated robot",
                       description="Start the API server (with job workers), make a first model through it on the "
                       "first run (record a simulated collection run, build its dataset, train STERLING, cluster, "
                       "a scripted first ranking, deploy), then simulated robots (alignav sim drive processes) driving by "
                       "/v1/stream and the operator UI that shows them. Prints the URLs; Ctrl-C stops everything. "
                       "Later runs reuse the model.")
    d.add_argument("--data-dir", default="runs/demo", help="everything the demo keeps (default runs/demo)")
    d.add_argument("--port", type=int, default=8000, help="API port (default 8000)")
    d.add_argument("--ui-port", type=int, default=8080, help="operator UI port (default 8080)")
    d.add_argument("--world", default="marble_detour", help="where the simulated robots drive (default marble_detour)")
    d.add_argument("--robots", type=int, default=1, help="simulated robots to start (default 1)")
    d.add_argument("--duration", type=float, default=60.0, help="sim seconds of the first recording (default 60)")
    d.add_argument("--seed", type=int, default=1, help="the first recording's seed (default 1)")
    d.add_argument("--epochs", type=int, default=15, help="STERLING epochs of the first model (default 15)")
    d.add_argument("--fresh", action="store_true", help="start over: delete the data directory first")
    d.add_argument("--exit-after", type=float, metavar="S", help="stop after S seconds (for tests)")
    d.set_defaults(func=demo)
