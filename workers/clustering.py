"""The cluster job and the fit-utility job, on a model artifact.

``cluster``: encode one view of every sample of a dataset, run k-means for k = 2..K, keep the k with the
best silhouette score, and write ``MODEL/clusters/``: ``clusters.json`` (k, sizes, silhouette scores),
``clustering.npz`` (centroids, labels, the representations), one PNG grid of sample patches per
cluster, and ``embedding.png`` (a 2-D t-SNE of the representations coloured by cluster, and by tag
where the dataset has tags).

``fit_utility``: validate the operator's ranking against the clusters, train u >= 0 on the clustered
representations, and write ``MODEL/utility/`` (weights, ranking, per-cluster mean utility and cost).
Both write into a temporary folder renamed when complete.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import torch

from alignav.models.clustering import select_k
from alignav.models.config import UtilityConfig
from alignav.models.errors import ModelError
from alignav.models.sterling import encode_patches
from alignav.models.utility import (
    cost_from_utility,
    fit_utility,
    group_costs,
    rank_of,
    utility_of,
    validate_ranking,
)
from alignav.store.datasets import Dataset, open_dataset
from alignav.store.registry import load_model


def representative_views(ds: Dataset) -> np.ndarray:
    """One view per sample: the middle of its views (usually fully visible, neither nearest nor farthest)."""
    mid = ds.offsets[:-1] + (ds.offsets[1:] - ds.offsets[:-1]) // 2
    return np.asarray(ds.views[mid])


def _replace_dir(tmp: Path, final: Path, overwrite: bool) -> None:
    if final.exists():
        if not overwrite:
            shutil.rmtree(tmp, ignore_errors=True)
            raise ModelError(f"{final} exists; pass --overwrite to replace it")
        shutil.rmtree(final)
    os.replace(tmp, final)


def cluster(model_dir: str | Path, dataset_dir: str | Path, k_max: int = 10, seed: int = 0, overwrite: bool = False,
            grid_samples: int = 36) -> dict:
    model_dir = Path(model_dir)
    model = load_model(model_dir)
    ds = open_dataset(dataset_dir)
    views = representative_views(ds)
    z = encode_patches(model.visual, views)
    result = select_k(z, k_max=k_max, seed=seed)
    out = model_dir / "clusters"
    tmp = model_dir / ".clusters.partial"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    tags = np.array(ds.tags)
    summary = {"k": result.k, "silhouettes": result.silhouettes, "dataset": str(ds.root.resolve()),
               "clusters": []}
    rng = np.random.default_rng(seed)
    for c in range(result.k):
        members = np.flatnonzero(result.labels == c)
        picks = rng.choice(members, min(grid_samples, len(members)), replace=False)
        _draw_patch_grid(views[picks], tmp / f"cluster_{c:02d}.png")
        entry = {"id": c, "size": int(len(members)), "samples_png": f"cluster_{c:02d}.png"}
        if tags.any():
            names, counts = np.unique(tags[members], return_counts=True)
            entry["tags"] = {str(n): int(k) for n, k in zip(names, counts)}
        summary["clusters"].append(entry)
    np.savez(tmp / "clustering.npz", centroids=result.centroids, labels=result.labels, representations=z)
    (tmp / "clusters.json").write_text(json.dumps(summary, indent=1))
    draw_embedding(z, result.labels, tags if tags.any() else None, tmp / "embedding.png", seed)
    _replace_dir(tmp, out, overwrite)
    return summary


def _draw_patch_grid(patches: np.ndarray, out: Path, cols: int = 6) -> None:
    rows = int(np.ceil(len(patches) / cols))
    h, w = patches.shape[1:3]
    grid = np.full((rows * (h + 2), cols * (w + 2), 3), 255, dtype=np.uint8)
    for i, p in enumerate(patches):
        r, c = divmod(i, cols)
        grid[r * (h + 2):r * (h + 2) + h, c * (w + 2):c * (w + 2) + w] = p
    import cv2
    cv2.imwrite(str(out), cv2.cvtColor(cv2.resize(grid, None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST),
                                       cv2.COLOR_RGB2BGR))


def draw_embedding(z: np.ndarray, labels: np.ndarray, tags: np.ndarray | None, out: Path, seed: int = 0) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from sklearn.manifold import TSNE
    xy = TSNE(n_components=2, random_state=seed, perplexity=min(30, max(5, len(z) // 10)), init="pca").fit_transform(z)
    panels = [("cluster", labels)] + ([("tag", tags)] if tags is not None else [])
    fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 5))
    for ax, (name, values) in zip(np.atleast_1d(axes), panels):
        for v in np.unique(values):
            m = values == v
            ax.scatter(xy[m, 0], xy[m, 1], s=8, label=str(v))
        ax.set_title(f"t-SNE of representations, coloured by {name}")
        ax.legend(fontsize=7, markerscale=2, loc="best")
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)


def fit_ranking_utility(model_dir: str | Path, ranking, config: UtilityConfig = UtilityConfig(),
                        overwrite: bool = False, out: str | Path | None = None) -> dict:
    """Fit the utility of ``ranking`` into ``out`` (default ``MODEL/utility``); returns its report."""
    model_dir = Path(model_dir)
    clusters = model_dir / "clusters"
    if not (clusters / "clusters.json").exists():
        raise ModelError(f"{model_dir}: cluster it first (alignav cluster MODEL DATASET)")
    summary = json.loads((clusters / "clusters.json").read_text())
    groups = validate_ranking(ranking, [c["id"] for c in summary["clusters"]])
    data = np.load(clusters / "clustering.npz")
    z, labels = data["representations"], data["labels"]
    model, history = fit_utility(z, labels, groups, config)
    u = utility_of(model, z)
    ranks = rank_of(groups)
    per_cluster = [{"id": c["id"], "rank": ranks[c["id"]], "mean_utility": float(u[labels == c["id"]].mean()),
                    "mean_cost": float(cost_from_utility(u[labels == c["id"]].astype(np.float64)).mean())} for c in summary["clusters"]]
    out = model_dir / "utility" if out is None else Path(out)
    tmp = out.with_name(f".{out.name}.partial")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    torch.save({"state": model.state_dict(), "config": config.to_dict()}, tmp / "utility.pt")
    # The planner wants costs in [0, 1]: each ranked group's mean cost maps to rank / (groups - 1)
    # (models.utility.rank_calibrated_cost); best_cost and worst_cost are its two ends.
    rank_costs = group_costs(u, labels, groups)
    calibration = {"best_cost": rank_costs[0], "worst_cost": rank_costs[-1], "rank_costs": rank_costs}
    report = {"ranking": groups, "config": config.to_dict(), "final_loss": history[-1], "clusters": per_cluster,
              "calibration": calibration}
    (tmp / "utility.json").write_text(json.dumps(report, indent=1))
    _replace_dir(tmp, out, overwrite)
    return report
