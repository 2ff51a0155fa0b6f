"""The terrain library: what each terrain looks like and how it feels to drive over.

Appearance comes from real photographs where they are installed (Debian's ``extremetuxracer-data``
ground textures, scikit-image's CC0 ``grass``, ``gravel`` and ``brick``) and from a procedural
generator otherwise. Every ground tile is drawn afresh: its own crop, rotation, scale and tint, so no
two patches of one terrain are the same picture.

Feel is physics only: wheel friction, rolling drag and a heightfield of bumps (amplitude and
wavelength). The robot's sensors read the physics state, never a terrain's name.

The thesis's two hard cases are built in: ``grass`` and ``bush`` look alike (one family of
photographs, close tints) but feel very different (bush is rough and drags), and
``pebble_pavement`` and ``cement`` look different but feel alike (smooth and firm).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path

import cv2
import numpy as np

ETR_DIR = Path("/usr/share/games/etr/terrains")


@dataclass(frozen=True)
class Feel:
    """How a terrain drives.

    friction: wheel-ground Coulomb coefficient; drag_n_per_mps: resistive force on the base per m/s of
    speed (vegetation, loose ground); roughness_m: standard deviation of the ground height;
    wavelength_m: correlation length of the bumps.
    """

    friction: float
    drag_n_per_mps: float
    roughness_m: float
    wavelength_m: float


@dataclass(frozen=True)
class Appearance:
    """How a terrain looks.

    photos: sources, ``etr:NAME``, ``skimage:NAME`` or ``file:/absolute/path``, tried in order (missing ones are skipped);
    photo_span_m: metres of ground one source image covers; tint: RGB gains applied to the photo
    (greyscale photos are coloured by it); pattern and colour: the procedural fallback.
    """

    photos: tuple[str, ...]
    photo_span_m: float
    tint: tuple[float, float, float]
    pattern: str
    colour: tuple[int, int, int]


@dataclass(frozen=True)
class Terrain:
    name: str
    description: str
    appearance: Appearance
    feel: Feel


def _t(name, description, photos, span, tint, pattern, colour, friction, drag, rough, wavelength) -> Terrain:
    return Terrain(name, description, Appearance(tuple(photos), span, tint, pattern, colour),
                   Feel(friction, drag, rough, wavelength))


LIBRARY: dict[str, Terrain] = {t.name: t for t in [
    _t("cement", "cement sidewalk: smooth, firm", ["etr:rock07"], 1.2, (1.0, 1.0, 1.0), "speckle", (150, 150, 148),
       0.9, 4.0, 0.0015, 0.30),
    _t("pebble_pavement", "pebbles set in pavement: looks new, feels like cement",
       ["etr:pebbles01", "skimage:gravel"], 0.7, (1.0, 1.0, 1.0), "pebbles", (140, 138, 132),
       0.9, 5.0, 0.0020, 0.25),
    _t("red_bricks", "red brick paving", ["etr:pave01", "skimage:brick"], 1.0, (1.25, 0.62, 0.50), "bricks", (150, 70, 55),
       0.85, 5.0, 0.0060, 0.20),
    _t("yellow_bricks", "yellow brick paving", ["etr:pave02", "skimage:brick"], 1.0, (1.15, 1.05, 0.55), "bricks", (190, 170, 90),
       0.85, 5.0, 0.0060, 0.20),
    _t("grass", "short lawn grass", ["etr:grass01", "etr:grass02", "skimage:grass"], 0.8, (1.0, 1.0, 1.0), "strokes", (80, 120, 50),
       0.65, 25.0, 0.0080, 0.40),
    _t("bush", "knee-high bush: looks like grass, feels rough and drags", ["etr:grass03", "etr:grass02"], 0.8,
       (0.92, 1.0, 0.9), "strokes", (70, 110, 45), 0.5, 90.0, 0.0300, 0.30),
    _t("mulch", "wood-chip mulch", ["etr:floor01", "etr:floor02"], 0.8, (1.0, 0.9, 0.85), "chips", (110, 75, 45),
       0.6, 40.0, 0.0150, 0.15),
    _t("marble_rocks", "loose white marble rocks", ["etr:rock02", "etr:rock03", "etr:rock04"], 1.2, (1.0, 1.0, 1.0), "rocks",
       (200, 198, 190), 0.7, 15.0, 0.0350, 0.20),
    _t("dirt", "packed dirt trail", ["etr:dirt01", "etr:mud01"], 1.0, (1.0, 1.0, 1.0), "blotches", (105, 85, 60),
       0.7, 20.0, 0.0100, 0.50),
    _t("sand", "loose sand", ["etr:sand01"], 1.0, (1.0, 1.0, 1.0), "speckle", (190, 170, 120),
       0.45, 60.0, 0.0060, 0.60),
]}


def terrain(name: str) -> Terrain:
    """The library's terrain of that name (KeyError lists the known ones)."""
    try:
        return LIBRARY[name]
    except KeyError:
        raise KeyError(f"unknown terrain {name!r}; known: {', '.join(sorted(LIBRARY))}") from None


@cache
def load_photo(source: str) -> np.ndarray | None:
    """RGB uint8 image of a photo source, or None where it is not installed."""
    kind, _, name = source.partition(":")
    if kind == "etr":
        path = ETR_DIR / f"{name}.png"
        img = cv2.imread(str(path), cv2.IMREAD_COLOR) if path.exists() else None
        return None if img is None else cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    if kind == "file":
        img = cv2.imread(name, cv2.IMREAD_COLOR)
        return None if img is None else cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    if kind == "skimage":
        try:
            from skimage import data
            img = getattr(data, name)()
        except Exception:
            return None
        img = np.asarray(img)
        if img.dtype != np.uint8:  # a few are boolean masks or floats in [0, 1]
            img = (np.clip(img.astype(np.float32), 0, 1) * 255).astype(np.uint8)
        return np.repeat(img[..., None], 3, axis=2) if img.ndim == 2 else img[..., :3]
    raise ValueError(f"unknown photo source {source!r}")


def available_photos(t: Terrain, photos: bool = True) -> list[np.ndarray]:
    """The installed photographs of a terrain (empty where none, or when ``photos`` is off)."""
    if not photos:
        return []
    return [img for img in (load_photo(s) for s in t.appearance.photos) if img is not None]


def _is_grey(img: np.ndarray) -> bool:
    return bool(np.array_equal(img[..., 0], img[..., 1]) and np.array_equal(img[..., 1], img[..., 2]))


def _tinted(img: np.ndarray, gains: np.ndarray) -> np.ndarray:
    return np.clip(img.astype(np.float32) * gains, 0, 255).astype(np.uint8)


def draw_tile(t: Terrain, rng: np.random.Generator, tile_px: int, tile_m: float, photos: bool = True) -> np.ndarray:
    """One ``tile_px`` square of the terrain's ground (covering ``tile_m`` metres), RGB uint8, never drawn twice alike."""
    sources = available_photos(t, photos)
    gains = np.array(t.appearance.tint) * (1.0 + rng.normal(0.0, 0.02, 3)) * (1.0 + rng.normal(0.0, 0.06))
    if not sources:
        return _tinted(procedural_tile(t, rng, tile_px), gains / np.array(t.appearance.tint))
    src = sources[int(rng.integers(len(sources)))]
    if _is_grey(src):
        # A greyscale photo takes the terrain's colour: luminance relative to its mean, times the colour.
        lum = src[..., :1].astype(np.float32) / max(float(src.mean()), 1.0)
        src = np.clip(lum * np.array(t.appearance.colour, dtype=np.float32), 0, 255).astype(np.uint8)
    h, w = src.shape[:2]
    # Source pixels per tile pixel: the photo spans photo_span_m, scaled by a random factor.
    scale = (w / t.appearance.photo_span_m) * (tile_m / tile_px) * rng.uniform(0.8, 1.25)
    angle = rng.uniform(0.0, 2 * np.pi)
    c, s = np.cos(angle) * scale, np.sin(angle) * scale
    cx, cy = rng.uniform(0, w), rng.uniform(0, h)
    half = tile_px / 2.0
    # Affine from tile pixel to source pixel: rotate and scale about the tile centre, land on a random centre.
    m = np.array([[c, -s, cx - c * half + s * half], [s, c, cy - s * half - c * half]])
    tile = cv2.warpAffine(src, m, (tile_px, tile_px), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_WRAP)
    return _tinted(tile, gains)


def procedural_tile(t: Terrain, rng: np.random.Generator, px: int) -> np.ndarray:
    """A procedural stand-in for a photo, in the terrain's colour and pattern (used where no photo is installed)."""
    base = np.array(t.appearance.colour, dtype=np.float32)
    noise = _smooth_noise(rng, px, px / 16) * 0.5 + _smooth_noise(rng, px, px / 64) * 0.5
    img = base[None, None, :] * (1.0 + 0.25 * noise[..., None])
    p = t.appearance.pattern
    if p == "bricks":
        bh, bw = px // 6, px // 3
        for r in range(0, px, bh):
            off = (r // bh % 2) * bw // 2
            img[r:r + 2, :] *= 0.55
            for c in range(-off, px, bw):
                img[r:r + bh, max(c, 0):max(c, 0) + 2] *= 0.55
    elif p in ("pebbles", "rocks", "chips"):
        n = {"pebbles": 60, "rocks": 25, "chips": 120}[p]
        size = {"pebbles": px / 14, "rocks": px / 7, "chips": px / 20}[p]
        for _ in range(n):
            center = (int(rng.uniform(0, px)), int(rng.uniform(0, px)))
            axes = (max(1, int(size * rng.uniform(0.5, 1.2))), max(1, int(size * rng.uniform(0.3, 0.9))))
            shade = float(rng.uniform(0.7, 1.3))
            cv2.ellipse(img, center, axes, float(rng.uniform(0, 180)), 0, 360, tuple(float(v) for v in base * shade), -1)
    elif p == "strokes":
        for _ in range(400):
            x, y = rng.uniform(0, px, 2)
            a = rng.uniform(0, np.pi)
            ln = rng.uniform(2, px / 12)
            shade = float(rng.uniform(0.6, 1.4))
            cv2.line(img, (int(x), int(y)), (int(x + ln * np.cos(a)), int(y + ln * np.sin(a))),
                     tuple(float(v) for v in base * shade), 1)
    elif p == "blotches":
        img *= (1.0 + 0.3 * _smooth_noise(rng, px, px / 8))[..., None]
    img += rng.normal(0.0, 6.0, img.shape)  # speckle on every pattern
    return np.clip(img, 0, 255).astype(np.uint8)


def _smooth_noise(rng: np.random.Generator, px: int, sigma_px: float) -> np.ndarray:
    """Gaussian-smoothed white noise with unit standard deviation."""
    n = cv2.GaussianBlur(rng.normal(0.0, 1.0, (px, px)).astype(np.float32), (0, 0), max(sigma_px, 0.5))
    return n / (n.std() + 1e-9)


def bump_field(rng: np.random.Generator, shape: tuple[int, int], cell_m: float, feel: Feel) -> np.ndarray:
    """Heights (m) of a terrain's bumps on a grid: smoothed noise with the feel's roughness and wavelength."""
    sigma = max(feel.wavelength_m / (2.0 * cell_m), 0.5)
    n = cv2.GaussianBlur(rng.normal(0.0, 1.0, shape).astype(np.float32), (0, 0), sigma)
    return n / (n.std() + 1e-9) * feel.roughness_m
