"""Pictures on walls and obstacles: random crops of a photograph, so the camera sees structure to match.

A surface (a wall segment, a poster, a car's side) takes a *texture source*, the same kinds the terrain
library's photos use (``etr:NAME``, ``skimage:NAME``, ``file:/path``): each surface is drawn afresh from
it (its own crop, scale and tint), so a corridor of one wallpaper is not one picture repeated, which
would make every stretch of it look like every other to a keypoint matcher. Where the source is not
installed a procedural pattern in a colour of the source's name stands in, so worlds still load.
"""

from __future__ import annotations

import hashlib

import cv2
import numpy as np

from .terrains import load_photo

TEXTURE_PX_PER_M = 64  # wall and obstacle pictures; the ground is sharper (128 px/m), seen from nearer


def texture_source_ok(source: str) -> bool:
    """Whether ``source`` names a texture kind alignav reads (installed or not)."""
    kind, sep, name = source.partition(":")
    return bool(sep and name and kind in ("etr", "skimage", "file"))


def draw_surface(source: str, width_m: float, height_m: float, rng: np.random.Generator,
                 px_per_m: int = TEXTURE_PX_PER_M, span_m: float | None = None) -> np.ndarray:
    """An RGB uint8 picture of ``width_m`` x ``height_m`` metres from ``source``.

    span_m: metres of surface one source image covers (None: the whole picture fits the surface, as for a
    poster; a number: the photo repeats at that scale with a random offset and rotation of 0 or 180
    degrees, as wallpaper or bricks do)."""
    w, h = max(8, int(round(width_m * px_per_m))), max(8, int(round(height_m * px_per_m)))
    photo = load_photo(source)
    if photo is None:
        photo = _fallback(source, rng)
    gain = (1.0 + rng.normal(0.0, 0.05)) * (1.0 + rng.normal(0.0, 0.02, 3))
    if span_m is None:
        img = cv2.resize(photo, (w, h), interpolation=cv2.INTER_AREA)
    else:
        ph, pw = photo.shape[:2]
        scale = pw / (span_m * px_per_m) * rng.uniform(0.85, 1.15)  # source pixels per surface pixel
        flip = rng.random() < 0.5
        ox, oy = rng.uniform(0, pw), rng.uniform(0, ph)
        s = -scale if flip else scale
        m = np.array([[s, 0.0, ox], [0.0, s, oy]])
        img = cv2.warpAffine(photo, m, (w, h), flags=cv2.INTER_AREA | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_WRAP)
    return np.clip(img.astype(np.float32) * gain, 0, 255).astype(np.uint8)


def _fallback(source: str, rng: np.random.Generator, px: int = 256) -> np.ndarray:
    """Blobs and lines in a colour hashed from the source's name: keypoints to find, where no photo is installed."""
    colour = np.frombuffer(hashlib.sha1(source.encode()).digest()[:3], np.uint8).astype(np.float32) * 0.6 + 60
    img = np.ones((px, px, 3), np.float32) * colour
    for _ in range(40):
        c = tuple(int(v) for v in rng.integers(0, px, 2))
        shade = tuple(float(v) for v in colour * rng.uniform(0.4, 1.6))
        if rng.random() < 0.5:
            cv2.circle(img, c, int(rng.integers(3, 20)), shade, -1)
        else:
            cv2.line(img, c, tuple(int(v) for v in rng.integers(0, px, 2)), shade, int(rng.integers(1, 4)))
    return np.clip(img, 0, 255).astype(np.uint8)
