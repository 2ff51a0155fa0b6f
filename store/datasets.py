"""Building a STERLING dataset from recordings, and reading one back.

Layout (a contract other tools read; schema version 1):

- ``manifest.json``: schema version, profile, source bags, counts, IPT channel names, frequency bins,
  normalisation statistics (per channel and bin, of log10 power);
- ``views.npy`` uint8 ``[M, 64, 64, 3]``: every view of every sample, concatenated;
- ``view_offsets.npy`` int64 ``[N + 1]``: sample i's views are ``views[offsets[i]:offsets[i + 1]]`` (>= 2);
- ``ipt.npy`` float32 ``[N, C, F]``: min-max normalised log power spectra of the 2 s before each sample;
- ``samples.csv``: ``index,bag,stamp,x,y,yaw,tag`` (tag from ``/sim/terrain`` where the bag has it).

Two passes per bag: the first reads every non-image topic and frame stamp and decides, from geometry
alone, which frame supplies which view; the second decodes each frame once and cuts its views into a
memory-mapped array. Everything is written into a temporary folder renamed at the end, so a failed
build leaves nothing behind.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from alignav.models.errors import BagError, DatasetError
from alignav.models.patches import cut_view, samples_by_distance, select_views
from alignav.models.profile import RobotProfile, check_camera_sees_ground
from alignav.models.spectra import (
    frequency_grid,
    log_power,
    minmax_normalise,
    minmax_statistics,
    power_spectrum,
    resample_window,
    valid_bins,
)

from .bags import Streams, iter_images, read_streams

SCHEMA_VERSION = 1


@dataclass
class _BagPlan:
    streams: Streams
    sample_t: np.ndarray
    sample_pose: np.ndarray
    frame_pose: np.ndarray
    views: list[np.ndarray]
    ipt: np.ndarray  # [n, C, F] log power
    tags: list[str]


def _interp_poses(t: np.ndarray, odom_t: np.ndarray, odom_pose: np.ndarray) -> np.ndarray:
    """Odometry poses at times ``t`` (linear in x, y and unwrapped yaw); NaN outside the odometry's span."""
    yaw = np.unwrap(odom_pose[:, 2])
    out = np.column_stack([np.interp(t, odom_t, odom_pose[:, 0]), np.interp(t, odom_t, odom_pose[:, 1]),
                           np.interp(t, odom_t, yaw)])
    out[(t < odom_t[0]) | (t > odom_t[-1])] = np.nan
    return out


def _ipt_for(streams: Streams, profile: RobotProfile, end_s: float, n_bins: int) -> np.ndarray | None:
    out = np.zeros((len(profile.ipt_channels), n_bins))
    for c, ch in enumerate(profile.ipt_channels):
        ts, vs = streams.channels[ch.name]
        x = resample_window(ts, vs, end_s, profile.ipt_window_s, ch.rate_hz, max_gap_s=max(0.1, 5.0 / ch.rate_hz))
        if x is None:
            return None
        psd = log_power(power_spectrum(x, ch.rate_hz))
        out[c, : len(psd)] = psd
    return out


def _plan_bag(path: Path, profile: RobotProfile, n_bins: int) -> tuple[_BagPlan, dict]:
    streams = read_streams(path, profile)
    camera = profile.camera(streams.K if profile.K is None else None)
    check_camera_sees_ground(camera, profile.views)
    rules = profile.views
    idx = samples_by_distance(streams.odom_t, streams.odom_pose, rules.sample_spacing_m)
    sample_t, sample_pose = streams.odom_t[idx], streams.odom_pose[idx]
    frame_pose = _interp_poses(streams.image_t, streams.odom_t, streams.odom_pose)
    usable = streams.image_ok & np.all(np.isfinite(frame_pose), axis=1)
    # Frames unusable (corrupt, wrong size, outside odometry) are moved far away so no sample selects them.
    selectable = np.where(usable[:, None], frame_pose, 1e9)
    views = select_views(camera, streams.image_t, selectable, sample_t, sample_pose, rules)
    keep, ipt, tags, kept_views = [], [], [], []
    stats = {"candidates": len(idx), "too_few_views": 0, "ipt_gap": 0}
    for i, (t, v) in enumerate(zip(sample_t, views)):
        if len(v) < rules.min_views:
            stats["too_few_views"] += 1
            continue
        spec = _ipt_for(streams, profile, float(t), n_bins)
        if spec is None:
            stats["ipt_gap"] += 1
            continue
        keep.append(i)
        ipt.append(spec)
        kept_views.append(v)
        tags.append(_tag_at(streams, float(t)))
    kept = np.asarray(keep, dtype=np.int64)
    plan = _BagPlan(streams, sample_t[kept], sample_pose[kept], frame_pose, kept_views,
                    np.asarray(ipt).reshape(len(kept), len(profile.ipt_channels), n_bins), tags)
    stats.update(streams.dropped)
    return plan, stats


def _tag_at(streams: Streams, t: float) -> str:
    if streams.tags is None:
        return ""
    tt, names = streams.tags
    i = int(np.searchsorted(tt, t + 1e-6)) - 1
    return names[i] if i >= 0 else ""


def build_dataset(bags: list[str | Path], profile: RobotProfile, out: str | Path, progress: bool = True,
                  overwrite: bool = False, on_progress: Callable[[float], None] | None = None) -> dict:
    """Build the dataset at ``out`` from ``bags``; returns the manifest. Raises BagError/DatasetError/ProfileError.

    ``on_progress(fraction)`` is called as frames are cut (a job reports it; it may raise to stop the build).
    """
    out = Path(out)
    if not bags:
        raise DatasetError("no recordings given")
    if out.exists() and not overwrite:
        raise DatasetError(f"{out} exists already; pass --overwrite to replace it")
    rules = profile.views
    rates = [c.rate_hz for c in profile.ipt_channels]
    freqs = frequency_grid(profile.ipt_window_s, rates)
    mask = valid_bins(profile.ipt_window_s, rates)
    plans, per_bag = [], []
    for b in tqdm([Path(p) for p in bags], desc="planning views", disable=not progress or len(bags) < 2):
        plan, stats = _plan_bag(b, profile, len(freqs))
        plans.append(plan)
        per_bag.append({"path": str(b), "name": b.name, "samples": len(plan.sample_t), **stats})
    n = sum(len(p.sample_t) for p in plans)
    if n == 0:
        raise DatasetError("no sample has at least "
                           f"{rules.min_views} views and a full IPT window: drive longer, or check the profile")
    counts = np.concatenate([[len(v) for v in p.views] for p in plans]).astype(np.int64)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    m = int(offsets[-1])

    tmp = out.with_name(f".{out.name}.partial-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        views = np.lib.format.open_memmap(tmp / "views.npy", mode="w+", dtype=np.uint8,
                                          shape=(m, rules.patch_px, rules.patch_px, 3))
        base = 0
        for k, p in enumerate(plans):
            report = None if on_progress is None else (
                lambda f, k=k: on_progress(0.1 + 0.85 * (k + f) / len(plans)))
            _cut_bag(p, profile, views, offsets, base, progress, report)
            base += len(p.sample_t)
        views.flush()
        del views
        raw = np.concatenate([p.ipt for p in plans])
        lo, hi = minmax_statistics(raw, mask)
        np.save(tmp / "ipt.npy", minmax_normalise(raw, lo, hi, mask))
        np.save(tmp / "view_offsets.npy", offsets)
        with open(tmp / "samples.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["index", "bag", "stamp", "x", "y", "yaw", "tag"])
            i = 0
            for p in plans:
                for t, pose, tag in zip(p.sample_t, p.sample_pose, p.tags):
                    w.writerow([i, p.streams.path.name, f"{t:.9f}", f"{pose[0]:.4f}", f"{pose[1]:.4f}",
                                f"{pose[2]:.5f}", tag])
                    i += 1
        manifest = {
            "schema_version": SCHEMA_VERSION,
            "profile": profile.to_dict(),
            "bags": per_bag,
            "counts": {"samples": n, "views": m, "mean_views": m / n, "min_views": int(counts.min()),
                       "max_views": int(counts.max())},
            "patch": {"size_m": rules.patch_size_m, "px": rules.patch_px},
            "ipt": {"window_s": profile.ipt_window_s, "channels": [c.name for c in profile.ipt_channels],
                    "rates_hz": rates, "freqs_hz": freqs.tolist(), "valid_bins": mask.sum(axis=1).tolist(),
                    "transform": "log10 power spectral density, then per-bin min-max over this dataset",
                    "min": lo.tolist(), "max": hi.tolist()},
            "tags": sorted({t for p in plans for t in p.tags if t}),
        }
        (tmp / "manifest.json").write_text(json.dumps(manifest, indent=1))
        if out.exists():
            shutil.rmtree(out)
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return manifest


def _cut_bag(plan: _BagPlan, profile: RobotProfile, views: np.ndarray, offsets: np.ndarray, first_sample: int,
             progress: bool, on_progress: Callable[[float], None] | None = None) -> None:
    """Decode each needed frame once and write every view it supplies."""
    rules = profile.views
    camera = profile.camera(plan.streams.K if profile.K is None else None)
    users: dict[int, list[tuple[int, int]]] = {}
    for s, frames in enumerate(plan.views):
        for slot, f in enumerate(frames):
            users.setdefault(int(f), []).append((s, slot))
    bar = tqdm(total=len(users), desc=f"cutting views from {plan.streams.path.name}", unit="frame", disable=not progress)
    for i, img in iter_images(plan.streams.path, profile):
        if i not in users:
            continue
        if img is None:
            raise BagError(f"{plan.streams.path}: frame {i} decoded in the first pass but not the second")
        view_pose = tuple(plan.frame_pose[i])
        for s, slot in users[i]:
            row = offsets[first_sample + s] + slot
            views[row] = cut_view(img, camera, view_pose, tuple(plan.sample_pose[s]), rules)
        bar.update(1)
        if on_progress is not None and bar.n % 20 == 0:
            on_progress(bar.n / len(users))
    bar.close()


@dataclass
class Dataset:
    """A built dataset opened for reading (views memory-mapped)."""

    root: Path
    manifest: dict
    views: np.ndarray
    offsets: np.ndarray
    ipt: np.ndarray
    samples: list[dict]

    def __len__(self) -> int:
        return len(self.offsets) - 1

    def sample_views(self, i: int) -> np.ndarray:
        return self.views[self.offsets[i]:self.offsets[i + 1]]

    @property
    def tags(self) -> list[str]:
        return [s["tag"] for s in self.samples]


def open_dataset(root: str | Path) -> Dataset:
    root = Path(root)
    try:
        manifest = json.loads((root / "manifest.json").read_text())
        if manifest.get("schema_version") != SCHEMA_VERSION:
            raise DatasetError(f"{root}: schema version {manifest.get('schema_version')} is not {SCHEMA_VERSION}")
        views = np.load(root / "views.npy", mmap_mode="r")
        offsets = np.load(root / "view_offsets.npy")
        ipt = np.load(root / "ipt.npy")
        with open(root / "samples.csv", newline="") as f:
            samples = list(csv.DictReader(f))
    except (OSError, ValueError, KeyError) as err:
        raise DatasetError(f"{root}: not a readable alignav dataset ({err.__class__.__name__}: {err})") from None
    if not (len(offsets) - 1 == len(ipt) == len(samples) and offsets[-1] == len(views)):
        raise DatasetError(f"{root}: files disagree on the number of samples")
    return Dataset(root, manifest, views, offsets, ipt, samples)
