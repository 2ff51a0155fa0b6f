"""``alignav social``: demonstrations of navigating among people, and the classical planner driving among them."""

from __future__ import annotations

import argparse


def demos(args: argparse.Namespace) -> int:
    from alignav.store.social_demos import from_pedestrian_scenes, save_demos
    d = from_pedestrian_scenes(args.data, stride=args.stride)
    save_demos(args.out, d, source=str(args.data))
    scenes = {str(s): int((d.scene == s).sum()) for s in sorted(set(d.scene))}
    print(f"{args.out}: {len(d)} states of {len(set(zip(d.scene, d.person)))} walking people "
          f"({', '.join(f'{k} {v}' for k, v in scenes.items())})")
    return 0


def import_bags(args: argparse.Namespace) -> int:
    from alignav.models.social import concatenate_demos
    from alignav.store.social_demos import from_bag, save_demos
    parts, tags = [], set(args.tag or [])
    for bag in args.bags:
        d, info = from_bag(bag, goal_beyond_m=args.goal_beyond)
        parts.append(d)
        tags |= set(info["tags"])
        print(f"{bag}: {info['states']} states from {info['odometry']} odometry ({info['odometry_topic']}, "
              f"{info['odometry_dropped_nan']} with NaN dropped) and {info['sensor_messages']} {info['sensor_topic']} "
              f"messages; {info['joystick_messages']} joystick messages; tags: {', '.join(info['tags']) or 'none'}")
    save_demos(args.out, concatenate_demos(parts), sorted(tags), source=", ".join(args.bags))
    print(args.out)
    return 0


def drive(args: argparse.Namespace) -> int:
    from pathlib import Path

    import numpy as np

    from alignav.bench.plots import draw_social_runs
    from alignav.bench.social import closed_loop_trial
    from alignav.sim.worlds import load_world
    runs = {}
    for method in args.methods:
        for trial in range(args.trials):
            r = closed_loop_trial(args.world, method, trial, Path(args.cache), args.timeout)
            runs.setdefault(method, r)
            print(f"{method} trial {trial}: " + ", ".join(
                f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v}" for k, v in r.items()
                if k not in ("robot_path", "people_paths") and not (isinstance(v, float) and np.isnan(v))))
    if args.out:
        draw_social_runs(load_world(args.world), runs, args.out)
        print(args.out)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    social = sub.add_parser("social", help="social navigation: demonstrations among people, the classical planner").add_subparsers(
        dest="social_command", required=True)
    d = social.add_parser("demos", help="demonstrations from real walkers: each person of ETH/UCY scene files, "
                          "in a robot's place (a 2-D scan of the others, a goal 8 to 10 m ahead on their own track)")
    d.add_argument("--data", default="../shared/data/pedestrians", help="folder of ETH/UCY *.txt scene files")
    d.add_argument("--out", required=True, help="demonstration file to write (.npz)")
    d.add_argument("--stride", type=int, default=5, help="every stride-th state of each track, 0.4 s apart (default 5)")
    d.set_defaults(func=demos)
    i = social.add_parser("import", help="demonstrations from SCAND bags (Jackal or Spot topics) or teleoperated "
                          "simulator runs: the point cloud or scan, odometry, joystick, tags")
    i.add_argument("bags", nargs="+", help="ROS 1 .bag (or ROS 2) files")
    i.add_argument("--out", required=True, help="demonstration file to write (.npz)")
    i.add_argument("--tag", action="append", help="a scene tag for every state (SCAND's: with_traffic, "
                   "narrow_doorway, ...); repeat")
    i.add_argument("--goal-beyond", type=float, default=10.0, metavar="M",
                   help="each state's goal: the first pose more than M metres ahead (default 10, as SCAND)")
    i.set_defaults(func=import_bags)
    r = social.add_parser("drive", help="the classical planner drives the simulated Husky through a scenario with "
                          "people; prints each trial's measures")
    r.add_argument("--world", default="social_doorway", help="a social_* built-in or a world file with people")
    r.add_argument("--methods", nargs="+", choices=("classical", "classical_social"), default=["classical"])
    r.add_argument("--trials", type=int, default=1, help="trials per method (default 1)")
    r.add_argument("--timeout", type=float, default=60.0, help="sim seconds before a trial is given up (default 60)")
    r.add_argument("--out", help="top-down PNG of the first trial per method")
    r.add_argument("--cache", default="runs/bench-cache", help="trials are kept and reused here")
    r.set_defaults(func=drive)
