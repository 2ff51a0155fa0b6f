"""World specs: the file format that lays out a simulated world.

A world file is YAML (or JSON, which YAML reads too)::

    name: sidewalk_lawn               # defaults to the file's stem
    description: free text
    size_m: [12, 8]                   # the world is x in [0, 12], y in [0, 8] (metres)
    ground: grass                     # terrain wherever no region lies
    lighting: day                     # day | night
    regions:                          # must not overlap; each names a terrain of the library
      - {terrain: cement, rect: [0, 3, 12, 4.5]}              # x0, y0, x1, y1
      - {terrain: bush, polygon: [[6, 0], [9, 0], [9, 2]]}    # any simple polygon
    obstacles:
      - {kind: box, center: [5, 6], size: [0.5, 0.5, 1.0], yaw_deg: 30}
      - {kind: cylinder, center: [8, 6], radius: 0.2, height: 2.0}
    start: {center: [1, 3.75], radius_m: 0.3, yaw_deg: 0}     # an area: trials draw poses in it
    goal: {center: [11, 3.75], radius_m: 0.5}
    route: [[1, 3.75], [11, 3.75]]    # optional waypoints for the waypoint driver
    preference: [[cement], [grass]]   # evaluation only: the operator's order, best first, groups tie
    fence: true                       # a 0.6 m wall just outside the border, as round a test field
    shadows:                          # tree shadows: darker ground in a canopy-shaped blob; looks, not feel
      - {center: [4, 3], radius_m: 1.5, darkness: 0.5}

Built-in worlds live beside this module (``sim/worlds/*.yaml``); a path to a file anywhere works
wherever a built-in name does.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import yaml
from matplotlib.path import Path as PolygonPath

from alignav.models.errors import WorldSpecError

from .terrains import LIBRARY

BUILTIN_DIR = Path(__file__).parent / "worlds"
LIGHTING = ("day", "night")
_TOP_KEYS = {"name", "description", "size_m", "ground", "lighting", "regions", "obstacles", "start", "goal", "route", "fence",
             "preference", "shadows"}


@dataclass(frozen=True)
class Region:
    terrain: str
    polygon: np.ndarray  # [V, 2] metres


@dataclass(frozen=True)
class Obstacle:
    kind: str  # box | cylinder
    center: tuple[float, float]
    size: tuple[float, float, float] = (0.5, 0.5, 1.0)  # box: x, y, z extents (m)
    radius: float = 0.2  # cylinder (m)
    height: float = 1.5  # cylinder (m)
    yaw_deg: float = 0.0

    def footprint_radius(self) -> float:
        """Radius (m) of a circle around the obstacle's footprint."""
        return float(np.hypot(self.size[0], self.size[1]) / 2) if self.kind == "box" else self.radius


@dataclass(frozen=True)
class Shadow:
    center: tuple[float, float]
    radius_m: float = 1.5
    darkness: float = 0.5  # fraction of the light the canopy takes away


@dataclass(frozen=True)
class Area:
    center: tuple[float, float]
    radius_m: float = 0.3
    yaw_deg: float = 0.0


@dataclass(frozen=True)
class WorldSpec:
    name: str
    description: str
    size_m: tuple[float, float]
    ground: str
    lighting: str
    regions: tuple[Region, ...]
    obstacles: tuple[Obstacle, ...]
    start: Area
    goal: Area | None
    route: tuple[tuple[float, float], ...] = ()
    preference: tuple[tuple[str, ...], ...] = ()
    source: str = ""
    fence: bool = False
    shadows: tuple[Shadow, ...] = ()
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    def terrains(self) -> list[str]:
        """Terrain names used in this world: the ground first, then regions in order."""
        names = [self.ground]
        for r in self.regions:
            if r.terrain not in names:
                names.append(r.terrain)
        return names

    def terrain_grid(self, cell_m: float) -> np.ndarray:
        """int16 ``[ny, nx]`` indices into ``terrains()`` of each cell's centre; row 0 at minimum y."""
        key = ("grid", cell_m)
        if key not in self._cache:
            nx, ny = int(round(self.size_m[0] / cell_m)), int(round(self.size_m[1] / cell_m))
            xs = (np.arange(nx) + 0.5) * cell_m
            ys = (np.arange(ny) + 0.5) * cell_m
            gx, gy = np.meshgrid(xs, ys)
            pts = np.column_stack([gx.ravel(), gy.ravel()])
            grid = np.zeros(nx * ny, dtype=np.int16)
            names = self.terrains()
            for r in self.regions:
                grid[PolygonPath(r.polygon).contains_points(pts)] = names.index(r.terrain)
            self._cache[key] = grid.reshape(ny, nx)
        return self._cache[key]

    def terrain_at(self, x: float, y: float, cell_m: float = 0.05) -> str:
        """Terrain under a world point (evaluation and physics only; sensors never call this)."""
        grid = self.terrain_grid(cell_m)
        j = int(np.clip(y / cell_m, 0, grid.shape[0] - 1))
        i = int(np.clip(x / cell_m, 0, grid.shape[1] - 1))
        return self.terrains()[grid[j, i]]

    def fingerprint(self) -> str:
        """12 hex digits that change whenever the world's layout or its terrains' look or feel does.

        Keys cached recordings: a bag recorded before an edit to the world file or the terrain library
        is never reused for the edited world. (An edit to the simulator's code is not seen here.)
        """
        layout = repr(replace(self, source=""))
        terrains = repr([LIBRARY.get(t) for t in self.terrains()])
        return hashlib.sha1(f"{layout}\n{terrains}".encode()).hexdigest()[:12]

    def preference_rank(self) -> dict[str, int]:
        """Terrain -> rank (0 best) from the evaluation-only preference order."""
        return {t: i for i, group in enumerate(self.preference) for t in group}


def builtin_worlds() -> dict[str, Path]:
    """Built-in world names and their files."""
    return {p.stem: p for p in sorted(BUILTIN_DIR.glob("*.yaml"))}


def load_world(name_or_path: str | Path) -> WorldSpec:
    """A world from a built-in name or a file path; raises WorldSpecError with the reason."""
    path = Path(name_or_path)
    builtins = builtin_worlds()
    if str(name_or_path) in builtins:
        path = builtins[str(name_or_path)]
    elif not path.exists():
        raise WorldSpecError(f"no world {str(name_or_path)!r}: not a built-in ({', '.join(builtins)}) nor an existing file")
    try:
        data = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError, OSError) as err:
        raise WorldSpecError(f"{path}: not a readable YAML/JSON world file ({err.__class__.__name__})") from None
    return parse_world(data, default_name=path.stem, source=str(path))


def _pair(value, what: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in value)
    except (TypeError, ValueError):
        raise WorldSpecError(f"{what} must be two numbers, got {value!r}") from None
    if not (np.isfinite(x) and np.isfinite(y)):
        raise WorldSpecError(f"{what} must be finite, got {value!r}")
    return x, y


def _area(d, what: str) -> Area:
    if not isinstance(d, dict) or "center" not in d:
        raise WorldSpecError(f"{what} must be a mapping with a 'center'")
    return Area(_pair(d["center"], f"{what}.center"), float(d.get("radius_m", 0.3)), float(d.get("yaw_deg", 0.0)))


def parse_world(data, default_name: str = "world", source: str = "") -> WorldSpec:
    """Validate a world mapping (as read from a file) into a WorldSpec."""
    if not isinstance(data, dict):
        raise WorldSpecError(f"{source or default_name}: a world file must be a mapping")
    where = source or default_name
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise WorldSpecError(f"{where}: unknown keys {sorted(unknown)}; allowed: {sorted(_TOP_KEYS)}")
    if "size_m" not in data:
        raise WorldSpecError(f"{where}: 'size_m' is required")
    sx, sy = _pair(data["size_m"], "size_m")
    if sx <= 0 or sy <= 0 or sx > 500 or sy > 500:
        raise WorldSpecError(f"{where}: size_m must be in (0, 500] m, got {[sx, sy]}")

    def known(t, what):
        if t not in LIBRARY:
            raise WorldSpecError(f"{where}: {what} names unknown terrain {t!r}; known: {', '.join(sorted(LIBRARY))}")
        return t

    ground = known(data.get("ground", "cement"), "ground")
    lighting = data.get("lighting", "day")
    if lighting not in LIGHTING:
        raise WorldSpecError(f"{where}: lighting must be one of {LIGHTING}, got {lighting!r}")

    regions = []
    for i, r in enumerate(data.get("regions") or []):
        if not isinstance(r, dict) or "terrain" not in r or ("rect" in r) == ("polygon" in r):
            raise WorldSpecError(f"{where}: region {i} needs a 'terrain' and exactly one of 'rect' or 'polygon'")
        t = known(r["terrain"], f"region {i}")
        if "rect" in r:
            try:
                x0, y0, x1, y1 = (float(v) for v in r["rect"])
            except (TypeError, ValueError):
                raise WorldSpecError(f"{where}: region {i} rect must be [x0, y0, x1, y1]") from None
            if not (x1 > x0 and y1 > y0):
                raise WorldSpecError(f"{where}: region {i} rect must have x1 > x0 and y1 > y0")
            poly = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
        else:
            poly = np.array([_pair(p, f"region {i} polygon vertex") for p in r["polygon"] or []])
            if len(poly) < 3:
                raise WorldSpecError(f"{where}: region {i} polygon needs at least 3 vertices")
        if poly[:, 0].min() < -1e-9 or poly[:, 1].min() < -1e-9 or poly[:, 0].max() > sx + 1e-9 or poly[:, 1].max() > sy + 1e-9:
            raise WorldSpecError(f"{where}: region {i} ({t}) reaches outside the world [0, {sx}] x [0, {sy}]")
        regions.append(Region(t, poly))

    obstacles = []
    for i, o in enumerate(data.get("obstacles") or []):
        if not isinstance(o, dict) or o.get("kind") not in ("box", "cylinder") or "center" not in o:
            raise WorldSpecError(f"{where}: obstacle {i} needs kind box|cylinder and a center")
        c = _pair(o["center"], f"obstacle {i} center")
        if not (0 <= c[0] <= sx and 0 <= c[1] <= sy):
            raise WorldSpecError(f"{where}: obstacle {i} lies outside the world")
        obstacles.append(Obstacle(o["kind"], c, tuple(float(v) for v in o.get("size", (0.5, 0.5, 1.0)))[:3],
                                  float(o.get("radius", 0.2)), float(o.get("height", 1.5)), float(o.get("yaw_deg", 0.0))))

    start = _area(data.get("start", {"center": [sx / 2, sy / 2]}), "start")
    goal = _area(data["goal"], "goal") if data.get("goal") is not None else None
    for a, what in ((start, "start"), (goal, "goal")):
        if a is not None and not (0 <= a.center[0] <= sx and 0 <= a.center[1] <= sy):
            raise WorldSpecError(f"{where}: {what} lies outside the world")
    route = tuple(_pair(p, "route point") for p in data.get("route") or [])
    preference = tuple(tuple(known(t, "preference") for t in (g if isinstance(g, list) else [g]))
                       for g in data.get("preference") or [])

    fence = data.get("fence", False)
    if not isinstance(fence, bool):
        raise WorldSpecError(f"{where}: fence is true or false, got {fence!r}")
    shadows = []
    for i, d in enumerate(data.get("shadows") or []):
        if not isinstance(d, dict) or "center" not in d:
            raise WorldSpecError(f"{where}: shadow {i} must be a mapping with a 'center'")
        sh = Shadow(_pair(d["center"], f"shadow {i} center"), float(d.get("radius_m", 1.5)), float(d.get("darkness", 0.5)))
        if not (0 < sh.radius_m <= 50 and 0 <= sh.darkness < 1):
            raise WorldSpecError(f"{where}: shadow {i} needs radius_m in (0, 50] and darkness in [0, 1)")
        shadows.append(sh)
    spec = WorldSpec(str(data.get("name", default_name)), str(data.get("description", "")), (sx, sy), ground, lighting,
                     tuple(regions), tuple(obstacles), start, goal, route, preference, source, fence, tuple(shadows))
    _check_overlaps(spec, where)
    return spec


def _check_overlaps(spec: WorldSpec, where: str, cell_m: float = 0.05) -> None:
    """Regions may touch but not overlap: no cell centre may lie inside two of them."""
    nx, ny = int(round(spec.size_m[0] / cell_m)), int(round(spec.size_m[1] / cell_m))
    gx, gy = np.meshgrid((np.arange(nx) + 0.5) * cell_m, (np.arange(ny) + 0.5) * cell_m)
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    owner = np.full(len(pts), -1)
    for i, r in enumerate(spec.regions):
        inside = PolygonPath(r.polygon).contains_points(pts)
        clash = inside & (owner >= 0)
        if clash.any():
            j = int(owner[clash][0])
            area = clash.sum() * cell_m * cell_m
            raise WorldSpecError(f"{where}: region {i} ({r.terrain}) overlaps region {j} ({spec.regions[j].terrain}) "
                                 f"by about {area:.2f} m^2")
        owner[inside] = i
