"""Representation benchmark (the thesis's k-means accuracy table, in simulation).

    alignav bench representation --out bench/results/representation.json [--world W ...]

Records (or reuses, from ``--cache``) training runs and held-out runs of exploration in each world,
builds a training and a held-out dataset, trains every method on the training runs with the same
settings (``sterling``, ``vi_only``, ``mm_only``, ``autoencoder``; ``pixels`` needs no training),
encodes one view of every held-out sample and clusters it. Per method: k-means accuracy with k = the
number of terrains (Hungarian matching against tags), NMI, the k the silhouette score picks, and
training time. For STERLING it also checks the utility: a scripted operator ranks the training
clusters by the world's preference order applied to each cluster's majority tag, and the mean cost
of the held-out samples of each cluster must follow that ranking.
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from pathlib import Path

import numpy as np
from sklearn.preprocessing import StandardScaler

from alignav.bench.report import save
from alignav.models.clustering import kmeans, majority_tags, matched_accuracy, nmi, select_k
from alignav.models.config import SERVE_ARCH, TRAINED_METHODS, VISUAL_ARCH, TrainConfig
from alignav.models.serving import choose_serving, encode_with
from alignav.models.sterling import encode_patches, pixel_features
from alignav.models.utility import UtilityConfig, cost_from_utility, fit_utility, utility_of
from alignav.sim.record import record
from alignav.sim.worlds import load_world
from alignav.store.datasets import build_dataset, open_dataset
from alignav.store.profiles import builtin_profiles, load_profile
from alignav.store.registry import load_model, load_teacher_visual
from alignav.workers.clustering import representative_views
from alignav.workers.training import train_model

log = logging.getLogger(__name__)
METHOD_ORDER = ("sterling", "vi_only", "mm_only", "autoencoder", "pixels")


# What each cached product depends on: the code that made it, less modules that cannot change it, so
# that e.g. a planner change does not re-record every bag and retrain every model.
RECORDER_SOURCES = ("sim", "models/__init__.py", "models/geometry.py", "models/errors.py")
NOT_RECORDER = ("sim/navigate.py", "sim/live.py", "sim/base_control.py",  # closed-loop driving records nothing
                "sim/generate.py", "sim/demonstrate.py", "sim/roads.py",  # nor does writing world files or filming demos
                "sim/voila_env.py", "sim/policy_drive.py",  # VOILA's RL environment, its robot driving by the service
                "sim/people.py", "sim/social_drive.py",  # people, and the planners driving among them
                "sim/t_junction.py", "sim/teleop.py", "sim/scand_bag.py")  # the T-junction; driving by hand, its bags
TRAINING_SOURCES = ("store", "models", "workers")
# Serving: arcs and commands, costmaps, how an encoder is served; no dataset or training code imports them.
NOT_TRAINING = ("models/planner.py", "models/costmap.py", "models/costmodel.py", "models/serving.py",
                "store/costcache.py", "store/machine.py", "store/service.py",
                "models/voila.py", "models/rae.py", "store/demos.py",  # VOILA's reward, state encoder and demonstrations,
                "workers/voila.py", "models/gaifo.py", "workers/gaifo.py",  # its jobs: nothing STERLING trains on
                "models/voila_config.py", "models/actor.py", "models/drive.py", "store/policies.py",
                "workers/policies.py", "workers/demonstrations.py",
                "models/social.py", "models/social_force.py", "models/classical.py", "store/pedestrians.py",  # people
                "models/social_bc.py", "models/social_features.py", "models/medirl.py", "models/path_policies.py",
                "models/social_config.py",
                "store/social_demos.py",  # the learned social planners and their demonstrations
                # the service's ledger, metadata rows and artifact layout: training reads and writes plain folders
                "store/artifacts.py", "store/db.py", "store/history.py", "store/jobs.py", "store/schema.py",
                "workers/jobs.py")
PROFILE = "husky-sim"  # the robot profile the benchmarks' datasets are cut with (its YAML is in their key)


def source_digest(*sources: str, exclude: tuple[str, ...] = ()) -> str:
    """8 hex digits of the Python sources (packages or single files) less ``exclude``: cached results made
    by other code are not reused."""
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha1()
    for source in sources:
        files = [root / source] if source.endswith(".py") else sorted((root / source).rglob("*.py"))
        for path in files:
            rel = path.relative_to(root).as_posix()
            if rel not in exclude:
                h.update(rel.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()[:8]


def recordings(world: str, seeds: list[int], duration_s: float, cache: Path) -> list[Path]:
    """Bags of the world's exploration runs, recorded once per world layout, terrain library and simulator code."""
    spec = load_world(world)
    code = source_digest(*RECORDER_SOURCES, exclude=NOT_RECORDER)
    key = hashlib.sha1(f"{spec.fingerprint()}-{code}".encode()).hexdigest()[:12]
    out = []
    for seed in seeds:
        bag = cache / "bags" / f"{spec.name}-{key}-{int(duration_s)}s-seed{seed}.mcap"
        if not bag.exists():
            bag.parent.mkdir(parents=True, exist_ok=True)
            record(spec, duration_s, seed, bag, progress=True)
        out.append(bag)
    return out


def dataset_for(bags: list[Path], name: str, cache: Path) -> Path:
    """The dataset of these bags, built once: its folder is named after ``name``, the bags' names, the robot
    profile and the code that cuts datasets and trains on them (models trained on it are cached under its name)."""
    profile = builtin_profiles()[PROFILE]
    parts = [source_digest(*TRAINING_SOURCES, exclude=NOT_TRAINING), profile.read_text(), *(b.name for b in bags)]
    digest = hashlib.sha1("\n".join(parts).encode()).hexdigest()[:12]
    path = cache / "datasets" / f"{name}-{digest}"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        build_dataset(bags, load_profile(profile), path)
    return path


def evaluate(z: np.ndarray, tags: np.ndarray, seed: int = 0, k_max: int = 12) -> dict:
    n_tags = len(np.unique(tags))
    labels = kmeans(z, n_tags, seed).labels_
    chosen = select_k(z, k_max=k_max, seed=seed)
    return {"kmeans_accuracy": matched_accuracy(labels, tags), "nmi": nmi(labels, tags), "k": chosen.k,
            "k_tags": n_tags, "silhouette_k_accuracy": matched_accuracy(chosen.labels, tags)}


def utility_check(z_train: np.ndarray, tags_train: np.ndarray, z_test: np.ndarray, tags_test: np.ndarray,
                  preference: dict[str, int], seed: int = 0) -> dict:
    """Scripted operator on the silhouette-chosen training clusters; held-out costs per cluster must follow it."""
    clusters = select_k(z_train, k_max=12, seed=seed)
    major = majority_tags(clusters.labels, tags_train)
    ranks = {c: preference.get(t, len(preference)) for c, t in major.items()}
    groups = [[c for c in ranks if ranks[c] == r] for r in sorted(set(ranks.values()))]
    model, _ = fit_utility(z_train, clusters.labels, groups, UtilityConfig(seed=seed))
    test_labels = clusters.assign(z_test)
    cost = cost_from_utility(utility_of(model, z_test))
    per = {}
    for c in range(clusters.k):
        m = test_labels == c
        if m.any():
            per[c] = {"rank": ranks[c], "majority_tag": major[c], "held_out_samples": int(m.sum()),
                      "mean_cost": float(cost[m].mean())}
    # Ordered: every cluster of a better rank has a lower mean cost than every cluster of a worse rank.
    violations = sum(1 for a in per.values() for b in per.values()
                     if a["rank"] < b["rank"] and a["mean_cost"] >= b["mean_cost"])
    return {"k": clusters.k, "ranking": groups, "clusters": per, "order_violations": violations}


def model_dir(cache_dir: Path, train_ds, config: TrainConfig) -> Path:
    """Where the benchmarks keep a model trained on ``train_ds`` with ``config`` (its method, architecture, the
    encoder it is distilled into, epochs and seed name it)."""
    served = f"-to-{config.deployed_arch}" if config.distills else ""
    return (cache_dir / "models" /
            f"{train_ds.root.name}-{config.method}-{config.visual_arch}{served}-e{config.epochs}-s{config.seed}")


def method_entry(method: str, train_ds, test_views: np.ndarray, test_tags: np.ndarray, epochs: int, seed: int,
                 arch: str, cache_dir: Path, preference: dict[str, int], serve_arch: str | None = SERVE_ARCH) -> dict:
    """One method trained (or reused from the cache) at one training seed, scored on the held-out views:
    the encoder the model serves (distilled into ``serve_arch`` unless None) and, under ``teacher``, the
    one training made before distillation."""
    if method == "pixels":
        t0 = time.perf_counter()
        scaler = StandardScaler().fit(pixel_features(representative_views(train_ds)))
        z = scaler.transform(pixel_features(test_views))
        return evaluate(z, test_tags, seed) | {"train_seconds": time.perf_counter() - t0}
    config = TrainConfig(method=method, epochs=epochs, seed=seed, visual_arch=arch, serve_arch=serve_arch)
    where = model_dir(cache_dir, train_ds, config)
    if not where.exists():
        train_model(train_ds.root, where, config)
    metrics = json.loads((where / "metrics.json").read_text())
    visual = load_model(where).visual
    z = encode_patches(visual, test_views)
    entry = evaluate(z, test_tags, seed) | {"train_seconds": metrics["train_seconds"]}
    teacher = load_teacher_visual(where)
    if teacher is not None:
        z_teacher = encode_patches(teacher, test_views)
        cosine = np.sum(z * z_teacher, axis=1)  # both unit vectors
        entry["teacher"] = {k: v for k, v in evaluate(z_teacher, test_tags, seed).items()
                            if k in ("kmeans_accuracy", "nmi")} | {
            "arch": arch, "held_out_median_cosine": float(np.median(cosine)),
            "held_out_p10_cosine": float(np.percentile(cosine, 10)),
            "train_seconds": metrics["distillation"]["teacher_seconds"]}
    if method == "sterling":
        z_train = encode_patches(visual, representative_views(train_ds))
        entry["utility_check"] = utility_check(z_train, np.array(train_ds.tags), z, test_tags, preference, seed)
        # The same held-out views through the encoder as the server would serve it (calibrated on the model's
        # own views, chosen by measurement on this machine): the figure must not move with the serving path.
        encoder, report = choose_serving(visual, np.load(where / "calibration_views.npy"))
        served = evaluate(encode_with(encoder, test_views), test_tags, seed)
        entry["served"] = {"path": report.chosen, "kmeans_accuracy": served["kmeans_accuracy"],
                           "nmi": served["nmi"], "accuracy_change": served["kmeans_accuracy"] - entry["kmeans_accuracy"]}
    return entry


SEED_MEANS = ("kmeans_accuracy", "nmi", "silhouette_k_accuracy", "train_seconds")


def over_seeds(per_seed: dict[int, dict]) -> dict:
    """The first seed's entry with each figure of ``SEED_MEANS`` replaced by its mean over the seeds, its
    standard deviation beside it (``<figure>_std``, population) and every seed's entry under ``per_seed``."""
    first = per_seed[min(per_seed)]
    out = dict(first)
    for key in SEED_MEANS:
        values = np.array([e[key] for e in per_seed.values()], dtype=float)
        out[key], out[f"{key}_std"] = float(values.mean()), float(values.std())
    out["per_seed"] = {str(s): {k: v for k, v in e.items() if k != "utility_check"} for s, e in per_seed.items()}
    if all("teacher" in e for e in per_seed.values()):
        acc = np.array([e["teacher"]["kmeans_accuracy"] for e in per_seed.values()])
        out["teacher"] = {"arch": first["teacher"]["arch"], "kmeans_accuracy": float(acc.mean()),
                          "kmeans_accuracy_std": float(acc.std()),
                          "held_out_median_cosine": float(np.median([e["teacher"]["held_out_median_cosine"]
                                                                     for e in per_seed.values()]))}
    if all("served" in e for e in per_seed.values()):
        change = np.array([e["served"]["accuracy_change"] for e in per_seed.values()])
        out["served"] = {"paths": sorted({e["served"]["path"] for e in per_seed.values()}),
                         "kmeans_accuracy": float(np.mean([e["served"]["kmeans_accuracy"] for e in per_seed.values()])),
                         "max_abs_accuracy_change": float(np.abs(change).max())}
    return out


def main(out: str, worlds: list[str], train_seeds: list[int], test_seeds: list[int], duration_s: float, epochs: int,
         cache: str, methods: list[str], seeds: list[int], arch: str = VISUAL_ARCH,
         serve_arch: str | None = SERVE_ARCH) -> int:
    cache_dir = Path(cache)
    tag = "+".join(Path(w).stem for w in worlds)
    train_bags = [b for w in worlds for b in recordings(w, train_seeds, duration_s, cache_dir)]
    test_bags = [b for w in worlds for b in recordings(w, test_seeds, duration_s, cache_dir)]
    train_ds = open_dataset(dataset_for(train_bags, f"{tag}-train-{len(train_seeds)}x{int(duration_s)}s", cache_dir))
    test_ds = open_dataset(dataset_for(test_bags, f"{tag}-test-{len(test_seeds)}x{int(duration_s)}s", cache_dir))
    test_tags = np.array(test_ds.tags)
    test_views = representative_views(test_ds)
    preference = load_world(worlds[0]).preference_rank()
    results = {"worlds": worlds, "train_samples": len(train_ds), "test_samples": len(test_ds),
               "terrains": sorted(set(test_tags)), "epochs": epochs, "seeds": list(seeds), "visual_arch": arch,
               "serve_arch": serve_arch if serve_arch not in (None, arch) else None, "methods": {}}
    for method in [m for m in METHOD_ORDER if m in methods]:
        per_seed = {}
        for seed in seeds:
            per_seed[seed] = e = method_entry(method, train_ds, test_views, test_tags, epochs, seed, arch, cache_dir,
                                              preference, serve_arch)
            log.info("%-12s seed %d: accuracy %.3f  nmi %.3f  k %d  train %.0f s", method, seed,
                     e["kmeans_accuracy"], e["nmi"], e["k"], e["train_seconds"])
        results["methods"][method] = entry = over_seeds(per_seed)
        log.info("%-12s accuracy %.3f +- %.3f over %d seeds", method, entry["kmeans_accuracy"],
                 entry["kmeans_accuracy_std"], len(seeds))
    return save(out, results, markdown)


def markdown(r: dict) -> str:
    lines = [f"Held-out k-means accuracy over {len(r['terrains'])} terrains ({', '.join(r['terrains'])}); "
             f"{r['train_samples']} training and {r['test_samples']} held-out samples, {r['epochs']} epochs.", "",
             f"Means and standard deviations over training seeds {', '.join(map(str, r.get('seeds', [0])))}; "
             f"visual encoder {r.get('visual_arch', 'stride2-4stage')}"
             + (f", distilled into {r['serve_arch']}, which serves (the figures are the served encoder's)."
                if r.get("serve_arch") else "."), "",
             "| method | k-means accuracy (k = terrains) | per seed | NMI | silhouette k (first seed) "
             "| accuracy at silhouette k | train s |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for m, e in r["methods"].items():
        seeds = " / ".join(f"{s['kmeans_accuracy']:.3f}" for s in e.get("per_seed", {}).values())
        lines.append(f"| {m} | {e['kmeans_accuracy']:.3f} +- {e.get('kmeans_accuracy_std', 0.0):.3f} | {seeds} | "
                     f"{e['nmi']:.3f} | {e['k']} | {e['silhouette_k_accuracy']:.3f} | {e['train_seconds']:.0f} |")
    teachers = {m: e["teacher"] for m, e in r["methods"].items() if "teacher" in e}
    if teachers:
        lines += ["", "Before distillation (the encoder each method trained), and the distilled one's agreement with it on "
                      "the held-out views:", "",
                  "| method | trained encoder | k-means accuracy | distilled | median cosine to the trained encoder |",
                  "| --- | --- | --- | --- | --- |"]
        for m, t in teachers.items():
            e = r["methods"][m]
            lines.append(f"| {m} | {t['arch']} | {t['kmeans_accuracy']:.3f} +- {t['kmeans_accuracy_std']:.3f} | "
                         f"{e['kmeans_accuracy']:.3f} +- {e.get('kmeans_accuracy_std', 0.0):.3f} | "
                         f"{t['held_out_median_cosine']:.4f} |")
    served = r["methods"].get("sterling", {}).get("served")
    if served:
        lines += ["", f"STERLING served as the server would ({', '.join(served['paths'])}, chosen by measurement on "
                      f"this machine): k-means accuracy {served['kmeans_accuracy']:.3f}, at most "
                      f"{served['max_abs_accuracy_change']:.3f} from float32 at any seed."]
    u = r["methods"].get("sterling", {}).get("utility_check")
    if u:
        lines += ["", f"Utility (STERLING at the first seed, scripted operator, {u['k']} clusters): held-out mean cost per cluster, "
                      f"{u['order_violations']} order violations.", "", "| cluster | majority tag | rank | held-out samples | mean cost |",
                  "| --- | --- | --- | --- | --- |"]
        for c, e in sorted(u["clusters"].items(), key=lambda kv: kv[1]["rank"]):
            lines.append(f"| {c} | {e['majority_tag']} | {e['rank']} | {e['held_out_samples']} | {e['mean_cost']:.3f} |")
    return "\n".join(lines) + "\n"


__all__ = ["main", "TRAINED_METHODS"]
