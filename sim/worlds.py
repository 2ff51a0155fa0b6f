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
    brightness: 1.0                   # the light's strength on everything the camera sees (0.2 to 2)
    walls:                            # vertical slabs from one point to another, a picture on each face
      - {from: [0, 0], to: [12, 0], height_m: 2.5, thickness_m: 0.15, texture: "etr:rock05", span_m: 2.0}
    terrains:                         # this world's own terrains (a user's photos of their own site)
      lawn: {photos: ["file:photos/lawn.jpg"], photo_span_m: 1.0, feels_like: grass}
      grass: {photos: ["file:photos/our_grass.jpg"]}   # a library name: other photos, the rest inherited
    people:                           # people who walk (social force: goals, each other, walls, the robot)
      - {start: [2, 1], goal: [2, 7], speed_mps: 1.2, group: 1, start_s: 0, loop: false, jitter_m: 0.3}
    replay:                           # a recorded crowd (ETH/UCY file), each person real until the robot nears
      {scene: biwi_hotel, origin: [6, 4], rotate_deg: 0, t0_s: 0, switch_m: 3.0}

Obstacles may carry a ``texture`` (a poster, a door, a parked car's side) and an ``elevation_m`` (a
poster hangs above the floor). A texture or photo is ``etr:NAME``, ``skimage:NAME`` or ``file:PATH``
(relative to the world file's folder); a file must exist and be an image. A new terrain needs
``photos`` and a ``feel`` ({friction, drag_n_per_mps, roughness_m, wavelength_m}) or ``feels_like``
(a library terrain); a library name redefined keeps every field it does not give.

A person walks from ``start`` to ``goal`` at ``speed_mps`` once the world's clock passes ``start_s``
(``loop``: back and forth), each trial's start and goal moved up to ``jitter_m`` at random; people who
share a ``group`` walk together. ``replay.scene`` is a scene of ``ALIGNAV_PEDESTRIANS`` (default
``../shared/data/pedestrians``) or ``file:PATH``; its frame is turned by ``rotate_deg`` and put at ``origin``,
``t0_s`` into the recording; a replayed person switches to the social force when the robot comes within
``switch_m``.

Built-in worlds live beside this module (``sim/worlds/*.yaml``); a path to a file anywhere works
wherever a built-in name does.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np
import yaml
from matplotlib.path import Path as PolygonPath

from alignav.models.errors import WorldSpecError

from .terrains import LIBRARY, Appearance, Feel, Terrain

BUILTIN_DIR = Path(__file__).parent / "worlds"
LIGHTING = ("day", "night")
_TOP_KEYS = {"name", "description", "size_m", "ground", "lighting", "regions", "obstacles", "start", "goal", "route", "fence",
             "preference", "shadows", "brightness", "walls", "terrains", "people", "replay"}
TEXTURE_KINDS = ("etr", "skimage", "file")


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
    texture: str = ""  # a picture on a box's faces (etr:/skimage:/file: source); plain colour when empty
    elevation_m: float = 0.0  # height of the bottom above the ground (posters)

    def footprint_radius(self) -> float:
        """Radius (m) of a circle around the obstacle's footprint."""
        return float(np.hypot(self.size[0], self.size[1]) / 2) if self.kind == "box" else self.radius


@dataclass(frozen=True)
class Wall:
    """A vertical slab from ``start`` to ``end`` (metres) that the camera and the laser see."""

    start: tuple[float, float]
    end: tuple[float, float]
    height_m: float = 2.5
    thickness_m: float = 0.15
    texture: str = ""
    span_m: float = 2.0  # metres of wall one source picture covers

    def length(self) -> float:
        return float(np.hypot(self.end[0] - self.start[0], self.end[1] - self.start[1]))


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
class Person:
    start: tuple[float, float]
    goal: tuple[float, float]
    speed_mps: float = 1.2
    group: int = -1  # -1: walks alone
    start_s: float = 0.0
    loop: bool = False
    jitter_m: float = 0.3
    radius_m: float = 0.25


@dataclass(frozen=True)
class Replay:
    scene: str  # a scene name of the pedestrian data folder, or file:PATH (absolute once parsed)
    origin: tuple[float, float] = (0.0, 0.0)
    rotate_deg: float = 0.0
    t0_s: float = 0.0
    switch_m: float = 3.0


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
    brightness: float = 1.0
    walls: tuple[Wall, ...] = ()
    own_terrains: tuple[Terrain, ...] = ()  # the world file's terrains, new or redefining library ones
    # Out of repr: the fingerprint adds them only when a world has them, so worlds without people keep theirs.
    people: tuple[Person, ...] = field(default=(), repr=False)
    replay: Replay | None = field(default=None, repr=False)
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    def library(self) -> dict[str, Terrain]:
        """The terrains this world may use: the library's, with the world file's own over them."""
        return LIBRARY | {t.name: t for t in self.own_terrains}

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
        library = self.library()
        terrains = repr([library.get(t) for t in self.terrains()])
        # A photo file's content, not only its name: a user who replaces a picture gets new recordings.
        files = sorted({src for t in self.own_terrains for src in t.appearance.photos if src.startswith("file:")}
                       | {x.texture for x in (*self.obstacles, *self.walls) if x.texture.startswith("file:")})
        digests = [hashlib.sha1(Path(f[5:]).read_bytes()).hexdigest() for f in files]
        people = f"\n{self.people!r}\n{self.replay!r}" if self.people or self.replay else ""
        return hashlib.sha1(f"{layout}\n{terrains}\n{digests}{people}".encode()).hexdigest()[:12]

    @property
    def has_people(self) -> bool:
        """Whether people walk in it (its own, or a replayed crowd)."""
        return bool(self.people) or self.replay is not None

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

    folder = Path(source).parent if source else Path.cwd()
    own = _own_terrains(data.get("terrains"), where, folder)
    library = LIBRARY | {t.name: t for t in own}

    def known(t, what):
        if t not in library:
            raise WorldSpecError(f"{where}: {what} names unknown terrain {t!r}; known: {', '.join(sorted(library))}")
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
        texture = _texture(o.get("texture", ""), f"{where}: obstacle {i} texture", folder)
        elevation = _number(o.get("elevation_m", 0.0), f"{where}: obstacle {i} elevation_m", 0.0, 20.0)
        obstacles.append(Obstacle(o["kind"], c, tuple(float(v) for v in o.get("size", (0.5, 0.5, 1.0)))[:3],
                                  float(o.get("radius", 0.2)), float(o.get("height", 1.5)), float(o.get("yaw_deg", 0.0)),
                                  texture, elevation))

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
    brightness = _number(data.get("brightness", 1.0), f"{where}: brightness", 0.2, 2.0)
    walls = []
    for i, w in enumerate(data.get("walls") or []):
        if not isinstance(w, dict) or "from" not in w or "to" not in w:
            raise WorldSpecError(f"{where}: wall {i} must be a mapping with 'from' and 'to'")
        unknown_w = set(w) - {"from", "to", "height_m", "thickness_m", "texture", "span_m"}
        if unknown_w:
            raise WorldSpecError(f"{where}: wall {i} has unknown keys {sorted(unknown_w)}")
        wall = Wall(_pair(w["from"], f"wall {i} from"), _pair(w["to"], f"wall {i} to"),
                    _number(w.get("height_m", 2.5), f"{where}: wall {i} height_m", 0.05, 20.0),
                    _number(w.get("thickness_m", 0.15), f"{where}: wall {i} thickness_m", 0.01, 5.0),
                    _texture(w.get("texture", ""), f"{where}: wall {i} texture", folder),
                    _number(w.get("span_m", 2.0), f"{where}: wall {i} span_m", 0.05, 100.0))
        if wall.length() < 0.05:
            raise WorldSpecError(f"{where}: wall {i} is shorter than 5 cm (from {list(wall.start)} to {list(wall.end)})")
        for end, which in ((wall.start, "from"), (wall.end, "to")):
            if not (-1.0 <= end[0] <= sx + 1.0 and -1.0 <= end[1] <= sy + 1.0):
                raise WorldSpecError(f"{where}: wall {i} '{which}' {list(end)} lies outside the world")
        walls.append(wall)
    spec = WorldSpec(str(data.get("name", default_name)), str(data.get("description", "")), (sx, sy), ground, lighting,
                     tuple(regions), tuple(obstacles), start, goal, route, preference, source, fence, tuple(shadows),
                     brightness, tuple(walls), tuple(own), _people(data.get("people"), where, sx, sy),
                     _replay(data.get("replay"), where, folder))
    _check_overlaps(spec, where)
    return spec


def _people(data, where: str, sx: float, sy: float) -> tuple[Person, ...]:
    if data is None:
        return ()
    if not isinstance(data, list):
        raise WorldSpecError(f"{where}: people must be a list of {{start, goal, ...}}")
    out = []
    for i, d in enumerate(data):
        what = f"{where}: person {i}"
        if not isinstance(d, dict) or "start" not in d or "goal" not in d:
            raise WorldSpecError(f"{what} must be a mapping with 'start' and 'goal'")
        unknown = set(d) - {"start", "goal", "speed_mps", "group", "start_s", "loop", "jitter_m", "radius_m"}
        if unknown:
            raise WorldSpecError(f"{what} has unknown keys {sorted(unknown)}")
        start, goal = _pair(d["start"], f"{what} start"), _pair(d["goal"], f"{what} goal")
        for xy, which in ((start, "start"), (goal, "goal")):
            if not (0 <= xy[0] <= sx and 0 <= xy[1] <= sy):
                raise WorldSpecError(f"{what} {which} {list(xy)} lies outside the world [0, {sx}] x [0, {sy}]")
        loop = d.get("loop", False)
        if not isinstance(loop, bool):
            raise WorldSpecError(f"{what}: loop is true or false, got {loop!r}")
        group = d.get("group", -1)
        if not isinstance(group, int) or isinstance(group, bool) or group < -1:
            raise WorldSpecError(f"{what}: group must be a whole number (-1: alone), got {group!r}")
        out.append(Person(start, goal, _number(d.get("speed_mps", 1.2), f"{what} speed_mps", 0.1, 3.0), group,
                          _number(d.get("start_s", 0.0), f"{what} start_s", 0.0, 3600.0), loop,
                          _number(d.get("jitter_m", 0.3), f"{what} jitter_m", 0.0, 5.0),
                          _number(d.get("radius_m", 0.25), f"{what} radius_m", 0.1, 0.6)))
    return tuple(out)


def _replay(data, where: str, folder: Path) -> Replay | None:
    if data is None:
        return None
    what = f"{where}: replay"
    if not isinstance(data, dict) or "scene" not in data:
        raise WorldSpecError(f"{what} must be a mapping with a 'scene'")
    unknown = set(data) - {"scene", "origin", "rotate_deg", "t0_s", "switch_m"}
    if unknown:
        raise WorldSpecError(f"{what} has unknown keys {sorted(unknown)}")
    scene = str(data["scene"])
    if scene.startswith("file:"):
        path = (folder / scene[5:]).resolve()
        if not path.is_file():
            raise WorldSpecError(f"{what}: no trajectory file {str(path)!r}")
        scene = f"file:{path}"
    elif not scene or "/" in scene or "\\" in scene:
        raise WorldSpecError(f"{what}: scene must be a scene name or file:PATH, got {scene!r}")
    return Replay(scene, _pair(data.get("origin", (0.0, 0.0)), f"{what} origin"),
                  _number(data.get("rotate_deg", 0.0), f"{what} rotate_deg", -360.0, 360.0),
                  _number(data.get("t0_s", 0.0), f"{what} t0_s", 0.0, 1e5),
                  _number(data.get("switch_m", 3.0), f"{what} switch_m", 0.0, 50.0))


def _number(value, what: str, lo: float, hi: float) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise WorldSpecError(f"{what} must be a number, got {value!r}") from None
    if not (np.isfinite(x) and lo <= x <= hi):
        raise WorldSpecError(f"{what} must be in [{lo:g}, {hi:g}], got {value!r}")
    return x


def _texture(value, what: str, folder: Path) -> str:
    """A texture or photo source, checked; a ``file:`` path is made absolute and must be a readable image."""
    if value in ("", None):
        return ""
    text = str(value)
    kind, sep, name = text.partition(":")
    if not sep or not name or kind not in TEXTURE_KINDS:
        raise WorldSpecError(f"{what} must be etr:NAME, skimage:NAME or file:PATH, got {value!r}")
    if kind != "file":
        return text
    path = (folder / name).resolve()
    if not path.is_file():
        raise WorldSpecError(f"{what}: no image file {str(path)!r}")
    if not _readable_image(path):
        raise WorldSpecError(f"{what}: {str(path)!r} is not an image OpenCV can read")
    return f"file:{path}"


def _readable_image(path: Path) -> bool:
    """Whether OpenCV decodes the file (its own warnings about a broken file silenced: the error says it)."""
    from cv2.utils import logging as cv_logging
    level = cv_logging.getLogLevel()
    cv_logging.setLogLevel(cv_logging.LOG_LEVEL_SILENT)
    try:
        return cv2.imread(str(path), cv2.IMREAD_COLOR) is not None
    finally:
        cv_logging.setLogLevel(level)


_FEEL_KEYS = ("friction", "drag_n_per_mps", "roughness_m", "wavelength_m")
_FEEL_RANGES = {"friction": (0.05, 2.0), "drag_n_per_mps": (0.0, 500.0), "roughness_m": (0.0, 0.2),
                "wavelength_m": (0.02, 5.0)}


def _own_terrains(data, where: str, folder: Path) -> list[Terrain]:
    """The world file's ``terrains`` mapping: new terrains, or library ones with other photos (or feel)."""
    if data is None:
        return []
    if not isinstance(data, dict):
        raise WorldSpecError(f"{where}: terrains must map a terrain name to its definition")
    out = []
    for name, d in data.items():
        what = f"{where}: terrain {name!r}"
        if not isinstance(d, dict):
            raise WorldSpecError(f"{what} must be a mapping")
        unknown = set(d) - {"description", "photos", "photo_span_m", "tint", "feel", "feels_like"}
        if unknown:
            raise WorldSpecError(f"{what} has unknown keys {sorted(unknown)}")
        base = LIBRARY.get(str(name))
        if base is None and "photos" not in d:
            raise WorldSpecError(f"{what} is not a library terrain, so it needs 'photos'")
        like = d.get("feels_like")
        if like is not None and like not in LIBRARY:
            raise WorldSpecError(f"{what}: feels_like names unknown terrain {like!r}; known: {', '.join(sorted(LIBRARY))}")
        if "feel" in d:
            f = d["feel"]
            if not isinstance(f, dict) or set(f) != set(_FEEL_KEYS):
                raise WorldSpecError(f"{what}: feel must give exactly {', '.join(_FEEL_KEYS)}")
            feel = Feel(*(_number(f[k], f"{what} feel.{k}", *_FEEL_RANGES[k]) for k in _FEEL_KEYS))
        elif like is not None:
            feel = LIBRARY[like].feel
        elif base is not None:
            feel = base.feel
        else:
            raise WorldSpecError(f"{what} is not a library terrain, so it needs a 'feel' or 'feels_like'")
        photos = d.get("photos", list(base.appearance.photos) if base else [])
        if not isinstance(photos, list) or not photos:
            raise WorldSpecError(f"{what}: photos must be a non-empty list of sources")
        photos = [_texture(p, f"{what} photo", folder) for p in photos]
        tint = d.get("tint", list(base.appearance.tint) if base else [1.0, 1.0, 1.0])
        try:
            tint = tuple(_number(v, f"{what} tint", 0.0, 4.0) for v in tint)
        except TypeError:
            raise WorldSpecError(f"{what}: tint must be three numbers") from None
        if len(tint) != 3:
            raise WorldSpecError(f"{what}: tint must be three numbers")
        span = _number(d.get("photo_span_m", base.appearance.photo_span_m if base else 1.0), f"{what} photo_span_m",
                       0.05, 50.0)
        look = base.appearance if base else Appearance((), 1.0, (1.0, 1.0, 1.0), "speckle", (128, 128, 128))
        out.append(Terrain(str(name), str(d.get("description", base.description if base else name)),
                           replace(look, photos=tuple(photos), photo_span_m=span, tint=tint), feel))
    return out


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
