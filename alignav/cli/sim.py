"""``alignav sim``: the pybullet simulator's worlds and recordings."""

from __future__ import annotations

import argparse
import json


def worlds(args: argparse.Namespace) -> int:
    from alignav.sim.worlds import builtin_worlds, load_world
    for name in builtin_worlds():
        w = load_world(name)
        print(f"{name:16s} {w.size_m[0]:g} x {w.size_m[1]:g} m  {w.lighting:5s}  {len(w.terrains())} terrains  "
              f"{w.description}")
    return 0


def show(args: argparse.Namespace) -> int:
    from alignav.bench.plots import draw_world_map
    from alignav.sim.worlds import load_world
    draw_world_map(load_world(args.world), args.out)
    print(args.out)
    return 0


def record(args: argparse.Namespace) -> int:
    from alignav.sim.record import record as record_run
    from alignav.sim.worlds import load_world
    summary = record_run(load_world(args.world), args.duration, args.seed, args.out, driver=args.driver,
                         renderer=args.renderer, progress=not args.quiet)
    print(json.dumps(summary.__dict__, indent=1))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    sim = sub.add_parser("sim", help="the pybullet simulator").add_subparsers(dest="sim_command", required=True)
    w = sim.add_parser("worlds", help="list the built-in worlds")
    w.set_defaults(func=worlds)
    s = sim.add_parser("show", help="draw a world's terrain map, obstacles, start and goal as a PNG")
    s.add_argument("--world", required=True, help="built-in name or path to a world YAML/JSON file")
    s.add_argument("--out", required=True, help="PNG path")
    s.set_defaults(func=show)
    r = sim.add_parser("record", help="drive a simulated Husky and write a ROS 2 bag (MCAP storage)")
    r.add_argument("--world", required=True, help="built-in name (see 'alignav sim worlds') or a world file path")
    r.add_argument("--duration", type=float, default=60.0, help="sim seconds to drive (default 60)")
    r.add_argument("--seed", type=int, default=0, help="fixes textures, bumps, start pose, driver and noise")
    r.add_argument("--out", required=True, help="bag to create: NAME.mcap is one MCAP file, any other name a rosbag2 directory")
    r.add_argument("--driver", choices=("explore", "waypoints"), default="explore",
                   help="explore: random sweeps (data collection); waypoints: follow the world's route")
    r.add_argument("--renderer", choices=("auto", "egl", "tiny"), default="auto",
                   help="auto uses the EGL plugin where it loads, else TinyRenderer")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=record)
