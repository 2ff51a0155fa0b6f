"""``alignav bench``: each benchmark prints its figures and saves JSON plus a Markdown table."""

from __future__ import annotations

import argparse

from alignav.bench.catalog import NAV_METHODS, NAV_WORLDS, PATERN_METHODS, PATERN_WORLDS, REPRESENTATION_METHODS
from alignav.models.config import SERVE_ARCH, VISUAL_ARCH, VISUAL_ARCHS, PaternConfig, TrainConfig

from .common import OUT_HELP, SEED_HELP

CACHE = "runs/bench-cache"


def foundation(args: argparse.Namespace) -> int:
    from alignav.bench.foundation import main
    return main(out=args.out, duration_s=args.duration, renderers=args.renderers)


def representation(args: argparse.Namespace) -> int:
    from alignav.bench.representation import main
    return main(args.out, args.world, args.train_seeds, args.test_seeds, args.duration, args.epochs, args.cache,
                args.methods, args.seeds, args.arch, None if args.serve_arch == "none" else args.serve_arch)


def ablations(args: argparse.Namespace) -> int:
    from alignav.bench.ablations import main
    return main(args.out, args.variants, args.seeds, args.epochs, args.cache, args.world, tuple(args.train_runs),
                tuple(args.validation_runs))


def ipt(args: argparse.Namespace) -> int:
    from alignav.bench.ipt import main
    return main(args.data, args.out, args.test_data, epochs=args.epochs, seeds=tuple(args.seeds))


def navigation(args: argparse.Namespace) -> int:
    from alignav.bench.navigation import main
    worlds = args.world if args.world is not None else ([] if args.generated else list(NAV_WORLDS))
    return main(args.out, worlds, args.trials, args.cache, args.epochs, args.methods, args.seed, args.generated,
                args.generated_seed, None if args.serve_arch == "none" else args.serve_arch)


def patern(args: argparse.Namespace) -> int:
    from alignav.bench.patern import main
    return main(args.out, args.world, args.trials, args.cache, args.methods, args.seed, args.visual_steps,
                args.cost_shape)


def fence(args: argparse.Namespace) -> int:
    from alignav.bench.fence import main
    return main(args.out, recovery=not args.no_recovery)


def planning(args: argparse.Namespace) -> int:
    from alignav.bench.planning import main
    return main(args.out, args.frames, args.arch, None if args.compare_arch == "none" else args.compare_arch)


def serving(args: argparse.Namespace) -> int:
    from alignav.bench.serving import main
    return main(args.out, seconds=args.seconds, clients=args.clients, rate_hz=args.rate, requests=args.requests)


def live_view(args: argparse.Namespace) -> int:
    from alignav.bench.live_view import main
    return main(args.out, robots=args.robots, seconds=args.seconds, physics_rates=tuple(args.physics_hz or (200.0,)))


def voila_features(args: argparse.Namespace) -> int:
    from alignav.bench.voila_features import main
    return main(args.out, world=args.world, spots=args.spots, seed=args.seed, renderer=args.renderer)


def voila(args: argparse.Namespace) -> int:
    from alignav.bench.voila import main
    return main(args.out, worlds=args.world, methods=args.methods, steps=args.steps, rollouts_per=args.rollouts,
                cache=args.cache, seed=args.seed, start_along_route=args.start_along_route)


def social(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from alignav.bench.social import main
    from alignav.models.social_config import BC_TRAINING
    return main(args.out, data=args.data, test_data=args.test_data, methods=args.methods, scenarios=args.scenarios,
                trials=args.trials, stride=args.stride, cache=args.cache, parts=tuple(args.parts),
                learn_config=replace(BC_TRAINING, epochs=args.learn_epochs), junction_trials=args.junction_trials,
                closed_loop_methods=args.closed_loop_methods)


def register(sub: argparse._SubParsersAction) -> None:
    bench = sub.add_parser("bench", help="benchmarks (print and save JSON + Markdown)").add_subparsers(
        dest="bench_command", required=True)
    bf = bench.add_parser("foundation", help="render frames/s (TinyRenderer, EGL), sim s per wall s, dataset samples/s")
    bf.add_argument("--out", default="bench/results/foundation.json", help=OUT_HELP)
    bf.add_argument("--duration", type=float, default=60.0, help="sim seconds of the recording measured")
    bf.add_argument("--renderers", nargs="+", default=["tiny", "egl"], choices=("tiny", "egl"),
                    help="renderers timed (default both)")
    bf.set_defaults(func=foundation)

    br = bench.add_parser("representation", help="k-means accuracy of STERLING and its baselines on held-out runs")
    br.add_argument("--out", default="bench/results/representation.json", help=OUT_HELP)
    br.add_argument("--world", nargs="+", default=["collection"], help="worlds to record in (names or files)")
    br.add_argument("--train-seeds", nargs="+", type=int, default=[1, 2, 3, 4], help="recording seeds trained on")
    br.add_argument("--test-seeds", nargs="+", type=int, default=[101, 102], help="recording seeds held out and scored")
    br.add_argument("--duration", type=float, default=60.0, help="sim seconds per run")
    br.add_argument("--epochs", type=int, default=TrainConfig.epochs,
                    help="training epochs per method (default %(default)s, as the thesis)")
    br.add_argument("--cache", default=CACHE, help="recordings, datasets and models are reused from here")
    br.add_argument("--methods", nargs="+", default=list(REPRESENTATION_METHODS),
                    help="representations compared (default all five)")
    br.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2],
                    help="training seeds: each method is trained once per seed and reported as the mean and spread")
    br.add_argument("--arch", default=VISUAL_ARCH, choices=VISUAL_ARCHS,
                    help="visual encoder architecture of the trained methods (default %(default)s)")
    br.add_argument("--serve-arch", default=SERVE_ARCH, choices=(*VISUAL_ARCHS, "none"),
                    help="what each trained encoder is distilled into to serve, and scored as (default "
                         "%(default)s; 'none' scores the trained encoder itself); the trained one is reported beside it")
    br.set_defaults(func=representation)

    ba = bench.add_parser("ablations", help="STERLING's training settings scored on a validation run of the training "
                          "runs (the held-out runs are never used)",
                          description="Each variant is 'baseline' or comma-separated overrides of the training "
                                      "settings, e.g. augment.blur_p=0 or method=mm_only,epochs=100. Reports k-means "
                                      "accuracy on the validation run, a linear probe, each terrain's recall and the "
                                      "pairs confused most.")
    ba.add_argument("--variants", nargs="+", default=["baseline"], help="settings compared (default the defaults)")
    ba.add_argument("--seeds", nargs="+", type=int, default=[0, 1], help="training seeds per variant")
    ba.add_argument("--epochs", type=int, default=TrainConfig.epochs, help="epochs unless a variant sets them")
    ba.add_argument("--world", default="collection", help="world recorded in")
    ba.add_argument("--train-runs", nargs="+", type=int, default=[1, 2, 3], help="recording seeds trained on")
    ba.add_argument("--validation-runs", nargs="+", type=int, default=[4], help="recording seeds scored")
    ba.add_argument("--cache", default=CACHE, help="recordings, datasets and models are reused from here")
    ba.add_argument("--out", default="bench/results/ablations.json", help=OUT_HELP)
    ba.set_defaults(func=ablations)

    bi = bench.add_parser("ipt", help="self-supervised IPT features on real BorealTC-layout data, runs held out whole")
    bi.add_argument("--data", required=True, help="folder of <TERRAIN>/imu_XX.csv and pro_XX.csv")
    bi.add_argument("--test-data", help="train on all of --data and test on this folder instead")
    bi.add_argument("--out", default="bench/results/ipt.json", help=OUT_HELP)
    bi.add_argument("--epochs", type=int, default=60, help="self-supervised training epochs")
    bi.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2],
                    help="training seeds: the encoder is trained once per seed and reported as the mean and spread")
    bi.set_defaults(func=ipt)

    bn = bench.add_parser("navigation", help="closed-loop success, Hausdorff distance and aligned %% per world "
                          "and method")
    bn.add_argument("--out", default="bench/results/navigation.json", help=OUT_HELP + "; a PNG per world too")
    bn.add_argument("--world", nargs="+", help="world names or files (default: the six hand-made worlds, or none "
                    "with --generated)")
    bn.add_argument("--generated", type=int, default=0, metavar="N",
                    help="also run N generated worlds (alignav sim generate), seeds --generated-seed on")
    bn.add_argument("--generated-seed", type=int, default=1000, metavar="S",
                    help="first generated world's seed (default %(default)s; seeds 0 to 99 are for tuning)")
    bn.add_argument("--trials", type=int, default=5, help="trials per world and method, random start poses")
    bn.add_argument("--methods", nargs="+", default=list(NAV_METHODS), choices=NAV_METHODS, help="default all")
    bn.add_argument("--cache", default=CACHE, help="the representation benchmark's recordings and models")
    bn.add_argument("--epochs", type=int, default=TrainConfig.epochs, help="STERLING epochs (a cached model is reused)")
    bn.add_argument("--seed", type=int, default=0, help="training seed of the visual models (a cached model is reused)")
    bn.add_argument("--serve-arch", default=SERVE_ARCH, choices=(*VISUAL_ARCHS, "none"),
                    help="the encoder STERLING's model is distilled into and serves (default %(default)s; 'none': "
                         "the trained encoder serves)")
    bn.set_defaults(func=navigation)

    bpt = bench.add_parser("patern", help="PATERN's tables: Hausdorff distance and aligned %% on novel terrain and "
                           "at night",
                           description="Pre-adaptation data on cement, grass and marble rocks (day); evaluation worlds "
                                       "with known terrains only, pebble pavement, bush and tree shadows, and those two "
                                       "at night; methods geometric, rca, supervised, patern_minus, patern_plus.")
    bpt.add_argument("--out", default="bench/results/patern.json", help=OUT_HELP + "; a PNG per world too")
    bpt.add_argument("--world", nargs="+", default=list(PATERN_WORLDS), help="world names or files")
    bpt.add_argument("--trials", type=int, default=5, help="trials per world and method, random start poses")
    bpt.add_argument("--methods", nargs="+", default=list(PATERN_METHODS), choices=PATERN_METHODS, help="default all")
    bpt.add_argument("--cache", default=CACHE, help="recordings and datasets are cached here")
    bpt.add_argument("--visual-steps", type=int, default=PaternConfig.visual_steps,
                     help="triplet training steps of f_vis, 64 triplets each (default %(default)s)")
    bpt.add_argument("--cost-shape", choices=("rank", "exp"), default="rank",
                     help="PATERN's patch cost: rank (as served: each ranked group's mean C = exp(-u) costs "
                          "rank / (groups - 1)) or exp (for comparison: C rescaled between the best and worst "
                          "groups only, which leaves a middle rank nearly free)")
    bpt.add_argument("--seed", type=int, default=0, help=SEED_HELP)
    bpt.set_defaults(func=patern)

    bfe = bench.add_parser("fence", help="closed-loop escapes from against the fence on marble rocks, 22 starts")
    bfe.add_argument("--out", default="bench/results/fence.json", help=OUT_HELP)
    bfe.add_argument("--no-recovery", action="store_true", help="hold the planner's command whatever happens (as "
                    "before stall recovery)")
    bfe.set_defaults(func=fence)

    bp = bench.add_parser("planning", help="one planning step from a 640x480 JPEG per serving path, single frame "
                          "and streamed: p50, p99, FLOPs, the machine")
    bp.add_argument("--out", default="bench/results/planning.json", help=OUT_HELP)
    bp.add_argument("--frames", type=int, default=40, help="consecutive frames of a 10 Hz drive")
    bp.add_argument("--arch", default=SERVE_ARCH, choices=VISUAL_ARCHS,
                    help="visual encoder timed on every serving path (default %(default)s, what a trained model "
                         "serves after distillation)")
    bp.add_argument("--compare-arch", default=VISUAL_ARCH, choices=(*VISUAL_ARCHS, "none"),
                    help="an encoder timed beside it on its own fastest path (default %(default)s, the one "
                         "training makes before distillation)")
    bp.set_defaults(func=planning)

    bsv = bench.add_parser("serving", help="/v1/plan latency (1 client; 8 robots at 10 Hz), a robot's stream with poses "
                           "and the queue, against a real server")
    bsv.add_argument("--out", default="bench/results/serving.json", help=OUT_HELP)
    bsv.add_argument("--seconds", type=float, default=60.0, help="duration of the concurrent run")
    bsv.add_argument("--clients", type=int, default=8, help="concurrent robots of the second run")
    bsv.add_argument("--rate", type=float, default=10.0, help="requests per second per client")
    bsv.add_argument("--requests", type=int, default=300, help="sequential requests of the single client")
    bsv.set_defaults(func=serving)

    blv = bench.add_parser("live-view", help="costmap updates per second per robot in a real browser, N robots")
    blv.add_argument("--out", default="bench/results/live_view.json", help=OUT_HELP)
    blv.add_argument("--robots", type=int, default=2, help="simulated robots streaming at once")
    blv.add_argument("--seconds", type=float, default=30.0, help="measured window per configuration")
    blv.add_argument("--physics-hz", type=float, action="append", help="robots' physics rate (repeat; default 200)")
    blv.set_defaults(func=live_view)
    bvf = bench.add_parser("voila-features", help="VOILA's reward features (SIFT, ORB, AKAZE): match density of the robot's "
                           "camera against a walker's phone at 0, 1, 2, 5 m, retrieval error, speed")
    bvf.add_argument("--out", default="bench/results/voila_features.json", help=OUT_HELP)
    bvf.add_argument("--world", default="hallway_patrol", help="built-in name or world file with a route")
    bvf.add_argument("--spots", type=int, default=40, help="spots along the route (default 40)")
    bvf.add_argument("--seed", type=int, default=0, help="textures, gait, spots and the robot's offsets (default 0)")
    bvf.add_argument("--renderer", choices=("auto", "egl", "tiny"), default="tiny",
                     help="tiny (default): TinyRenderer, as VOILA's environment renders")
    bvf.set_defaults(func=voila_features)
    bvo = bench.add_parser("voila", help="VOILA's tables: Hausdorff distance from the demo in the hallway patrol and on "
                           "12 road tracks (2 trained, 10 held out)")
    bvo.add_argument("--out", default="bench/results/voila.json", help=OUT_HELP)
    bvo.add_argument("--world", nargs="+", choices=("hallway", "road"), default=["hallway", "road"],
                     help="which experiments (default both)")
    bvo.add_argument("--methods", nargs="+", default=["voila", "voila_no_mismatch", "voila_lidar", "gaifo", "gaifo_no_mismatch",
                                                      "suboptimal", "random"],
                     help="voila, voila_no_mismatch, voila_lidar, gaifo, gaifo_no_mismatch, suboptimal, random (default all)")
    bvo.add_argument("--steps", type=int, default=30_000, help="SAC environment steps per policy (default %(default)s)")
    bvo.add_argument("--rollouts", type=int, default=5, help="rollouts per policy and world (default 5)")
    bvo.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    bvo.add_argument("--start-along-route", type=float, default=0.0, metavar="SHARE",
                     help="the share of training episodes started along the route (default 0; see train voila --help)")
    bvo.add_argument("--cache", default="runs/bench-cache", help="demos and policies, reused and resumed")
    bvo.set_defaults(func=voila)
    bso = bench.add_parser("social", help="social navigation: the classical and learned planners in real walkers' places "
                           "(ETH/UCY, alpha(epsilon)) and among simulated people (frontal approach, intersection, doorway)")
    bso.add_argument("--out", default="bench/results/social.json", help=OUT_HELP)
    bso.add_argument("--data", default="../shared/data/pedestrians", help="folder of ETH/UCY scene files (*.txt)")
    bso.add_argument("--test-data", default=None, help="another folder of scenes: the out-of-distribution split "
                     "(default: the scenes of --data not trained on)")
    bso.add_argument("--methods", nargs="+", choices=("straight", "classical", "classical_social", "bc", "bc_dn", "hybrid", "medirl"),
                     default=None, help="planners (default all): straight = the line to the goal (a reference, "
                     "offline only), classical = C, classical_social = C with a social "
                     "layer, bc = L trained on all demonstrations, bc_dn = L on those where C is not compliant, "
                     "hybrid = C where the gate says compliant, else bc_dn, medirl = A* on C's costs plus a residual "
                     "costmap learned by maximum-entropy deep IRL")
    bso.add_argument("--closed-loop-methods", nargs="+", default=None,
                     choices=("classical", "classical_social", "bc", "bc_dn", "hybrid", "medirl"),
                     help="the planners that drive the scenarios (default: --methods, less straight)")
    bso.add_argument("--learn-epochs", type=int, default=30, help="training epochs of each learned planner (default 30)")
    bso.add_argument("--scenarios", nargs="+", default=None,
                     help="closed-loop worlds (default the ten social_* scenarios)")
    bso.add_argument("--trials", type=int, default=10, help="closed-loop trials per scenario and method (default 10)")
    bso.add_argument("--stride", type=int, default=5, help="take every stride-th state of each track (default 5: 2 s)")
    bso.add_argument("--parts", nargs="+", choices=("offline", "closed_loop", "t_junction", "crowd"),
                     default=["offline", "closed_loop", "t_junction", "crowd"], help="which parts to run (default all)")
    bso.add_argument("--junction-trials", type=int, default=20,
                     help="T-junction runs per path policy (simple_bc, gmm_bc, diffusion; default 20)")
    bso.add_argument("--cache", default="runs/bench-cache", help="per-state scores and trials, reused and resumed")
    bso.set_defaults(func=social)
