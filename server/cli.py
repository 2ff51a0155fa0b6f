"""The ``alignav`` command line.

    alignav sim worlds                          list the built-in worlds
    alignav sim show --world W --out map.png    draw a world's terrain map
    alignav sim record --world W --duration S --seed N --out run.mcap
    alignav bag info BAG                        topics, types, counts, rates of any ROS 1/2 bag
    alignav dataset build BAG... --profile P --out DIR
    alignav dataset show DIR --out grid.png     counts and a grid of multi-view patches
    alignav train sterling DATASET --out MODEL  self-supervised terrain representations
    alignav cluster MODEL DATASET               k-means clusters for the operator to rank
    alignav utility MODEL --ranking '[[2], [0, 3], [1]]'
    alignav bench foundation --out FILE.json    rendering, recording and dataset-building speed
    alignav bench representation                k-means accuracy of STERLING and baselines
    alignav bench navigation / patern           the thesis's navigation and PATERN tables in simulation
    alignav serve [--host --port --data-dir]    the HTTP/WebSocket API with in-process job workers
    alignav worker [--data-dir --queue-url]     job consumers only (for other machines, e.g. on Redis)
    alignav demo                                the main job (record, build, train, cluster, draw)

Expected failures (bad files, bad specs) print one line ``error: ...`` and exit with status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from models.errors import AlignavError


def _cmd_sim_worlds(args) -> int:
    from sim.worlds import builtin_worlds, load_world
    for name in builtin_worlds():
        w = load_world(name)
        print(f"{name:16s} {w.size_m[0]:g} x {w.size_m[1]:g} m  {w.lighting:5s}  {len(w.terrains())} terrains  {w.description}")
    return 0


def _cmd_sim_show(args) -> int:
    from bench.plots import draw_world_map
    from sim.worlds import load_world
    draw_world_map(load_world(args.world), args.out)
    print(args.out)
    return 0


def _cmd_sim_record(args) -> int:
    from sim.record import record
    from sim.worlds import load_world
    summary = record(load_world(args.world), args.duration, args.seed, args.out, driver=args.driver,
                     renderer=args.renderer, progress=not args.quiet)
    print(json.dumps(summary.__dict__, indent=1))
    return 0


def _cmd_bag_info(args) -> int:
    from store.bags import topic_summary
    for topic, e in topic_summary(args.bag).items():
        print(f"{topic:32s} {e['type']:36s} {e['count']:7d} msgs  {e['rate_hz']:8.2f} Hz")
    return 0


def _cmd_dataset_build(args) -> int:
    from store.datasets import build_dataset
    from store.profiles import load_profile
    manifest = build_dataset(args.bags, load_profile(args.profile), args.out, progress=not args.quiet,
                             overwrite=args.overwrite)
    c = manifest["counts"]
    print(f"{args.out}: {c['samples']} samples, {c['views']} views (mean {c['mean_views']:.1f}), "
          f"tags: {', '.join(manifest['tags']) or 'none'}")
    return 0


def _cmd_dataset_show(args) -> int:
    from bench.plots import draw_view_grid
    from store.datasets import open_dataset
    ds = open_dataset(args.dataset)
    c = ds.manifest["counts"]
    print(f"{ds.root}: {c['samples']} samples, {c['views']} views (mean {c['mean_views']:.1f}, "
          f"min {c['min_views']}, max {c['max_views']}); ipt {tuple(ds.ipt.shape)}; tags {ds.manifest['tags']}")
    if args.out:
        draw_view_grid(ds, args.out)
        print(args.out)
    return 0


def _cmd_bench_foundation(args) -> int:
    from bench.foundation import main as bench_main
    return bench_main(out=args.out, duration_s=args.duration, renderers=args.renderers)


def _cmd_train(args) -> int:
    from models.sterling import TrainConfig
    from workers.training import train_model
    config = TrainConfig(method=args.method, epochs=args.epochs, batch_size=args.batch_size, lr=args.lr,
                         weight_decay=args.weight_decay, seed=args.seed, w_vi=args.w_vi, w_mm=args.w_mm,
                         checkpoint_every=args.checkpoint_every)
    out = train_model(args.dataset, args.out, config, progress=not args.quiet)
    metrics = json.loads((out / "metrics.json").read_text())
    print(f"{out}: {args.method}, {config.epochs} epochs in {metrics['train_seconds']:.0f} s, "
          f"final loss {metrics['final_loss']:.3f}; loss curve {out / 'loss.png'}")
    return 0


def _cmd_cluster(args) -> int:
    from workers.clustering import cluster
    summary = cluster(args.model, args.dataset, k_max=args.k_max, seed=args.seed, overwrite=args.overwrite)
    print(f"k = {summary['k']} (silhouette {summary['silhouettes'][summary['k']]:.3f})")
    for c in summary["clusters"]:
        tags = ", ".join(f"{t} {n}" for t, n in sorted(c.get("tags", {}).items(), key=lambda kv: -kv[1])[:3])
        print(f"  cluster {c['id']:2d}: {c['size']:5d} samples  {Path(args.model) / 'clusters' / c['samples_png']}"
              + (f"  ({tags})" if tags else ""))
    print(f"embedding plot: {Path(args.model) / 'clusters' / 'embedding.png'}")
    return 0


def _cmd_utility(args) -> int:
    from models.utility import RankingError, UtilityConfig
    from workers.clustering import fit_ranking_utility
    try:
        ranking = json.loads(args.ranking)
    except json.JSONDecodeError as err:
        raise RankingError(f"--ranking is not JSON ({err.msg}); write it like '[[2], [0, 3], [1]]'") from None
    report = fit_ranking_utility(args.model, ranking, UtilityConfig(loss=args.loss, seed=args.seed),
                                 overwrite=args.overwrite)
    for c in sorted(report["clusters"], key=lambda c: c["rank"]):
        print(f"  rank {c['rank']}: cluster {c['id']:2d}  utility {c['mean_utility']:.3f}  cost {c['mean_cost']:.3f}")
    return 0


def _cmd_bench_representation(args) -> int:
    from bench.representation import main as bench_main
    return bench_main(args.out, args.world, args.train_seeds, args.test_seeds, args.duration, args.epochs, args.cache,
                      args.methods, args.seed)


def _cmd_bench_ipt(args) -> int:
    from bench.ipt import main as bench_main
    return bench_main(args.data, args.out, args.test_data, epochs=args.epochs, seed=args.seed)


def _cmd_bench_navigation(args) -> int:
    from bench.navigation import main as bench_main
    return bench_main(args.out, args.world, args.trials, args.cache, args.epochs, args.methods, args.seed)


def _cmd_bench_patern(args) -> int:
    from bench.patern import main as bench_main
    return bench_main(args.out, args.world, args.trials, args.cache, args.methods, args.seed, args.visual_steps,
                      args.cost_shape)


def _cmd_bench_planning(args) -> int:
    from bench.planning import main as bench_main
    return bench_main(args.out, args.frames)


def _cmd_bench_serving(args) -> int:
    from bench.serving import main as bench_main
    return bench_main(args.out, seconds=args.seconds, clients=args.clients, rate_hz=args.rate, requests=args.requests)


def _cmd_bench_live_view(args) -> int:
    from bench.live_view import main as bench_main
    return bench_main(args.out, robots=args.robots, seconds=args.seconds,
                      physics_rates=tuple(args.physics_hz or (200.0,)))


def _cmd_demo(args) -> int:
    from server.demo import run_demo
    return run_demo(Path(args.data_dir), port=args.port, ui_port=args.ui_port, world=args.world, robots=args.robots,
                    duration_s=args.duration, epochs=args.epochs, seed=args.seed, fresh=args.fresh,
                    exit_after_s=args.exit_after)


def _cmd_ui(args) -> int:
    from webui.app import run
    return run(args.server, args.token, args.robot_token, args.host, args.port, args.robot, args.renderer,
               args.physics_hz)


def _cmd_serve(args) -> int:
    from server.serve import serve
    return serve(args.host, args.port, data_dir=args.data_dir, queue_url=args.queue_url, db_url=args.db_url,
                 workers=args.workers)


def _cmd_worker(args) -> int:
    from server.serve import worker
    return worker(args.threads, data_dir=args.data_dir, queue_url=args.queue_url, db_url=args.db_url)


def _add_store_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data-dir", help="metadata DB, embedded queue and artifacts (env ALIGNAV_DATA_DIR; "
                   "default runs/server)")
    p.add_argument("--queue-url", help="redis://HOST:PORT/DB for several machines (env ALIGNAV_QUEUE_URL; "
                   "default: SQLite in the data directory)")
    p.add_argument("--db-url", help="SQLAlchemy URL of the metadata DB (env ALIGNAV_DB_URL; default SQLite)")


OUT_HELP = "JSON path (a Markdown table is written beside it)"
SEED_HELP = "fixes training and trial seeds, so runs repeat"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="alignav", description="Preference-aligned robot navigation (STERLING, PATERN): simulate "
                                "and record, build terrain datasets, train, cluster, rank, plan, serve, benchmark.",
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    sim = sub.add_parser("sim", help="the pybullet simulator").add_subparsers(dest="sim_command", required=True)
    w = sim.add_parser("worlds", help="list the built-in worlds")
    w.set_defaults(func=_cmd_sim_worlds)
    s = sim.add_parser("show", help="draw a world's terrain map, obstacles, start and goal as a PNG")
    s.add_argument("--world", required=True, help="built-in name or path to a world YAML/JSON file")
    s.add_argument("--out", required=True, help="PNG path")
    s.set_defaults(func=_cmd_sim_show)
    r = sim.add_parser("record", help="drive a simulated Husky and write a ROS 2 bag (MCAP storage)")
    r.add_argument("--world", required=True, help="built-in name (see 'alignav sim worlds') or a world file path")
    r.add_argument("--duration", type=float, default=60.0, help="sim seconds to drive (default 60)")
    r.add_argument("--seed", type=int, default=0, help="fixes textures, bumps, start pose, driver and noise")
    r.add_argument("--out", required=True, help="bag to create (a rosbag2 directory, e.g. run.mcap)")
    r.add_argument("--driver", choices=("explore", "waypoints"), default="explore",
                   help="explore: random sweeps (data collection); waypoints: follow the world's route")
    r.add_argument("--renderer", choices=("auto", "egl", "tiny"), default="auto",
                   help="auto uses the EGL plugin where it loads, else TinyRenderer")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=_cmd_sim_record)

    bag = sub.add_parser("bag", help="inspect recordings").add_subparsers(dest="bag_command", required=True)
    bi = bag.add_parser("info", help="topics, types, counts and rates of a ROS 1 .bag or ROS 2 bag directory")
    bi.add_argument("bag", help="a ROS 1 .bag file or a ROS 2 bag directory")
    bi.set_defaults(func=_cmd_bag_info)

    ds = sub.add_parser("dataset", help="STERLING datasets").add_subparsers(dest="dataset_command", required=True)
    b = ds.add_parser("build", help="cut multi-view patches and IPT spectra from bags into a dataset folder")
    b.add_argument("bags", nargs="+", help="ROS 1 .bag files or ROS 2 bag directories")
    b.add_argument("--profile", required=True, help="robot profile: built-in name (husky-sim) or YAML path")
    b.add_argument("--out", required=True, help="dataset folder to create")
    b.add_argument("--overwrite", action="store_true", help="replace an existing dataset folder")
    b.add_argument("--quiet", action="store_true", help="no progress bars")
    b.set_defaults(func=_cmd_dataset_build)
    sh = ds.add_parser("show", help="print a dataset's counts; with --out, draw a grid of its multi-view patches")
    sh.add_argument("dataset", help="dataset folder (alignav dataset build)")
    sh.add_argument("--out", help="PNG path for the patch grid")
    sh.set_defaults(func=_cmd_dataset_show)

    bench = sub.add_parser("bench", help="benchmarks (print and save JSON + Markdown)").add_subparsers(
        dest="bench_command", required=True)
    bf = bench.add_parser("foundation", help="render frames/s (TinyRenderer, EGL), sim s per wall s, dataset samples/s")
    bf.add_argument("--out", default="bench/results/foundation.json", help=OUT_HELP)
    bf.add_argument("--duration", type=float, default=60.0, help="sim seconds of the recording measured")
    bf.add_argument("--renderers", nargs="+", default=["tiny", "egl"], choices=("tiny", "egl"),
                    help="renderers timed (default both)")
    bf.set_defaults(func=_cmd_bench_foundation)

    tr = sub.add_parser("train", help="train terrain representations").add_subparsers(dest="train_command", required=True)
    ts = tr.add_parser("sterling", help="STERLING (or an ablation) on a dataset; resumable, checkpointed, seeded")
    ts.add_argument("dataset", help="dataset folder (alignav dataset build)")
    ts.add_argument("--out", required=True, help="model artifact folder to create (resumes MODEL.partial if present)")
    ts.add_argument("--method", default="sterling", choices=("sterling", "vi_only", "mm_only", "autoencoder"),
                    help="sterling (L_VI + L_MM), or an ablation: vi_only, mm_only, autoencoder (default sterling)")
    ts.add_argument("--epochs", type=int, default=50, help="passes over the dataset (thesis: 50)")
    ts.add_argument("--batch-size", type=int, default=128, help="samples per step (default 128)")
    ts.add_argument("--lr", type=float, default=3e-4, help="AdamW learning rate (default 3e-4)")
    ts.add_argument("--weight-decay", type=float, default=5e-5, help="AdamW weight decay (default 5e-5)")
    ts.add_argument("--w-vi", type=float, default=1.0, help="weight of L_VI (released code: 0.5)")
    ts.add_argument("--w-mm", type=float, default=1.0, help="weight of L_MM (released code: 0.5)")
    ts.add_argument("--seed", type=int, default=0, help="fixes initialisation, augmentation and batch order")
    ts.add_argument("--checkpoint-every", type=int, default=5, help="epochs between checkpoints")
    ts.add_argument("--quiet", action="store_true", help="no progress bar")
    ts.set_defaults(func=_cmd_train)

    cl = sub.add_parser("cluster", help="k-means on a model's representations of a dataset, k by silhouette")
    cl.add_argument("model", help="trained model folder (alignav train sterling)")
    cl.add_argument("dataset", help="dataset whose samples are clustered")
    cl.add_argument("--k-max", type=int, default=10, help="largest k tried (from 2)")
    cl.add_argument("--seed", type=int, default=0, help="k-means initialisation")
    cl.add_argument("--overwrite", action="store_true", help="replace MODEL/clusters")
    cl.set_defaults(func=_cmd_cluster)

    ut = sub.add_parser("utility", help="fit the utility u >= 0 (cost exp(-u)) from a ranking of the clusters")
    ut.add_argument("model", help="clustered model folder (alignav cluster)")
    ut.add_argument("--ranking", required=True, help="JSON, clusters best first, a group is a tie: '[[2], [0, 3], [1]]'")
    ut.add_argument("--loss", choices=("margin", "bradley_terry"), default="margin",
                    help="ranking loss: margin (hinge on ordered pairs) or bradley_terry (default margin)")
    ut.add_argument("--seed", type=int, default=0, help="initialisation of u")
    ut.add_argument("--overwrite", action="store_true", help="replace MODEL/utility")
    ut.set_defaults(func=_cmd_utility)

    br = bench.add_parser("representation", help="k-means accuracy of STERLING and its baselines on held-out runs")
    br.add_argument("--out", default="bench/results/representation.json", help=OUT_HELP)
    br.add_argument("--world", nargs="+", default=["collection"], help="worlds to record in (names or files)")
    br.add_argument("--train-seeds", nargs="+", type=int, default=[1, 2, 3, 4], help="recording seeds trained on")
    br.add_argument("--test-seeds", nargs="+", type=int, default=[101, 102],
                    help="recording seeds held out and scored")
    br.add_argument("--duration", type=float, default=60.0, help="sim seconds per run")
    br.add_argument("--epochs", type=int, default=50, help="training epochs per method (thesis: 50)")
    br.add_argument("--cache", default="runs/bench-cache", help="recordings, datasets and models are reused from here")
    br.add_argument("--methods", nargs="+", default=["sterling", "vi_only", "mm_only", "autoencoder", "pixels"],
                    help="representations compared (default all five)")
    br.add_argument("--seed", type=int, default=0, help=SEED_HELP)
    br.set_defaults(func=_cmd_bench_representation)

    bi2 = bench.add_parser("ipt", help="self-supervised IPT features on real BorealTC-layout data, runs held out whole")
    bi2.add_argument("--data", required=True, help="folder of <TERRAIN>/imu_XX.csv and pro_XX.csv")
    bi2.add_argument("--test-data", help="train on all of --data and test on this folder instead")
    bi2.add_argument("--out", default="bench/results/ipt.json", help=OUT_HELP)
    bi2.add_argument("--epochs", type=int, default=60, help="self-supervised training epochs")
    bi2.add_argument("--seed", type=int, default=0, help=SEED_HELP)
    bi2.set_defaults(func=_cmd_bench_ipt)

    from bench.navigation import METHODS as NAV_METHODS, NAV_WORLDS
    bn = bench.add_parser("navigation", help="closed-loop success, Hausdorff distance and aligned %% per world and method")
    bn.add_argument("--out", default="bench/results/navigation.json", help=OUT_HELP + "; a PNG per world too")
    bn.add_argument("--world", nargs="+", default=list(NAV_WORLDS), help="world names or files")
    bn.add_argument("--trials", type=int, default=5, help="trials per world and method, random start poses")
    bn.add_argument("--methods", nargs="+", default=list(NAV_METHODS), choices=NAV_METHODS, help="default all")
    bn.add_argument("--cache", default="runs/bench-cache", help="the representation benchmark's recordings and models")
    bn.add_argument("--epochs", type=int, default=50, help="STERLING epochs (a cached model is reused)")
    bn.add_argument("--seed", type=int, default=0, help=SEED_HELP)
    bn.set_defaults(func=_cmd_bench_navigation)

    from bench.patern import METHODS as PATERN_METHODS, PATERN_WORLDS
    bpt = bench.add_parser("patern", help="PATERN's tables: Hausdorff distance and aligned %% on novel terrain and at night",
                           description="Pre-adaptation data on cement, grass and marble rocks (day); evaluation worlds "
                                       "with known terrains only, pebble pavement, bush and tree shadows, and those two "
                                       "at night; methods geometric, rca, supervised, patern_minus, patern_plus.")
    bpt.add_argument("--out", default="bench/results/patern.json", help=OUT_HELP + "; a PNG per world too")
    bpt.add_argument("--world", nargs="+", default=list(PATERN_WORLDS), help="world names or files")
    bpt.add_argument("--trials", type=int, default=5, help="trials per world and method, random start poses")
    bpt.add_argument("--methods", nargs="+", default=list(PATERN_METHODS), choices=PATERN_METHODS,
                     help="default all")
    bpt.add_argument("--cache", default="runs/bench-cache", help="recordings and datasets are cached here")
    bpt.add_argument("--visual-steps", type=int, default=600, help="triplet training steps of f_vis (64 triplets each)")
    bpt.add_argument("--cost-shape", choices=("rank", "exp"), default="rank",
                     help="PATERN's patch cost: rank (as served: each ranked group's mean C = exp(-u) costs "
                          "rank / (groups - 1)) or exp (for comparison: C rescaled between the best and worst "
                          "groups only, which leaves a middle rank nearly free)")
    bpt.add_argument("--seed", type=int, default=0, help=SEED_HELP)
    bpt.set_defaults(func=_cmd_bench_patern)

    bp = bench.add_parser("planning", help="one planning step from a 640x480 JPEG: p50, p99, FLOPs, CPU GFLOP/s")
    bp.add_argument("--out", default="bench/results/planning.json", help=OUT_HELP)
    bp.add_argument("--frames", type=int, default=40, help="distinct JPEG frames cycled through")
    bp.set_defaults(func=_cmd_bench_planning)

    sv = sub.add_parser("serve", help="the HTTP/WebSocket API (docs at /docs) with in-process job workers",
                        description="Serve the API. Tokens come from ALIGNAV_TOKENS (role:token,...; roles robot, "
                        "operator, admin); without it an admin token is made in DATA_DIR/admin.token.")
    sv.add_argument("--host", default="127.0.0.1", help="bind address (default loopback only)")
    sv.add_argument("--port", type=int, default=8000, help="default 8000")
    sv.add_argument("--workers", type=int, help="in-process job consumers (env ALIGNAV_WORKERS; default 1; "
                    "0 leaves jobs to 'alignav worker' processes)")
    _add_store_args(sv)
    sv.set_defaults(func=_cmd_serve)

    ui = sub.add_parser("ui", help="the operator UI (viser, in a browser): rank clusters, deploy, watch robots drive",
                        description="The operator UI, a client of an alignav server's HTTP/WebSocket API: rank a "
                        "model's terrain clusters (one click per cluster), follow the utility fit, preview costmaps, "
                        "deploy, and start simulated robots that stream to /v1/stream, drawn on their live costmaps.")
    ui.add_argument("--server", required=True, help="the alignav API, e.g. http://127.0.0.1:8000")
    ui.add_argument("--token", required=True, help="an operator (or admin) token of that server")
    ui.add_argument("--robot-token", help="token the simulated robots stream with (robot role; default --token)")
    ui.add_argument("--host", default="127.0.0.1", help="address the UI listens on (default loopback only)")
    ui.add_argument("--port", type=int, default=8080, help="UI port (default 8080)")
    ui.add_argument("--robot", action="append", default=[], metavar="WORLD",
                    help="start a simulated robot in WORLD at launch (repeat for more; see 'alignav sim worlds')")
    ui.add_argument("--renderer", default="auto", choices=("auto", "egl", "tiny"), help="simulator renderer")
    ui.add_argument("--physics-hz", type=float, default=200.0,
                    help="simulated robots' physics rate (default 200; the benchmarks' 400 doubles its CPU time)")
    ui.set_defaults(func=_cmd_ui)

    wk = sub.add_parser("worker", help="job consumers only: run on other machines against a shared queue and store",
                        description="Consume jobs (build dataset, train, cluster, fit utility) from the queue. Point "
                        "--data-dir at the artifact store the API uses, --db-url at its metadata DB.")
    wk.add_argument("--threads", type=int, default=1, help="jobs run at once by this process")
    _add_store_args(wk)
    wk.set_defaults(func=_cmd_worker)

    bsv = bench.add_parser("serving", help="/v1/plan latency (1 client; 4 clients at 10 Hz) and WebSocket plans/s "
                           "against a real server")
    bsv.add_argument("--out", default="bench/results/serving.json", help=OUT_HELP)
    bsv.add_argument("--seconds", type=float, default=60.0, help="duration of the concurrent run")
    bsv.add_argument("--clients", type=int, default=4, help="concurrent clients of the second run")
    bsv.add_argument("--rate", type=float, default=10.0, help="requests per second per client")
    bsv.add_argument("--requests", type=int, default=300, help="sequential requests of the single client")
    bsv.set_defaults(func=_cmd_bench_serving)

    blv = bench.add_parser("live-view", help="costmap updates per second per robot in a real browser, N robots")
    blv.add_argument("--out", default="bench/results/live_view.json", help=OUT_HELP)
    blv.add_argument("--robots", type=int, default=2, help="simulated robots streaming at once")
    blv.add_argument("--seconds", type=float, default=30.0, help="measured window per configuration")
    blv.add_argument("--physics-hz", type=float, action="append", help="robots' physics rate (repeat; default 200)")
    blv.set_defaults(func=_cmd_bench_live_view)

    d = sub.add_parser("demo", help="the main job: API server + workers, operator UI and a simulated robot",
                       description="Start the API server (with job workers), make a first model through it on the "
                       "first run (record a simulated collection run, build its dataset, train STERLING, cluster, "
                       "a scripted first ranking, deploy), then the operator UI with a simulated robot driving by "
                       "/v1/stream. Prints the URLs; Ctrl-C stops everything. Later runs reuse the model.")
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
    d.set_defaults(func=_cmd_demo)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except AlignavError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except FileExistsError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
