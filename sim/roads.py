"""VOILA's road tracks (the thesis's AirSim experiment): 12 straight streets, 2 to train on, 10 held out.

    road_track(3)  ->  a world mapping (``worlds.py``'s format); sim/worlds/road_track_03.yaml is its file

Track N is drawn from seed N: a straight road 20 to 40 m long and 5 to 7 m wide of asphalt (a world-file
terrain: a grey rock photograph darkened) between 15 cm curbs, sidewalks of cement beyond them, house
fronts beyond those (walls of brick, rock or wood pictures, a different picture per house), 2 to 5
parked cars at the curbs (textured boxes 4.2 x 1.8 x 1.5 m, each its own picture, none within 6 m of
the start or 4 m of the end) and a brightness of 0.6 to 1.25 (the thesis's varied lighting). The route
runs down the road's middle from 1.5 m past its west end to 1.5 m before its east end. The built-in files
are these mappings written once; ``tests/test_voila_worlds.py`` checks that they still are.
"""

from __future__ import annotations

import numpy as np

TRAINING_TRACKS = (1, 2)
HELD_OUT_TRACKS = tuple(range(3, 13))
HOUSE_PICTURES = ("etr:pave01", "etr:pave02", "etr:rock05", "etr:rock01", "etr:floor01", "etr:rock03", "etr:rock06")
CAR_PICTURES = ("skimage:astronaut", "skimage:coffee", "skimage:chelsea", "skimage:rocket", "skimage:immunohistochemistry",
                "skimage:hubble_deep_field", "skimage:retina", "skimage:colorwheel", "skimage:camera", "skimage:coins")
SIDEWALK_M = 2.0
CAR_SIZE_M = (4.2, 1.8, 1.5)


def _r(x: float) -> float:
    return round(float(x), 2)


def road_track(track: int) -> dict:
    """The world mapping of road track ``track`` (1 to 12)."""
    if not 1 <= track <= 12:
        raise ValueError(f"road tracks are numbered 1 to 12, got {track}")
    rng = np.random.default_rng(track)
    length = _r(rng.uniform(20, 40))
    width = _r(rng.uniform(5.0, 7.0))
    sx = _r(length + 2.0)
    sy = _r(width + 2 * SIDEWALK_M + 1.0)
    y0, y1 = _r(0.5 + SIDEWALK_M), _r(0.5 + SIDEWALK_M + width)  # the curbs
    mid = _r((y0 + y1) / 2)
    walls = [{"from": [1.0, y0], "to": [_r(1.0 + length), y0], "height_m": 0.15, "thickness_m": 0.15},
             {"from": [1.0, y1], "to": [_r(1.0 + length), y1], "height_m": 0.15, "thickness_m": 0.15}]
    for y in (0.3, _r(sy - 0.3)):  # house fronts, one picture per house, houses 6 to 10 m wide
        x = 0.5
        while x < sx - 0.5:
            w = min(_r(rng.uniform(6, 10)), _r(sx - 0.5 - x))
            if w < 1.0:
                break
            walls.append({"from": [_r(x), y], "to": [_r(x + w), y], "height_m": _r(rng.uniform(3, 6)),
                          "texture": str(rng.choice(HOUSE_PICTURES)), "span_m": _r(rng.uniform(1.5, 3.0))})
            x = _r(x + w + rng.uniform(0.5, 1.5))
    obstacles = []
    pictures = list(rng.permutation(CAR_PICTURES))
    placed: list[tuple[float, int]] = []
    for _ in range(int(rng.integers(2, 6))):
        for _ in range(50):
            cx = _r(rng.uniform(1.0 + 6.0 + CAR_SIZE_M[0] / 2, 1.0 + length - 4.0 - CAR_SIZE_M[0] / 2))
            side = int(rng.integers(2))
            if all(abs(cx - px) > CAR_SIZE_M[0] + 1.0 or ps != side for px, ps in placed):
                break
        else:
            continue
        placed.append((cx, side))
        cy = _r(y0 + 0.1 + CAR_SIZE_M[1] / 2) if side == 0 else _r(y1 - 0.1 - CAR_SIZE_M[1] / 2)
        obstacles.append({"kind": "box", "center": [cx, cy], "size": list(CAR_SIZE_M), "texture": str(pictures.pop())})
    return {
        "name": f"road_track_{track:02d}",
        "description": f"road track {track} ({'training' if track in TRAINING_TRACKS else 'held out'}): a {length:.0f} m "
                       f"street {width:.1f} m wide, {len(obstacles)} parked cars",
        "size_m": [sx, sy], "ground": "cement", "brightness": _r(rng.uniform(0.6, 1.25)),
        "terrains": {"asphalt": {"description": "asphalt road", "photos": ["etr:rock07"], "photo_span_m": 1.5,
                                 "tint": [0.45, 0.45, 0.5], "feels_like": "cement"}},
        "regions": [{"terrain": "asphalt", "rect": [1.0, y0, _r(1.0 + length), y1]}],
        "walls": walls, "obstacles": obstacles,
        "start": {"center": [2.5, mid], "radius_m": 0.3, "yaw_deg": 0},
        "route": [[2.5, mid], [_r(1.0 + length - 1.5), mid]],
    }
