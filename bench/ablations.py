"""Ablations of STERLING's training on a validation split of the *training* runs (never the held-out runs).

    alignav bench ablations --variants baseline augment.blur_p=0 w_vi=0.5 --seeds 0 1

The representation benchmark trains on collection runs 1 to 4 and scores on runs 101 and 102. Here the
training runs are split: models train on runs 1 to 3 and are scored on run 4, so that choosing a setting
never looks at the held-out runs. A variant is ``baseline`` (``TrainConfig``'s defaults) or comma-separated
``field=value`` overrides of ``TrainConfig`` (``method=mm_only``, ``epochs=100``, ``augment.blur_p=0``).
Per variant and seed: k-means accuracy on the validation run (k = terrains, Hungarian matching), a linear
probe's accuracy (is the terrain in the representation at all, or only badly clustered?), each terrain's
recall under the matching and the pairs k-means confuses most. Models are cached like the representation
benchmark's, so a cut run resumes.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
from pathlib import Path

import numpy as np
import torch
from sklearn.linear_model import LogisticRegression

from alignav.bench.report import save
from alignav.bench.representation import dataset_for, recordings
from alignav.models.clustering import kmeans, matched_tags
from alignav.models.config import AugmentSettings, TrainConfig
from alignav.models.sterling import encode_patches
from alignav.store.datasets import open_dataset
from alignav.store.registry import load_model
from alignav.workers.clustering import representative_views
from alignav.workers.training import train_model

log = logging.getLogger(__name__)


def parse_variant(text: str, epochs: int) -> TrainConfig:
    """``baseline`` or ``field=value,...`` -> the TrainConfig it names (values parsed as the field's type)."""
    config = TrainConfig(epochs=epochs)
    if text == "baseline":
        return config
    top: dict = {}
    aug: dict = {}
    for item in text.split(","):
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"variant {text!r}: {item!r} is not field=value")
        target, fields, name = (aug, AugmentSettings, key[len("augment."):]) if key.startswith("augment.") \
            else (top, TrainConfig, key)
        kinds = {f.name: f.type for f in dataclasses.fields(fields)}
        if name not in kinds or name == "augment":
            raise ValueError(f"variant {text!r}: {key!r} is not a training setting ({', '.join(kinds)})")
        optional = lambda parse: lambda v: None if v.lower() == "none" else parse(v)  # noqa: E731
        kind = {"int": int, "float": float, "str": str, "str | None": optional(str),  # annotations are strings here
                "int | None": optional(int)}[str(kinds[name])]
        target[name] = kind(value)
    if aug:
        top["augment"] = dataclasses.replace(config.augment, **aug)
    return dataclasses.replace(config, **top)


def confusion(labels: np.ndarray, tags: np.ndarray) -> dict:
    """Each terrain's recall after Hungarian matching, and the (terrain, taken for) pairs with the most samples."""
    taken = matched_tags(labels, tags)
    recall = {str(t): float(np.mean(taken[tags == t] == t)) for t in np.unique(tags)}
    pairs: dict[tuple[str, str], int] = {}
    for t, g in zip(tags, taken):
        if t != g:
            pairs[(str(t), str(g))] = pairs.get((str(t), str(g)), 0) + 1
    worst = sorted(pairs.items(), key=lambda kv: -kv[1])[:4]
    return {"accuracy": float(np.mean(taken == tags)), "recall": recall,
            "confused": [{"terrain": a, "taken_for": b, "samples": n} for (a, b), n in worst]}


def projected(model, z: np.ndarray) -> np.ndarray | None:
    """The representations through the VICReg projector (where L_VI and L_MM pull views together),
    L2-normalised; None for a method without one (the autoencoder)."""
    if getattr(model, "projector", None) is None:
        return None
    with torch.no_grad():
        p = model.projector(torch.as_tensor(z)).numpy()
    return p / np.maximum(np.linalg.norm(p, axis=1, keepdims=True), 1e-12)


def score(model_dir: Path, train_ds, val_ds, seed: int) -> dict:
    model = load_model(model_dir)
    z_val = encode_patches(model.visual, representative_views(val_ds))
    z_train = encode_patches(model.visual, representative_views(train_ds))
    tags_val, tags_train = np.array(val_ds.tags), np.array(train_ds.tags)
    k = len(np.unique(tags_val))
    labels = kmeans(z_val, k, seed).labels_
    probe = LogisticRegression(max_iter=3000).fit(z_train, tags_train).score(z_val, tags_val)
    metrics = json.loads((model_dir / "metrics.json").read_text())
    c = confusion(labels, tags_val)
    p_val = projected(model, z_val)
    extra = {} if p_val is None else {
        "projected_kmeans_accuracy": confusion(kmeans(p_val, k, seed).labels_, tags_val)["accuracy"]}
    return {"kmeans_accuracy": c.pop("accuracy"), "probe_accuracy": float(probe),
            "train_seconds": metrics["train_seconds"]} | extra | c


def main(out: str, variants: list[str], seeds: list[int], epochs: int, cache: str, world: str = "collection",
         train_seeds: tuple[int, ...] = (1, 2, 3), val_seeds: tuple[int, ...] = (4,), duration_s: float = 60.0) -> int:
    cache_dir = Path(cache)
    configs = {v: parse_variant(v, epochs) for v in variants}  # every variant parsed before any trains
    train_bags = recordings(world, list(train_seeds), duration_s, cache_dir)
    val_bags = recordings(world, list(val_seeds), duration_s, cache_dir)
    train_ds = open_dataset(dataset_for(train_bags, f"{world}-abl-train-{len(train_seeds)}x{int(duration_s)}s", cache_dir))
    val_ds = open_dataset(dataset_for(val_bags, f"{world}-abl-val-{len(val_seeds)}x{int(duration_s)}s", cache_dir))
    results: dict = {"world": world, "train_runs": list(train_seeds), "validation_runs": list(val_seeds),
                     "train_samples": len(train_ds), "validation_samples": len(val_ds), "epochs": epochs,
                     "seeds": seeds, "variants": {}}
    for variant, config in configs.items():
        per_seed = {}
        for seed in seeds:
            cfg = dataclasses.replace(config, seed=seed)
            model_dir = cache_dir / "models" / f"{train_ds.root.name}-abl-{_config_digest(cfg)}"
            if not model_dir.exists():
                log.info("training %s seed %d", variant, seed)
                train_model(train_ds.root, model_dir, cfg)
            per_seed[str(seed)] = s = score(model_dir, train_ds, val_ds, seed)
            log.info("%-40s seed %d: k-means %.3f  probe %.3f  confused %s", variant, seed, s["kmeans_accuracy"],
                     s["probe_accuracy"], ", ".join(f"{p['terrain']}->{p['taken_for']} {p['samples']}"
                                                   for p in s["confused"][:2]))
        acc = np.array([s["kmeans_accuracy"] for s in per_seed.values()])
        probe = np.array([s["probe_accuracy"] for s in per_seed.values()])
        results["variants"][variant] = {"config": config.to_dict(), "kmeans_accuracy": float(acc.mean()),
                                        "kmeans_accuracy_std": float(acc.std()), "probe_accuracy": float(probe.mean()),
                                        "per_seed": per_seed}
        proj = [s["projected_kmeans_accuracy"] for s in per_seed.values() if "projected_kmeans_accuracy" in s]
        if len(proj) == len(per_seed):
            results["variants"][variant] |= {"projected_kmeans_accuracy": float(np.mean(proj)),
                                             "projected_kmeans_accuracy_std": float(np.std(proj))}
    return save(out, results, markdown)


def _config_digest(config: TrainConfig) -> str:
    return hashlib.sha1(json.dumps(config.to_dict(), sort_keys=True).encode()).hexdigest()[:10]


def markdown(r: dict) -> str:
    lines = [f"STERLING ablations: trained on {r['world']} runs {r['train_runs']} ({r['train_samples']} samples), "
             f"scored on validation run(s) {r['validation_runs']} ({r['validation_samples']} samples); the held-out "
             f"runs are not used. {r['epochs']} epochs unless the variant says otherwise; seeds {r['seeds']}.", "",
             "| variant | k-means accuracy | per seed | k-means on the projector's output | linear probe | "
             "most confused (first seed) |",
             "| --- | --- | --- | --- | --- | --- |"]
    for name, v in r["variants"].items():
        first = v["per_seed"][str(r["seeds"][0])]
        confused = "; ".join(f"{p['terrain']} as {p['taken_for']} ({p['samples']})" for p in first["confused"][:3])
        seeds = " / ".join(f"{s['kmeans_accuracy']:.3f}" for s in v["per_seed"].values())
        proj = (f"{v['projected_kmeans_accuracy']:.3f} +- {v['projected_kmeans_accuracy_std']:.3f}"
                if "projected_kmeans_accuracy" in v else "-")
        lines.append(f"| {name} | {v['kmeans_accuracy']:.3f} +- {v['kmeans_accuracy_std']:.3f} | {seeds} | {proj} | "
                     f"{v['probe_accuracy']:.3f} | {confused} |")
    return "\n".join(lines) + "\n"
