"""``alignav train``, ``alignav cluster`` and ``alignav utility``: a model from a dataset and a ranking.
The defaults are the algorithms' own (``alignav.models.config``)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from alignav.models.config import TRAINED_METHODS, UTILITY_LOSSES, VISUAL_ARCHS, TrainConfig, UtilityConfig

TRAIN = TrainConfig()
UTILITY = UtilityConfig()


def train(args: argparse.Namespace) -> int:
    from alignav.workers.training import train_model
    config = TrainConfig(method=args.method, epochs=args.epochs, batch_size=args.batch_size, lr=args.lr,
                         weight_decay=args.weight_decay, seed=args.seed, w_vi=args.w_vi, w_mm=args.w_mm,
                         checkpoint_every=args.checkpoint_every,
                         serve_arch=None if args.serve_arch == "none" else args.serve_arch,
                         distill_epochs=args.distill_epochs, distill_min_cosine=args.distill_min_cosine)
    out = train_model(args.dataset, args.out, config, progress=not args.quiet)
    metrics = json.loads((out / "metrics.json").read_text())
    d = metrics.get("distillation")
    distilled = ""
    if d and d["kept"]:
        distilled = (f"; distilled into {d['arch']} in {d['epochs']} epochs (median cosine "
                     f"{d['median_cosine_to_teacher']:.4f} to the trained encoder on its training views)")
    elif d:
        distilled = (f"; serves the trained {d['teacher_arch']} encoder: the {d['arch']} one distilled from it reached "
                     f"a median cosine of {d['median_cosine_to_teacher']:.3f}, below {d['min_cosine']}")
    print(f"{out}: {args.method}, {config.epochs} epochs in {metrics['train_seconds']:.0f} s, "
          f"final loss {metrics['final_loss']:.3f}{distilled}; loss curve {out / 'loss.png'}")
    return 0


def cluster(args: argparse.Namespace) -> int:
    from alignav.workers.clustering import cluster as cluster_model
    summary = cluster_model(args.model, args.dataset, k_max=args.k_max, seed=args.seed, overwrite=args.overwrite)
    print(f"k = {summary['k']} (silhouette {summary['silhouettes'][summary['k']]:.3f})")
    for c in summary["clusters"]:
        tags = ", ".join(f"{t} {n}" for t, n in sorted(c.get("tags", {}).items(), key=lambda kv: -kv[1])[:3])
        print(f"  cluster {c['id']:2d}: {c['size']:5d} samples  {Path(args.model) / 'clusters' / c['samples_png']}"
              + (f"  ({tags})" if tags else ""))
    print(f"embedding plot: {Path(args.model) / 'clusters' / 'embedding.png'}")
    return 0


def utility(args: argparse.Namespace) -> int:
    from alignav.models.utility import RankingError
    from alignav.workers.clustering import fit_ranking_utility
    try:
        ranking = json.loads(args.ranking)
    except json.JSONDecodeError as err:
        raise RankingError(f"--ranking is not JSON ({err.msg}); write it like '[[2], [0, 3], [1]]'") from None
    report = fit_ranking_utility(args.model, ranking, UtilityConfig(loss=args.loss, seed=args.seed),
                                 overwrite=args.overwrite)
    for c in sorted(report["clusters"], key=lambda c: c["rank"]):
        print(f"  rank {c['rank']}: cluster {c['id']:2d}  utility {c['mean_utility']:.3f}  cost {c['mean_cost']:.3f}")
    return 0


def train_voila(args: argparse.Namespace) -> int:
    from alignav.models.errors import AlignavError
    from alignav.sim.worlds import load_world
    if len(args.world) != len(args.demo):
        raise AlignavError(f"give one --world per demonstration: {len(args.demo)} demos, {len(args.world)} worlds")
    worlds = [load_world(w) for w in args.world]  # bad inputs are refused before anything loads or trains
    from alignav.store.demos import read_demo_frames
    tasks = [(world, read_demo_frames(d, topic=args.topic)) for world, d in zip(worlds, args.demo)]
    from alignav.models.rae import RaeConfig
    from alignav.workers.voila import VoilaConfig
    from alignav.workers.voila import train_voila as run
    if not 0.0 <= args.start_along_route <= 1.0:
        raise AlignavError("--start-along-route is a share of episodes, 0 to 1")
    config = VoilaConfig(method=args.method, steps=args.steps, random_frames=args.random_frames, seed=args.seed,
                         learning_starts=min(1000, max(1, args.steps // 10)), start_along_route=args.start_along_route,
                         rae=RaeConfig(epochs=args.rae_epochs))
    demos = [str(Path(d).resolve()) for d in args.demo]
    out = run(tasks, args.out, config, progress=not args.quiet,
              lineage={"demo": demos[0] if len(demos) == 1 else demos, "world_file": [w.source for w in worlds]})
    metrics = json.loads((out / "metrics.json").read_text())
    episodes = metrics["episodes"]
    last = episodes[-20:]
    print(f"{out}: {args.method}, {config.steps} steps in {metrics['train_minutes']:.1f} min, {len(episodes)} episodes"
          + (f", mean reward of the last {len(last)} {sum(e['reward'] for e in last) / len(last):.2f}" if last else "")
          + f"; reward curve {out / 'reward.png'}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    tr = sub.add_parser("train", help="train terrain representations (sterling) or a driving policy (voila)")
    tr = tr.add_subparsers(dest="train_command", required=True)
    ts = tr.add_parser("sterling", help="STERLING (or an ablation) on a dataset; resumable, checkpointed, seeded")
    ts.add_argument("dataset", help="dataset folder (alignav dataset build)")
    ts.add_argument("--out", required=True, help="model artifact folder to create (resumes MODEL.partial if present)")
    ts.add_argument("--method", default=TRAIN.method, choices=TRAINED_METHODS,
                    help="sterling (L_VI + L_MM), or an ablation: vi_only, mm_only, autoencoder (default %(default)s)")
    ts.add_argument("--epochs", type=int, default=TRAIN.epochs, help="passes over the dataset (default %(default)s, "
                    "as the thesis)")
    ts.add_argument("--batch-size", type=int, default=TRAIN.batch_size, help="samples per step (default %(default)s)")
    ts.add_argument("--lr", type=float, default=TRAIN.lr, help="AdamW learning rate (default %(default)s)")
    ts.add_argument("--weight-decay", type=float, default=TRAIN.weight_decay,
                    help="AdamW weight decay (default %(default)s)")
    ts.add_argument("--w-vi", type=float, default=TRAIN.w_vi, help="weight of L_VI (default %(default)s; "
                    "released code: 0.5)")
    ts.add_argument("--w-mm", type=float, default=TRAIN.w_mm, help="weight of L_MM (default %(default)s; "
                    "released code: 0.5)")
    ts.add_argument("--seed", type=int, default=TRAIN.seed, help="fixes initialisation, augmentation and batch order")
    ts.add_argument("--checkpoint-every", type=int, default=TRAIN.checkpoint_every,
                    help="epochs between checkpoints (default %(default)s)")
    ts.add_argument("--serve-arch", default=TRAIN.serve_arch, choices=(*VISUAL_ARCHS, "none"),
                    help="the lighter encoder the trained one is distilled into, which the model then serves "
                         "(default %(default)s, a third of the work a patch; 'none' serves the trained encoder)")
    ts.add_argument("--distill-epochs", type=int, default=TRAIN.distill_epochs,
                    help="distillation epochs (default: half of --epochs)")
    ts.add_argument("--distill-min-cosine", type=float, default=TRAIN.distill_min_cosine,
                    help="the distilled encoder serves only if its median cosine to the trained one on the training "
                         "views is at least this (default %(default)s); otherwise the trained one serves")
    ts.add_argument("--quiet", action="store_true", help="no progress bar")
    ts.set_defaults(func=train)

    tv = tr.add_parser("voila", help="VOILA: a driving policy from one demonstration video, by RL in simulation",
                       description="Learns to drive the route a demonstration shows (dissertation chapter 3): the demo's "
                       "ORB features, random rollouts of the robot's camera in WORLD, a regularised autoencoder of them, "
                       "then SAC on the autoencoder's latent of the last 3 views (or the laser scan, --method "
                       "voila_lidar), rewarded by keypoint match density against the demo. Seeded; checkpointed every "
                       "2000 steps; a killed run resumes from POLICY.partial when started again with the same arguments.")
    tv.add_argument("demo", nargs="+", help="the demonstration: a video (MP4/MOV/AVI), a folder of images or a bag; "
                    "several, each with its --world, train one policy on all (an episode draws one)")
    tv.add_argument("--world", required=True, nargs="+", help="built-in name or world file the robot learns in, one per demo")
    tv.add_argument("--out", required=True, help="policy artifact folder to create")
    tv.add_argument("--method", choices=("voila", "voila_lidar"), default="voila",
                    help="the policy's state: the camera's latent (voila) or the laser scan (voila_lidar)")
    tv.add_argument("--steps", type=int, default=30_000, help="SAC environment steps (default %(default)s; thesis 100 k)")
    tv.add_argument("--random-frames", type=int, default=3000, help="random-rollout frames for the autoencoder")
    tv.add_argument("--rae-epochs", type=int, default=20, help="autoencoder epochs (default %(default)s)")
    tv.add_argument("--start-along-route", type=float, default=0.0, metavar="SHARE",
                    help="the share of training episodes that start at a random place along the world's route instead "
                    "of its start (default 0, the thesis's)")
    tv.add_argument("--topic", help="the image topic, when the demo is a bag with several")
    tv.add_argument("--seed", type=int, default=0, help="fixes rollouts, starts, initialisation and sampling")
    tv.add_argument("--quiet", action="store_true", help="no progress bars")
    tv.set_defaults(func=train_voila)

    cl = sub.add_parser("cluster", help="k-means on a model's representations of a dataset, k by silhouette")
    cl.add_argument("model", help="trained model folder (alignav train sterling)")
    cl.add_argument("dataset", help="dataset whose samples are clustered")
    cl.add_argument("--k-max", type=int, default=10, help="largest k tried (from 2)")
    cl.add_argument("--seed", type=int, default=0, help="k-means initialisation")
    cl.add_argument("--overwrite", action="store_true", help="replace MODEL/clusters")
    cl.set_defaults(func=cluster)

    ut = sub.add_parser("utility", help="fit the utility u >= 0 (cost exp(-u)) from a ranking of the clusters")
    ut.add_argument("model", help="clustered model folder (alignav cluster)")
    ut.add_argument("--ranking", required=True,
                    help="JSON, clusters best first, a group is a tie: '[[2], [0, 3], [1]]'")
    ut.add_argument("--loss", choices=UTILITY_LOSSES, default=UTILITY.loss,
                    help="ranking loss: margin (hinge on ordered pairs) or bradley_terry (default %(default)s)")
    ut.add_argument("--seed", type=int, default=UTILITY.seed, help="initialisation of u")
    ut.add_argument("--overwrite", action="store_true", help="replace MODEL/utility")
    ut.set_defaults(func=utility)
