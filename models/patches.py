"""Multi-view patches: which earlier camera frames saw the ground under a later robot pose.

STERLING's samples are spots of ground the robot drove over. For a sample at pose s_k (time t_k),
the views are the camera frames taken at earlier poses from which that 0.5 m square was visible;
two views of one spot show the same ground from different viewpoints, which is the invariance the
visual encoder learns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import CameraModel, patch_homography, patch_to_ground, pose2d_matrix, project_points, warp_patch


@dataclass(frozen=True)
class ViewSelection:
    """Rules for choosing views (DESIGN.md numbers).

    patch_size_m: side of the ground square (m); patch_px: its side in pixels;
    max_views: views kept per sample; max_distance_m: a view's pose is at most this far from the sample's;
    min_move_m: consecutive kept views' poses differ by more than this; min_visible: fraction of the
    patch inside the image; min_views: samples with fewer views are dropped; max_lookback_s: only frames
    this recent (odometry drifts over turns and loops); sample_spacing_m: distance driven between samples.
    """

    patch_size_m: float = 0.5
    patch_px: int = 64
    max_views: int = 20
    max_distance_m: float = 2.0
    min_move_m: float = 0.1
    min_visible: float = 0.5
    min_views: int = 2
    max_lookback_s: float = 10.0
    sample_spacing_m: float = 0.1


def samples_by_distance(stamps_s: np.ndarray, poses: np.ndarray, spacing_m: float) -> np.ndarray:
    """Indices into a pose track, one each time the robot has driven another ``spacing_m`` metres."""
    if len(poses) == 0:
        return np.zeros(0, dtype=np.int64)
    steps = np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1)
    travelled = np.concatenate([[0.0], np.cumsum(steps)])
    marks = np.floor(travelled / spacing_m)
    first = np.concatenate([[False], marks[1:] > marks[:-1]])
    return np.flatnonzero(first)


def visible_fractions(camera: CameraModel, view_poses: np.ndarray, center_pose: tuple[float, float, float],
                      size_m: float, grid: int = 8, min_depth_m: float = 0.05) -> np.ndarray:
    """Fraction of the patch at ``center_pose`` visible from each of ``view_poses [V, 3]``."""
    a = patch_to_ground(center_pose, size_m, grid)
    rc = np.stack(np.meshgrid(np.arange(grid), np.arange(grid)), -1).reshape(-1, 2).astype(float)
    ground = np.column_stack([rc, np.ones(len(rc))]) @ a.T
    pts = np.column_stack([ground[:, 0], ground[:, 1], np.zeros(len(ground))])
    out = np.empty(len(view_poses))
    for i, vp in enumerate(view_poses):
        uv, depth = project_points(camera, pose2d_matrix(*vp), pts)
        inside = (depth > min_depth_m) & (uv[:, 0] >= 0) & (uv[:, 0] <= camera.width - 1) \
            & (uv[:, 1] >= 0) & (uv[:, 1] <= camera.height - 1)
        out[i] = inside.mean()
    return out


def select_views(camera: CameraModel, frame_stamps_s: np.ndarray, frame_poses: np.ndarray,
                 sample_stamps_s: np.ndarray, sample_poses: np.ndarray, rules: ViewSelection) -> list[np.ndarray]:
    """For each sample, the indices of the frames that view it, most recent first (possibly fewer than min_views)."""
    out: list[np.ndarray] = []
    for t_k, pose_k in zip(sample_stamps_s, sample_poses):
        lo = int(np.searchsorted(frame_stamps_s, t_k - rules.max_lookback_s))
        hi = int(np.searchsorted(frame_stamps_s, t_k))  # strictly earlier frames
        idx = np.arange(lo, hi)[::-1]
        near = np.linalg.norm(frame_poses[idx, :2] - pose_k[:2], axis=1) <= rules.max_distance_m
        idx = idx[near]
        if len(idx) == 0:
            out.append(idx)
            continue
        vis = visible_fractions(camera, frame_poses[idx], tuple(pose_k), rules.patch_size_m)
        kept: list[int] = []
        for i, f in zip(idx, vis):
            if f < rules.min_visible:
                continue
            if kept and np.linalg.norm(frame_poses[i, :2] - frame_poses[kept[-1], :2]) <= rules.min_move_m:
                continue
            kept.append(int(i))
            if len(kept) == rules.max_views:
                break
        out.append(np.asarray(kept, dtype=np.int64))
    return out


def cut_view(image: np.ndarray, camera: CameraModel, view_pose: tuple[float, float, float],
             center_pose: tuple[float, float, float], rules: ViewSelection) -> np.ndarray:
    """The ``patch_px`` square of ground at ``center_pose`` as seen in ``image`` taken at ``view_pose``."""
    h = patch_homography(camera, view_pose, center_pose, rules.patch_size_m, rules.patch_px)
    return warp_patch(image, h, rules.patch_px)


def view_agreement_ratio(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """MAD(a, b) / MAD(a, c) over pixels seen in all three (uint8 patches): below 1 when a and b agree more.

    a and b are two views of one spot, c a view of another spot. Pixels black in any of them (outside
    the image when cut) are left out; NaN when fewer than a quarter of the pixels remain.
    """
    seen = (a.max(axis=-1) > 0) & (b.max(axis=-1) > 0) & (c.max(axis=-1) > 0)
    if seen.mean() < 0.25:
        return float("nan")
    a, b, c = (x.astype(np.float32)[seen] for x in (a, b, c))
    other = np.abs(a - c).mean()
    return float(np.abs(a - b).mean() / other) if other > 0 else float("nan")
