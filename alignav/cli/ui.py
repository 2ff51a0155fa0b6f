"""``alignav ui``: the operator UI, a client of an alignav server."""

from __future__ import annotations

import argparse


def ui(args: argparse.Namespace) -> int:
    from alignav.webui.app import run
    return run(args.server, args.token, args.robot_token, args.host, args.port, args.robot, args.renderer,
               args.physics_hz, args.social_dir)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("ui", help="the operator UI (viser, in a browser): rank clusters, deploy, watch robots drive",
                       description="The operator UI, a client of an alignav server's HTTP/WebSocket API: rank a "
                       "model's terrain clusters (one click per cluster), follow the utility fit, preview costmaps, "
                       "deploy, review PATERN's adaptations, teach a route with a video (VOILA), drive the simulated robot among "
                       "people by hand to record a social demonstration, and watch every robot that streams to the server "
                       "(WS /v1/robots/watch) on its live costmap. It may start simulated robots ('alignav sim drive' "
                       "processes, stopped with the UI); they stream like any robot.")
    p.add_argument("--server", required=True, help="the alignav API, e.g. http://127.0.0.1:8000")
    p.add_argument("--token", required=True, help="an operator (or admin) token of that server")
    p.add_argument("--robot-token", help="token the simulated robots it starts stream with (robot role; default --token)")
    p.add_argument("--host", default="127.0.0.1", help="address the UI listens on (default loopback only)")
    p.add_argument("--port", type=int, default=8080, help="UI port (default 8080)")
    p.add_argument("--robot", action="append", default=[], metavar="WORLD",
                   help="start a simulated robot (alignav sim drive) in WORLD at launch (repeat for more; see "
                   "'alignav sim worlds')")
    p.add_argument("--renderer", default="auto", choices=("auto", "egl", "tiny"), help="the simulated robots' renderer")
    p.add_argument("--physics-hz", type=float, default=200.0,
                   help="simulated robots' physics rate (default 200; the benchmarks' 400 doubles its CPU time)")
    p.add_argument("--social-dir", default="runs/social-demos",
                   help="where the Demonstrate tab's teleoperated runs (bags) and their demonstration files go")
    p.set_defaults(func=ui)
