"""Costmaps from one camera frame, in one batched pass.

The frame is warped once to a bird's-eye view at the patch resolution (128 px/m: a 0.5 m patch is
64 px), the 0.5 m squares centred on the costmap's cells are sliced from it as views (no copies), and
every visible one goes through the visual encoder and the utility in a single batch. Patches are
aligned with the robot's heading, as the training patches are.

Costmap contract (DESIGN.md): robot-centred grid in the base frame; ``resolution`` m per cell;
``origin`` is the base-frame position of the corner of cell (0, 0); row-major, row 0 at minimum y,
column 0 at minimum x; values as Nav2's costmap_2d: 0 free .. 252 costly, 255 unknown (not seen).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .geometry import CameraModel, bird_eye_view
from .patches import visible_fractions

NAV2_MAX_COST = 252
NAV2_UNKNOWN = 255


@dataclass(frozen=True)
class CostmapSpec:
    """resolution_m: cell side; x_range_m, y_range_m: extent in the base frame; patch_size_m, patch_px: as trained."""

    resolution_m: float = 0.5  # one patch per cell: 0.25 m cells cost 4x the encoder time
    x_range_m: tuple[float, float] = (0.0, 6.0)
    y_range_m: tuple[float, float] = (-3.0, 3.0)
    patch_size_m: float = 0.5
    patch_px: int = 64
    min_visible: float = 0.9

    @property
    def shape(self) -> tuple[int, int]:
        """(rows along y, columns along x)."""
        return (int(round((self.y_range_m[1] - self.y_range_m[0]) / self.resolution_m)),
                int(round((self.x_range_m[1] - self.x_range_m[0]) / self.resolution_m)))

    def cell_centres(self) -> np.ndarray:
        """``[rows, cols, 2]`` base-frame (x, y) of each cell's centre."""
        rows, cols = self.shape
        xs = self.x_range_m[0] + (np.arange(cols) + 0.5) * self.resolution_m
        ys = self.y_range_m[0] + (np.arange(rows) + 0.5) * self.resolution_m
        gx, gy = np.meshgrid(xs, ys)
        return np.stack([gx, gy], axis=-1)


class CostmapProjector:
    """Precomputed geometry for one camera and costmap spec: which cells are seen, and where their patches lie."""

    def __init__(self, camera: CameraModel, spec: CostmapSpec = CostmapSpec()):
        self.camera, self.spec = camera, spec
        centres = spec.cell_centres().reshape(-1, 2)
        # Visibility of each cell's patch from the current pose (the base frame is the world frame here).
        fractions = np.array([visible_fractions(camera, np.zeros((1, 3)), (x, y, 0.0), spec.patch_size_m)[0]
                              for x, y in centres])
        self.visible = (fractions >= spec.min_visible).reshape(spec.shape)
        px_per_m = spec.patch_px / spec.patch_size_m
        half = spec.patch_size_m / 2
        seen = centres[self.visible.ravel()]
        # The bird's-eye image spans the visible cells' patches; patch of a cell = a window sliced from it.
        self.x_range = (float(seen[:, 0].min() - half), float(seen[:, 0].max() + half))
        self.y_range = (float(seen[:, 1].min() - half), float(seen[:, 1].max() + half))
        self.px_per_m = px_per_m
        # Top-left pixel of each visible cell's window in the bird's-eye image.
        rows = np.round((self.x_range[1] - seen[:, 0] - half) * px_per_m).astype(int)
        cols = np.round((self.y_range[1] - seen[:, 1] - half) * px_per_m).astype(int)
        self.window_rc = np.column_stack([rows, cols])
        self.visible_index = np.flatnonzero(self.visible.ravel())
        self.visible_centres = seen  # [M, 2] base-frame centres of the visible cells, in visible_index order

    def bird_eye(self, image: np.ndarray) -> np.ndarray:
        return bird_eye_view(image, self.camera, self.x_range, self.y_range, self.px_per_m)

    def patches(self, image: np.ndarray, which: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Patches ``[M, 64, 64, 3]`` of the visible cells (or of those at positions ``which`` among them) and
        the flat cell indices they belong to."""
        bev = self.bird_eye(image)
        px = self.spec.patch_px
        windows = np.lib.stride_tricks.sliding_window_view(bev, (px, px), axis=(0, 1))  # [H', W', 3, px, px]
        rc = self.window_rc if which is None else self.window_rc[which]
        batch = windows[rc[:, 0], rc[:, 1]].transpose(0, 2, 3, 1)
        return np.ascontiguousarray(batch), self.visible_index if which is None else self.visible_index[which]


def terrain_cost_grid(projector: CostmapProjector, image: np.ndarray,
                      cost_of_patches: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """float32 ``[rows, cols]`` terrain cost in [0, 1] of the seen cells, NaN elsewhere (one batched call)."""
    patches, flat = projector.patches(image)
    out = np.full(projector.spec.shape[0] * projector.spec.shape[1], np.nan, dtype=np.float32)
    if len(flat):
        out[flat] = np.clip(cost_of_patches(patches), 0.0, 1.0)
    return out.reshape(projector.spec.shape)


class StreamCellCosts:
    """What one robot's stream has already costed: the terrain cost of each world cell (odometry frame) and
    how far from the robot it was when its patch was encoded. A frame then encodes only its visible cells
    that are new, or that are now seen much nearer (``refresh_ratio`` of the distance they were costed at:
    a patch from 5 m is a few blurred pixels, the same ground from 2 m is sharp). The rest keep their cost:
    between two frames at 10 Hz a robot moves a few centimetres, and most of the 86 cells in view are the
    ones the last frame saw. The cost of a cell is keyed by its world cell, so after a turn of the robot
    a base-frame cell takes the cost of the world cell its centre falls in (at most half a cell away).

    owner: what made the costs (model and utility revision); costs made by another are dropped.
    A pose that jumps (odometry reset, a robot carried) drops everything. At most ``max_refresh`` known
    cells are encoded again per frame, those seen most nearer first (new cells always are): a row of cells
    crosses its refresh distance together, and spreading it over frames keeps the step's worst case down."""

    def __init__(self, resolution_m: float = 0.5, refresh_ratio: float = 0.6, max_jump_m: float = 2.0,
                 keep_within_m: float = 15.0, max_refresh: int = 12):
        self.res, self.refresh_ratio, self.max_jump_m, self.keep_within_m = resolution_m, refresh_ratio, max_jump_m, keep_within_m
        self.max_refresh = max_refresh
        self._lock = threading.Lock()  # two plans of one robot may run at once (two inference threads)
        self.cells: dict[tuple[int, int], tuple[float, float]] = {}  # world cell -> (cost, distance costed at, m)
        self.owner: object = None
        self.pose: tuple[float, float, float] | None = None

    def reset(self) -> None:
        self.cells.clear()
        self.pose = None

    def _follow(self, pose: tuple[float, float, float], owner: object) -> None:
        if owner != self.owner or (self.pose is not None
                                   and np.hypot(pose[0] - self.pose[0], pose[1] - self.pose[1]) > self.max_jump_m):
            self.reset()
        self.owner, self.pose = owner, pose
        # The ground left behind is forgotten (bounded memory on a long drive). Within 15 m there are at most
        # about 2,800 cells, so past 4,096 a pruning always frees room: it does not run again the next frame.
        if len(self.cells) > 4096:
            far = [key for key in self.cells
                   if np.hypot((key[0] + 0.5) * self.res - pose[0], (key[1] + 0.5) * self.res - pose[1]) > self.keep_within_m]
            for key in far:
                del self.cells[key]

    def cost_grid(self, projector: CostmapProjector, image: np.ndarray, pose: tuple[float, float, float],
                  cost_of_patches: Callable[[np.ndarray], np.ndarray], owner: object = None) -> tuple[np.ndarray, int]:
        """As ``terrain_cost_grid`` for a frame taken at odometry ``pose`` (x, y, yaw), encoding only the cells
        that need it; returns the grid and how many cells it encoded."""
        with self._lock:
            return self._cost_grid(projector, image, pose, cost_of_patches, owner)

    def _cost_grid(self, projector: CostmapProjector, image: np.ndarray, pose: tuple[float, float, float],
                   cost_of_patches: Callable[[np.ndarray], np.ndarray], owner: object) -> tuple[np.ndarray, int]:
        self._follow(pose, owner)
        spec = projector.spec
        centres = projector.visible_centres
        distance = np.linalg.norm(centres, axis=1)
        world = np.floor(to_world(centres, pose) / self.res).astype(np.int64)
        keys = [(int(i), int(j)) for i, j in world]
        known = [self.cells.get(key) for key in keys]
        new = np.array([k is None for k in known], dtype=bool)
        # How much nearer than when it was costed each known cell is now (< refresh_ratio: worth encoding again).
        ratio = np.array([1.0 if k is None else d / max(k[1], 1e-6) for k, d in zip(known, distance)])
        refresh = np.flatnonzero(~new & (ratio < self.refresh_ratio))
        need = new.copy()
        need[refresh[np.argsort(ratio[refresh], kind="stable")[:self.max_refresh]]] = True
        values = np.array([np.nan if k is None else k[0] for k in known], dtype=np.float32)
        if need.any():
            patches = projector.patches(image, np.flatnonzero(need))[0]
            values[need] = np.clip(cost_of_patches(patches), 0.0, 1.0)
            for n in np.flatnonzero(need):
                self.cells[keys[n]] = (float(values[n]), float(distance[n]))
        out = np.full(spec.shape[0] * spec.shape[1], np.nan, dtype=np.float32)
        out[projector.visible_index] = values
        return out.reshape(spec.shape), int(need.sum())


def to_nav2(cost: np.ndarray) -> np.ndarray:
    """uint8 Nav2 values: cost 0..1 -> 0..252, unknown (NaN) -> 255."""
    out = np.full(cost.shape, NAV2_UNKNOWN, dtype=np.uint8)
    known = np.isfinite(cost)
    out[known] = np.round(np.clip(cost[known], 0.0, 1.0) * NAV2_MAX_COST).astype(np.uint8)
    return out


class CostMemory:
    """The latest terrain cost seen at each cell of a world-frame grid, so ground seen in earlier frames
    (under and beside the robot, where the camera no longer looks) keeps its cost; and the cells where
    the laser has hit something (``hits``)."""

    def __init__(self, centre_xy: tuple[float, float], half_extent_m: float = 40.0, resolution_m: float = 0.5):
        self.res = resolution_m
        self.origin = np.array(centre_xy, dtype=float) - half_extent_m
        n = int(round(2 * half_extent_m / resolution_m))
        self.grid = np.full((n, n), np.nan, dtype=np.float32)  # [row along y, column along x]
        self.hits = np.zeros((n, n), dtype=bool)

    def _index(self, world_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ij = np.floor((world_xy - self.origin) / self.res).astype(int)
        ok = np.logical_and((ij >= 0).all(1), (ij < self.grid.shape[0]).all(1))
        return ij[:, 1], ij[:, 0], ok

    def update(self, pose: tuple[float, float, float], cost: np.ndarray, spec: CostmapSpec) -> None:
        """Write a base-frame cost grid taken at ``pose`` (x, y, yaw) into the world grid (known cells only)."""
        centres = spec.cell_centres().reshape(-1, 2)
        values = cost.reshape(-1)
        known = np.isfinite(values)
        world = to_world(centres[known], pose)
        r, c, ok = self._index(world)
        self.grid[r[ok], c[ok]] = values[known][ok]

    def mark_hits(self, points_base: np.ndarray, pose: tuple[float, float, float]) -> None:
        """Remember laser points (base frame, taken at ``pose``) as hit cells."""
        r, c, ok = self._index(to_world(np.asarray(points_base, dtype=float).reshape(-1, 2), pose))
        self.hits[r[ok], c[ok]] = True

    def query(self, points_base: np.ndarray, pose: tuple[float, float, float], layer: np.ndarray | None = None
              ) -> np.ndarray:
        """Costs (or another layer of the same grid) at base-frame points seen from ``pose`` (NaN: never seen)."""
        layer = self.grid if layer is None else layer
        r, c, ok = self._index(to_world(points_base, pose))
        out = np.full(len(points_base), np.nan, dtype=np.float32)
        out[ok] = layer[r[ok], c[ok]]
        return out

    def cell_of(self, world_xy: tuple[float, float]) -> tuple[int, int]:
        r, c, _ = self._index(np.asarray(world_xy, dtype=float).reshape(1, 2))
        return int(r[0]), int(c[0])


def to_world(points_base: np.ndarray, pose: tuple[float, float, float]) -> np.ndarray:
    x, y, yaw = pose
    c, s = np.cos(yaw), np.sin(yaw)
    return np.column_stack([x + c * points_base[:, 0] - s * points_base[:, 1], y + s * points_base[:, 0] + c * points_base[:, 1]])


def to_base(points_world: np.ndarray, pose: tuple[float, float, float]) -> np.ndarray:
    x, y, yaw = pose
    c, s = np.cos(yaw), np.sin(yaw)
    d = np.asarray(points_world, dtype=float).reshape(-1, 2) - [x, y]
    return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])
