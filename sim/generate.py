"""Random fenced navigation worlds, to test alignment on layouts nobody tuned the planner on.

    alignav sim generate --seed 7 --out world.yaml

A world is a mapping in the world-file format (``worlds.py``), drawn from one seed:

- a fenced field of 14 to 20 m by 9 to 13 m whose ground is one library terrain;
- a preferred path of another terrain, 1.6 to 3 m wide (in 0.2 m steps), from the start near the west fence to the goal near
  the east one, with 1 to 3 right-angle bends (an S or a step): horizontal runs joined by vertical ones, so
  the straight line from start to goal leaves the path;
- 0 to 2 patches of further terrains off the path (so 2 to 4 terrains in all), in random roles;
- a preference order: the path's terrain first, the others in random order (orders opposite to the
  collection world's come up as often as any other);
- 1 to 3 boxes beside the path, none on it nor near the start or the goal.

The path is tiled by rectangles that touch but do not overlap (each horizontal run owns its corner squares),
which the world format requires of regions. The terrains are drawn from those of the collection world (what
the benchmarks' models are trained on) unless told otherwise.
"""

from __future__ import annotations

import numpy as np

FENCE_MARGIN_M = 1.2  # start and goal this far inside the west and east fences
CLEAR_OF_ENDS_M = 2.0  # boxes at least this far from the start and the goal


def _r(x: float) -> float:
    """Coordinates on a 0.1 m grid, so that region edges fall on the edges of the grids that score a drive."""
    return round(float(x), 1)


def path_waypoints(rng: np.random.Generator, size: tuple[float, float], width_m: float) -> list[tuple[float, float]]:
    """Corner points of a rectilinear path west to east: alternating horizontal and vertical runs, each
    vertical run longer than the width plus a metre (so its rectangle is not empty and the path bends)."""
    sx, sy = size
    lo, hi = width_m / 2 + 0.9, sy - width_m / 2 - 0.9
    drawn = int(rng.integers(1, 4))  # vertical runs; fewer where that many do not fit
    for bends in [b for b in range(drawn, 0, -1) for _ in range(100)]:
        xs = np.sort(rng.uniform(3.0, sx - 3.0, bends))
        if bends > 1 and np.diff(xs).min() < width_m + 1.5:
            continue
        ys = [rng.uniform(lo, hi)]
        for _ in range(bends):
            ys.append(rng.uniform(lo, hi))
        if min(abs(b - a) for a, b in zip(ys, ys[1:])) < width_m + 1.0:
            continue
        pts = [(FENCE_MARGIN_M, ys[0])]
        for x, y0, y1 in zip(xs, ys, ys[1:]):
            pts += [(x, y0), (x, y1)]
        pts.append((sx - FENCE_MARGIN_M, ys[-1]))
        return [(_r(x), _r(y)) for x, y in pts]
    raise RuntimeError(f"no path {width_m} m wide fits a {sx} x {sy} m field")  # not reached for the sizes drawn


def path_rects(points: list[tuple[float, float]], width_m: float, size: tuple[float, float]) -> list[list[float]]:
    """Non-overlapping ``[x0, y0, x1, y1]`` rectangles covering the path: horizontal runs with their corner
    squares, vertical runs between them; the first and last runs reach the west and east fences' margins."""
    h = width_m / 2
    rects = []
    for i, (a, b) in enumerate(zip(points, points[1:])):
        if a[1] == b[1]:  # horizontal run: owns the corners at both ends
            x0 = 0.3 if i == 0 else min(a[0], b[0]) - h
            x1 = size[0] - 0.3 if i == len(points) - 2 else max(a[0], b[0]) + h
            rects.append([x0, a[1] - h, x1, a[1] + h])
        else:  # vertical run: between the corner squares
            rects.append([a[0] - h, min(a[1], b[1]) + h, a[0] + h, max(a[1], b[1]) - h])
    return [[_r(v) for v in r] for r in rects]


def _overlaps(a: list[float], b: list[float], margin: float = 0.0) -> bool:
    return not (a[2] + margin <= b[0] or b[2] + margin <= a[0] or a[3] + margin <= b[1] or b[3] + margin <= a[1])


def _on_path(x: float, y: float, rects: list[list[float]]) -> bool:
    return any(r[0] <= x <= r[2] and r[1] <= y <= r[3] for r in rects)


MIN_OFF_PATH = 0.15  # at least this fraction of the straight start-goal line off the path


def generate_world(seed: int, terrains: list[str]) -> dict:
    """One random navigation world (a world-file mapping) from ``seed``, its terrains drawn from ``terrains``;
    layouts whose straight start-goal line keeps to the path are drawn again (from the same generator)."""
    if len(set(terrains)) < 2:
        raise ValueError("a generated world needs at least two terrains to choose from")
    rng = np.random.default_rng(seed)
    while True:
        world = _draw_world(rng, seed, terrains)
        if straight_line_off_path(world) >= MIN_OFF_PATH:
            return world


def _draw_world(rng: np.random.Generator, seed: int, terrains: list[str]) -> dict:
    size = (_r(rng.uniform(14.0, 20.0)), _r(rng.uniform(9.0, 13.0)))
    width = round(round(float(rng.uniform(1.5, 3.0)) / 0.2) * 0.2, 1)  # 1.6 to 3.0 m, so half of it is on the grid
    n_terrains = int(rng.integers(2, min(4, len(set(terrains))) + 1))
    chosen = [str(t) for t in rng.choice(sorted(set(terrains)), n_terrains, replace=False)]
    path_terrain, ground, patch_terrains = chosen[0], chosen[1], chosen[2:]
    points = path_waypoints(rng, size, width)
    rects = path_rects(points, width, size)
    regions = [{"terrain": path_terrain, "rect": r} for r in rects]
    placed = list(rects)
    for t in patch_terrains:  # each further terrain a patch off the path, where one fits
        for _ in range(100):
            w, h = rng.uniform(1.5, 4.0, 2)
            x0, y0 = rng.uniform(0.3, size[0] - w - 0.3), rng.uniform(0.3, size[1] - h - 0.3)
            rect = [_r(x0), _r(y0), _r(x0 + w), _r(y0 + h)]
            if not any(_overlaps(rect, p, 0.3) for p in placed):
                regions.append({"terrain": t, "rect": rect})
                placed.append(rect)
                break
    used = [path_terrain, ground] + [r["terrain"] for r in regions[len(rects):]]
    others = [str(t) for t in rng.permutation(used[1:])]
    start, goal = points[0], points[-1]
    obstacles = []
    for _ in range(int(rng.integers(1, 4))):
        for _ in range(100):
            run = int(rng.integers(0, len(points) - 1))
            (ax, ay), (bx, by) = points[run], points[run + 1]
            side = float(rng.choice([-1.0, 1.0]))
            edge = rng.uniform(0.5, 0.8)  # box side
            offset = width / 2 + 0.4 + edge / 2  # 0.4 m of the path's terrain between
            if ay == by:
                cx, cy = rng.uniform(min(ax, bx), max(ax, bx)), ay + side * offset
            else:
                cx, cy = ax + side * offset, rng.uniform(min(ay, by), max(ay, by))
            foot = [cx - edge / 2, cy - edge / 2, cx + edge / 2, cy + edge / 2]
            inside = 0.6 < foot[0] and foot[2] < size[0] - 0.6 and 0.6 < foot[1] and foot[3] < size[1] - 0.6
            clear = min(np.hypot(cx - start[0], cy - start[1]), np.hypot(cx - goal[0], cy - goal[1])) > CLEAR_OF_ENDS_M
            if inside and clear and not any(_overlaps(foot, r) for r in rects) and \
                    all(np.hypot(cx - o["center"][0], cy - o["center"][1]) > 1.5 for o in obstacles):
                obstacles.append({"kind": "box", "center": [_r(cx), _r(cy)], "size": [_r(edge), _r(edge), 0.8],
                                  "yaw_deg": 0.0})
                break
    return {
        "name": f"generated_{seed}",
        "description": f"generated (seed {seed}): a {width:.1f} m {path_terrain} path with {len(points) - 2} "
                       f"right-angle corners through {ground}; preference {' > '.join([path_terrain, *others])}",
        "size_m": list(size), "ground": ground, "lighting": "day", "fence": True,
        "regions": regions, "obstacles": obstacles,
        "start": {"center": list(start), "radius_m": 0.3, "yaw_deg": 0.0},
        "goal": {"center": list(goal), "radius_m": 0.6},
        "route": [list(p) for p in points],
        "preference": [[path_terrain], *([t] for t in others)],
    }


def straight_line_off_path(world: dict, samples: int = 200) -> float:
    """Fraction of the straight start-goal segment that lies off the preferred path (what makes a world a test)."""
    rects = [r["rect"] for r in world["regions"] if r["terrain"] == world["preference"][0][0]]
    (sx, sy), (gx, gy) = world["start"]["center"], world["goal"]["center"]
    ts = np.linspace(0, 1, samples)
    return float(np.mean([not _on_path(sx + t * (gx - sx), sy + t * (gy - sy), rects) for t in ts]))
