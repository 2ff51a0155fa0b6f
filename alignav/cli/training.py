"""``alignav train``, ``alignav cluster`` and ``alignav utility``: a model from a dataset and a ranking.
The defaults are the algorithms' own (``alignav.models.config``)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from alignav.models.config import TRAINED_METHODS, UTILITY_LOSSES, TrainConfig, UtilityConfig

TRAIN = TrainConfig()
UTILITY = UtilityConfig()


def train(args: argparse.Namespace) -> int:
    from alignav.workers.training import train_model
    config = TrainConfig(method=args.method, epochs=args.epochs, batch_size=args.batch_size, lr=args.lr,
                         weight_decay=args.weight_decay, seed=args.seed, w_vi=args.w_vi, w_mm=args.w_mm,
                         checkpoint_every=args.checkpoint_every)
    out = train_model(args.dataset, args.out, config, progress=not args.quiet)
    metrics = json.loads((out / "metrics.json").read_text())
    print(f"{out}: {args.method}, {config.epochs} epochs in {metrics['train_seconds']:.0f} s, "
          f"final loss {metrics['final_loss']:.3f}; loss curve {out / 'loss.png'}")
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


def register(sub: argparse._SubParsersAction) -> None:
    tr = sub.add_parser("train", help="train terrain representations").add_subparsers(dest="train_command",
                                                                                     required=True)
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
    ts.add_argument("--quiet", action="store_true", help="no progress bar")
    ts.set_defaults(func=train)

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
