"""Foundation benchmark: how fast the simulator renders and records, how fast datasets build, and
whether the data carry what STERLING needs (views that agree, spectra that tell terrains apart).

    alignav bench foundation --out bench/results/foundation.json

Records two 60 s runs of the ``collection`` world (seeds 1 and 2), builds one dataset from both, and
reports: render ms per 640x480 frame for TinyRenderer and EGL (median of 30), sim seconds per wall
second while recording, dataset samples per second, the median view-agreement ratio, and the
held-out accuracy of a logistic regression on ``ipt.npy`` telling cement from marble rocks (trained
on run 1, tested on run 2). Figures go to the JSON file and a Markdown table beside it.
"""

from __future__ import annotations

import platform
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from alignav.bench.report import save
from alignav.models.patches import view_agreement_ratio
from alignav.sim.record import record
from alignav.sim.robot import HuskyRobot
from alignav.sim.scene import Scene
from alignav.sim.worlds import load_world
from alignav.store.bags import read_streams
from alignav.store.datasets import build_dataset, open_dataset
from alignav.store.profiles import load_profile


def render_ms(renderer: str, frames: int = 30) -> dict:
    """Median and p90 ms to render one 640x480 frame in the collection world."""
    try:
        scene = Scene(load_world("collection"), seed=0, renderer=renderer)
    except RuntimeError as err:
        return {"available": False, "reason": str(err)}
    with scene:
        robot = HuskyRobot(scene, (12.0, 5.0), 0.0, np.random.default_rng(0))
        robot.render()  # first frame uploads textures
        times = []
        for _ in range(frames):
            t0 = time.perf_counter()
            robot.render()
            times.append((time.perf_counter() - t0) * 1000)
    return {"available": True, "median_ms": float(np.median(times)), "p90_ms": float(np.percentile(times, 90)),
            "fps": float(1000 / np.median(times))}


def median_view_agreement(ds, seed: int = 0) -> float:
    """Median over samples of MAD(two views of it) / MAD(a view of it, a view of a random other sample)."""
    rng = np.random.default_rng(seed)
    ratios = []
    for i in range(len(ds)):
        v = ds.sample_views(i)
        j = int(rng.integers(len(ds) - 1))
        j += j >= i
        a, b = rng.choice(len(v), 2, replace=False)
        other = ds.sample_views(j)
        ratios.append(view_agreement_ratio(v[a], v[b], other[int(rng.integers(len(other)))]))
    return float(np.nanmedian(ratios))


def single_terrain_windows(ds, bags: dict[str, Path]) -> np.ndarray:
    """Per sample: True where every ``/sim/terrain`` tag in its IPT window names the sample's own tag.

    A 2 s window before a sample spans about 1.5 m of driving, so samples just past a border feel the
    terrain before it; the evaluation keeps the samples whose whole window lies on one terrain.
    """
    window = ds.manifest["ipt"]["window_s"]
    profile = load_profile("husky-sim")
    tags_by_bag = {name: read_streams(path, profile).tags for name, path in bags.items()}
    keep = np.zeros(len(ds), dtype=bool)
    for i, s in enumerate(ds.samples):
        tt, names = tags_by_bag[s["bag"]]
        t = float(s["stamp"])
        inside = [names[k] for k in np.flatnonzero((tt >= t - window) & (tt <= t))]
        keep[i] = bool(inside) and all(n == s["tag"] for n in inside)
    return keep


def ipt_heldout_accuracy(ds, train_bag: str, test_bag: str, classes: list[str] | None,
                         usable: np.ndarray | None = None) -> dict:
    """Logistic regression on flattened spectra: trained on one bag's samples, scored on the other's
    (only ``usable`` samples, where given)."""
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler
    tags = np.array(ds.tags)
    bags = np.array([s["bag"] for s in ds.samples])
    keep = np.isin(tags, classes) if classes else tags != ""
    if usable is not None:
        keep &= usable
    x = ds.ipt.reshape(len(ds), -1)
    tr, te = keep & (bags == train_bag), keep & (bags == test_bag)
    if len(set(tags[tr])) < 2 or te.sum() == 0:
        return {"accuracy": float("nan"), "train": int(tr.sum()), "test": int(te.sum()),
                "classes": sorted(set(tags[tr])), "reason": "too few single-terrain samples of some class"}
    clf = make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000, C=0.1))
    clf.fit(x[tr], tags[tr])
    return {"accuracy": float((clf.predict(x[te]) == tags[te]).mean()), "train": int(tr.sum()), "test": int(te.sum()),
            "classes": sorted(set(tags[tr]))}


def main(out: str = "bench/results/foundation.json", duration_s: float = 60.0,
         renderers: tuple[str, ...] = ("tiny", "egl")) -> int:
    results: dict = {"machine": {"cpus": __import__("os").cpu_count(), "python": platform.python_version(),
                                 "platform": platform.platform()}}
    results["render_640x480"] = {r: render_ms(r) for r in renderers}
    work = Path(tempfile.mkdtemp(prefix="alignav-bench-"))
    try:
        recs = []
        for seed in (1, 2):
            s = record(load_world("collection"), duration_s, seed, work / f"run{seed}.mcap", progress=True)
            recs.append({"seed": seed, "sim_seconds": s.sim_seconds, "wall_seconds": s.wall_seconds,
                         "sim_per_wall": s.sim_seconds / s.wall_seconds, "renderer": s.renderer,
                         "render_share": s.render_seconds / s.wall_seconds})
        results["recording"] = recs
        t0 = time.perf_counter()
        manifest = build_dataset([work / "run1.mcap", work / "run2.mcap"], load_profile("husky-sim"), work / "ds")
        build_s = time.perf_counter() - t0
        ds = open_dataset(work / "ds")
        per_bag = {b["name"]: b["samples"] for b in manifest["bags"]}
        results["dataset"] = {"seconds": build_s, "samples": len(ds), "samples_per_second": len(ds) / build_s,
                              "samples_per_bag": per_bag, "mean_views": manifest["counts"]["mean_views"],
                              "tags": manifest["tags"], "median_view_agreement_ratio": median_view_agreement(ds)}
        pure = single_terrain_windows(ds, {f"run{s}.mcap": work / f"run{s}.mcap" for s in (1, 2)})
        results["dataset"]["single_terrain_window_share"] = float(pure.mean())
        results["ipt_cement_vs_marble"] = ipt_heldout_accuracy(ds, "run1.mcap", "run2.mcap", ["cement", "marble_rocks"],
                                                               pure)
        results["ipt_all_terrains"] = ipt_heldout_accuracy(ds, "run1.mcap", "run2.mcap", None, pure)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return save(out, results, markdown)


def markdown(r: dict) -> str:
    lines = ["| figure | value |", "| --- | --- |"]
    for name, e in r["render_640x480"].items():
        lines.append(f"| render 640x480, {name} | " + (f"{e['median_ms']:.1f} ms median ({e['fps']:.1f} frames/s)"
                                                       if e["available"] else f"unavailable: {e['reason']}") + " |")
    for rec in r.get("recording", []):
        lines.append(f"| recording seed {rec['seed']} ({rec['renderer']}) | {rec['sim_seconds']:.0f} sim s in "
                     f"{rec['wall_seconds']:.1f} s wall = {rec['sim_per_wall']:.2f} sim s / wall s |")
    d = r.get("dataset")
    if d:
        lines.append(f"| dataset build | {d['samples']} samples in {d['seconds']:.1f} s = {d['samples_per_second']:.0f} samples/s |")
        lines.append(f"| samples per bag, mean views | {d['samples_per_bag']}, {d['mean_views']:.1f} |")
        lines.append(f"| median view-agreement ratio (same spot / other spot) | {d['median_view_agreement_ratio']:.3f} |")
        lines.append(f"| terrains seen | {len(d['tags'])}: {', '.join(d['tags'])} |")
        lines.append(f"| samples whose 2 s IPT window lies on one terrain | {d['single_terrain_window_share']:.2f} |")
    for key, label in (("ipt_cement_vs_marble", "IPT logistic regression, cement vs marble rocks"),
                       ("ipt_all_terrains", "IPT logistic regression, all terrains")):
        if key in r:
            e = r[key]
            lines.append(f"| {label} (train run 1, test run 2, single-terrain windows) | {e['accuracy']:.3f} "
                         f"({e['train']} / {e['test']} samples) |")
    return "\n".join(lines) + "\n"
