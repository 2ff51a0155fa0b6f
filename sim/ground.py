"""A world's ground as an image: tiles of each terrain's look, darkened under tree shadows. Plain numpy and
OpenCV (no pybullet), so the operator UI draws the same ground the simulator textures its world with."""

from __future__ import annotations

import cv2
import numpy as np

from .terrains import draw_tile
from .worlds import WorldSpec

HEIGHT_CELL_M = 0.05
TEXTURE_PX_PER_M = 128
TILE_M = 1.0


def draw_ground_texture(spec: WorldSpec, rng: np.random.Generator, px_per_m: int = TEXTURE_PX_PER_M,
                        photos: bool = True) -> np.ndarray:
    """The world's ground image, RGB, row 0 at minimum y, column 0 at x = 0: tiles of each terrain."""
    names, library = spec.terrains(), spec.library()
    grid = spec.terrain_grid(HEIGHT_CELL_M)
    sx, sy = spec.size_m
    w, h = int(round(sx * px_per_m)), int(round(sy * px_per_m))
    labels = cv2.resize(grid.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST)
    tex = np.zeros((h, w, 3), dtype=np.uint8)
    tile_px = int(round(TILE_M * px_per_m))
    for k, name in enumerate(names):
        mask = labels == k
        if not mask.any():
            continue
        rows = np.flatnonzero(mask.any(axis=1))
        cols = np.flatnonzero(mask.any(axis=0))
        for r0 in range(rows[0] // tile_px * tile_px, rows[-1] + 1, tile_px):
            for c0 in range(cols[0] // tile_px * tile_px, cols[-1] + 1, tile_px):
                sub = mask[r0:r0 + tile_px, c0:c0 + tile_px]
                if not sub.any():
                    continue
                tile = draw_tile(library[name], rng, tile_px, TILE_M, photos)[:sub.shape[0], :sub.shape[1]]
                tex[r0:r0 + tile_px, c0:c0 + tile_px][sub] = tile[sub]
    return apply_shadows(tex, spec, px_per_m) if spec.shadows else tex


def shadow_light(spec: WorldSpec, px_per_m: float) -> np.ndarray:
    """Fraction of daylight reaching each ground pixel under the world's tree shadows (1 = full sun).

    Each shadow is a canopy: a union of overlapping discs around its centre with soft edges and dappled
    gaps, drawn from a generator seeded by the shadow itself, so a world looks the same at every seed."""
    sx, sy = spec.size_m
    w, h = int(round(sx * px_per_m)), int(round(sy * px_per_m))
    shade = np.zeros((h, w), np.float32)
    for sh in spec.shadows:
        rng = np.random.default_rng(int(sh.center[0] * 1000) * 7919 + int(sh.center[1] * 1000))
        blob = np.zeros((h, w), np.float32)
        for _ in range(7):
            off = rng.normal(0.0, 0.35 * sh.radius_m, 2)
            r = sh.radius_m * rng.uniform(0.45, 0.7)
            c = (int((sh.center[0] + off[0]) * px_per_m), int((sh.center[1] + off[1]) * px_per_m))
            cv2.circle(blob, c, max(1, int(r * px_per_m)), 1.0, -1)
        dapple = cv2.GaussianBlur(rng.random((h, w)).astype(np.float32), (0, 0), 0.08 * px_per_m)
        dapple = (dapple - dapple.mean()) / (dapple.std() + 1e-9)
        blob = cv2.GaussianBlur(blob, (0, 0), 0.12 * px_per_m) * np.clip(1.0 - 0.25 * dapple, 0.0, 1.0)
        shade = np.maximum(shade, np.clip(blob, 0, 1) * sh.darkness)
    return 1.0 - shade


def apply_shadows(tex: np.ndarray, spec: WorldSpec, px_per_m: float) -> np.ndarray:
    """The ground texture darkened (and cooled, as shade is lit by the blue sky) under the tree shadows."""
    light = shadow_light(spec, px_per_m)[..., None]
    tint = 1.0 - (1.0 - light) * np.array([0.0, -0.05, -0.25], np.float32)[None, None]  # shade is a little bluer
    return np.clip(tex.astype(np.float32) * light * tint, 0, 255).astype(np.uint8)
