"""``alignav sim``: the pybullet simulator's worlds and recordings."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def worlds(args: argparse.Namespace) -> int:
    from alignav.sim.worlds import builtin_worlds, load_world
    for name in builtin_worlds():
        w = load_world(name)
        print(f"{name:16s} {w.size_m[0]:g} x {w.size_m[1]:g} m  {w.lighting:5s}  {len(w.terrains())} terrains  "
              f"{w.description}")
    return 0


def show(args: argparse.Namespace) -> int:
    from alignav.sim.worlds import load_world
    world = load_world(args.world)  # a bad file is refused before matplotlib loads
    from alignav.bench.plots import draw_world_map
    draw_world_map(world, args.out)
    print(args.out)
    return 0


def generate(args: argparse.Namespace) -> int:
    from pathlib import Path

    import yaml

    from alignav.sim.generate import generate_world
    from alignav.sim.worlds import load_world, parse_world
    terrains = args.terrains or load_world("collection").terrains()
    world = generate_world(args.seed, terrains)
    parse_world(world, source=f"generated world {args.seed}")  # what is written is a valid world file
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(f"# alignav sim generate --seed {args.seed}\n" + yaml.safe_dump(world, sort_keys=False))
    print(f"{out}: {world['description']}")
    return 0


def record(args: argparse.Namespace) -> int:
    from alignav.sim.worlds import load_world
    world = load_world(args.world)  # a bad file is refused before the simulator loads
    from alignav.sim.record import record as record_run
    summary = record_run(world, args.duration, args.seed, args.out, driver=args.driver,
                         renderer=args.renderer, progress=not args.quiet)
    print(json.dumps(summary.__dict__, indent=1))
    return 0


def demonstrate(args: argparse.Namespace) -> int:
    from alignav.sim.worlds import load_world
    world = load_world(args.world)  # a bad file is refused before the simulator loads
    from alignav.workers.demonstrations import film_demonstration
    made = film_demonstration(world, args.agent, args.out, args.seed, args.renderer, progress=not args.quiet)
    print(f"{made['video']}: {made['frames']} frames ({made['width']}x{made['height']}), {made['length_m']:.1f} m walked; "
          f"true path (evaluation only) in {made['path']}")
    return 0


def _robot_token(args: argparse.Namespace) -> str:
    """--token, else ALIGNAV_ROBOT_TOKEN (which keeps it out of ps); one line if neither is given."""
    import os

    from alignav.models.errors import AlignavError
    token = args.token or os.environ.get("ALIGNAV_ROBOT_TOKEN", "")
    if not token:
        raise AlignavError("a robot token is needed: --token T or ALIGNAV_ROBOT_TOKEN")
    return token


def _check_robot_name(flag: str, name: str | None) -> None:
    """The server's rule for robot names (server.robots.NAME_RE), checked before anything starts."""
    import re

    from alignav.models.errors import AlignavError
    if name is not None and re.fullmatch(r"[A-Za-z0-9_.-]{1,64}", name) is None:
        raise AlignavError(f"{flag} {name!r}: use 1 to 64 characters of A-Z, a-z, 0-9, '_', '.', '-'")


def _stop_on_signals():
    """An event set by SIGTERM or SIGINT (the drive loops check it and stop cleanly)."""
    import signal
    import threading
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    return stop


def drive(args: argparse.Namespace) -> int:
    from alignav.models.errors import AlignavError
    from alignav.sim.live import DriveConfig
    from alignav.sim.live import drive as drive_robot
    token = _robot_token(args)
    _check_robot_name("--name", args.name)
    if args.duration is not None and args.duration <= 0:
        raise AlignavError("--duration must be positive")
    cfg = DriveConfig(server=args.server, token=token, world=args.world, name=args.name, seed=args.seed,
                      goal_xy=tuple(args.goal) if args.goal else None, physics_hz=args.physics_hz, renderer=args.renderer,
                      duration_s=args.duration, patrol=not args.no_patrol, stop_with_parent=args.stop_with_parent)
    return drive_robot(cfg, _stop_on_signals())


def drive_policy(args: argparse.Namespace) -> int:
    import sys

    from alignav.models.errors import AlignavError
    token = _robot_token(args)
    _check_robot_name("--robot", args.robot)
    if args.steps < 1:
        raise AlignavError("--steps must be at least 1")
    from alignav.sim.worlds import load_world
    load_world(args.world)  # a bad file is refused before the simulator loads
    from alignav.sim.policy_drive import PolicyDriveConfig
    from alignav.sim.policy_drive import drive_policy as drive
    stop = _stop_on_signals()

    def step_line(step: dict) -> None:
        if args.json_lines:
            sys.stdout.write(json.dumps(step) + "\n")
            sys.stdout.flush()
    summary = drive(PolicyDriveConfig(server=args.server, token=token, world=args.world, robot=args.robot,
                                      seed=args.seed, max_steps=args.steps), step_line, stop)
    print(json.dumps({"summary": summary} if args.json_lines else summary, indent=None if args.json_lines else 1))
    return 0


def teleop(args: argparse.Namespace) -> int:
    import queue
    import sys
    import threading

    from alignav.models.errors import AlignavError
    from alignav.sim.worlds import load_world
    load_world(args.world)  # a bad file is refused before the simulator loads
    if args.max_seconds <= 0:
        raise AlignavError("--max-seconds must be positive")
    if Path(args.out).exists():
        raise AlignavError(f"{args.out} exists already; not overwriting")
    from alignav.sim.teleop import read_commands
    from alignav.sim.teleop import teleop as run
    commands: queue.Queue = queue.Queue()
    threading.Thread(target=read_commands, args=(sys.stdin, commands), daemon=True).start()

    def emit(state: dict) -> None:
        sys.stdout.write(json.dumps(state) + "\n")
        sys.stdout.flush()
    run(args.world, args.out, commands, emit, seed=args.seed, max_s=args.max_seconds)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    sim = sub.add_parser("sim", help="the pybullet simulator").add_subparsers(dest="sim_command", required=True)
    w = sim.add_parser("worlds", help="list the built-in worlds")
    w.set_defaults(func=worlds)
    s = sim.add_parser("show", help="draw a world's terrain map, obstacles, start and goal as a PNG")
    s.add_argument("--world", required=True, help="built-in name or path to a world YAML/JSON file")
    s.add_argument("--out", required=True, help="PNG path")
    s.set_defaults(func=show)
    g = sim.add_parser("generate", help="write a random fenced navigation world (a preferred path with bends, "
                       "patches, boxes, a preference order) as a world file",
                       description="A random world for testing alignment on layouts nobody tuned on: a fenced field, a "
                       "preferred path 1.5 to 3 m wide with right-angle corners from the west fence to the east, 2 to 4 "
                       "terrains in random roles, a random preference order (the path's terrain first), boxes beside "
                       "the path. The same seed writes the same world.")
    g.add_argument("--seed", type=int, required=True, help="the world's seed")
    g.add_argument("--out", required=True, help="YAML path to write")
    g.add_argument("--terrains", nargs="+", help="library terrains to draw from (default: the collection world's)")
    g.set_defaults(func=generate)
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
    dm = sim.add_parser("demonstrate", help="film a world's route as VOILA's demonstration: a walker's phone or the robot's camera",
                        description="Walks (walker: a phone at 1.4 m with a gait's bob, sway and jitter, 65 degrees across, "
                        "320x240, 1.3 m/s) or drives (robot: VOILA's robot camera at 0.3 m, 0.6 m/s) the world's route and "
                        "writes the frames as an MP4 at 10 Hz. The video carries no actions or poses; the true path is "
                        "written beside it (<stem>.path.json) for evaluation only.")
    dm.add_argument("--world", required=True, help="built-in name or a world file path (it needs a 'route')")
    dm.add_argument("--agent", choices=("walker", "robot"), default="walker", help="who films (default walker)")
    dm.add_argument("--out", required=True, help="the MP4 to write")
    dm.add_argument("--seed", type=int, default=0, help="fixes the gait's phase and jitter and the textures (default 0)")
    dm.add_argument("--renderer", choices=("auto", "egl", "tiny"), default="tiny",
                    help="tiny (default): TinyRenderer, which VOILA's training environment renders with too")
    dm.add_argument("--quiet", action="store_true", help="no progress bar")
    dm.set_defaults(func=demonstrate)
    d = sim.add_parser("drive", help="a simulated robot that drives by a server's /v1/stream, as a real one would",
                       description="A simulated Husky as its own process: it streams its camera frames, laser scans and "
                       "odometry to the server's /v1/stream under its name, drives by the plans that come back, takes "
                       "operators' goals (POST /v1/robots/NAME/goal) and reconnects when the server drops. Viewers watch "
                       "it through the server (GET /v1/robots, WS /v1/robots/watch). Stops at SIGTERM or SIGINT, or after "
                       "--duration; exits 0, or 2 when the server refuses it.")
    d.add_argument("--server", required=True, help="the alignav server, e.g. http://127.0.0.1:8000")
    d.add_argument("--token", help="a robot token (default: env ALIGNAV_ROBOT_TOKEN, which keeps it out of ps)")
    d.add_argument("--world", required=True, help="built-in name (see 'alignav sim worlds') or a world file path")
    d.add_argument("--name", help="its name on the server (default WORLD-PID)")
    d.add_argument("--seed", type=int, default=0, help="fixes textures, bumps, start pose and noise (default 0)")
    d.add_argument("--goal", type=float, nargs=2, metavar=("X", "Y"),
                   help="first goal, m, in its odometry frame (the world frame at the start; default: the world's goal)")
    d.add_argument("--physics-hz", type=float, default=200.0, help="physics rate (default 200)")
    d.add_argument("--renderer", choices=("auto", "egl", "tiny"), default="auto",
                   help="auto uses the EGL plugin where it loads, else TinyRenderer")
    d.add_argument("--duration", type=float, metavar="S", help="stop after S wall-clock seconds (default: run until stopped)")
    d.add_argument("--no-patrol", action="store_true", help="stay at the goal instead of driving back and forth")
    d.add_argument("--stop-with-parent", action="store_true",
                   help="stop when the process that started it exits (for robots a UI or a demo starts)")
    d.set_defaults(func=drive)
    dp = sim.add_parser("drive-policy", help="VOILA's simulated robot driving with the server's deployed policy (POST /v1/act)",
                        description="VOILA's robot (its camera at 0.3 m, 80 degrees) in a world, from the route's start: "
                        "each step its camera frame (or its laser scan, for a LiDAR policy) goes to the server's "
                        "POST /v1/act under its name, and the command that comes back drives it for 0.1 s. Ends at a "
                        "collision, at the route's end, after --steps, or at SIGTERM/SIGINT; prints a summary (path, "
                        "collided, reached_end, hausdorff_m to the world's route).")
    dp.add_argument("--server", required=True, help="the alignav server, e.g. http://127.0.0.1:8000")
    dp.add_argument("--token", help="a robot token (default: env ALIGNAV_ROBOT_TOKEN, which keeps it out of ps)")
    dp.add_argument("--world", required=True, help="built-in name or a world file path")
    dp.add_argument("--robot", default="voila-sim", help="its name on the server (default voila-sim)")
    dp.add_argument("--seed", type=int, default=0, help="the start pose's jitter (default 0)")
    dp.add_argument("--steps", type=int, default=1500, help="most control steps, 10 a second (default 1500)")
    dp.add_argument("--json-lines", action="store_true", help="print each step as a JSON line, then {\"summary\": ...}")
    dp.set_defaults(func=drive_policy)
    tp = sim.add_parser("teleop", help="drive the simulated robot among people by hand, recorded as a social "
                        "demonstration (a ROS 1 bag with SCAND's topics)",
                        description="Reads JSON lines on stdin: {\"v\": m/s, \"omega\": rad/s} drives (held until the next), "
                        "{\"tag\": \"narrow_doorway\"} tags the scene, {\"stop\": true} or the end of stdin ends it. The "
                        "world runs in real time; stdout gets the robot's pose and the people's positions as JSON "
                        "lines, then {\"summary\": ...}. The bag (/odom, /scan, /joystick, /cmd_vel, the camera, /tags) "
                        "is what `alignav social import` reads.")
    tp.add_argument("--world", default="social_doorway", help="built-in name or a world file with people")
    tp.add_argument("--out", required=True, help="the bag to write (.bag, ROS 1)")
    tp.add_argument("--seed", type=int, default=0, help="people's starts and the sensors' noise (default 0)")
    tp.add_argument("--max-seconds", type=float, default=600.0, help="end after this much sim time (default 600)")
    tp.set_defaults(func=teleop)
