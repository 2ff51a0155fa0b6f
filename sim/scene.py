"""The pybullet world built from a world spec: textured ground, a heightfield that feels, obstacles.

The ground has two bodies in one: a flat textured mesh the camera sees (so the flat-ground
homography holds, as on a real sidewalk) and a heightfield the wheels touch, whose bumps come from
each terrain's feel. Friction and drag are applied per wheel from the terrain under it (see
``feel_at``): that is physics, not sensing.
"""

from __future__ import annotations

import os
import pkgutil
import shutil
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np

from alignav.models.geometry import CameraModel

from .ground import HEIGHT_CELL_M, TEXTURE_PX_PER_M, TILE_M, apply_shadows, draw_ground_texture, shadow_light  # noqa: F401
from .terrains import Feel, bump_field
from .textures import draw_surface
from .worlds import Obstacle, WorldSpec


@contextmanager
def quiet_c_output():
    """Silence what C code writes to the process's stdout and stderr (descriptors 1 and 2) for a moment."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


with quiet_c_output():  # pybullet prints its build banner on import
    import pybullet

RENDERERS = ("auto", "egl", "tiny")


def _projection_from_intrinsics(K: np.ndarray, width: int, height: int, near: float = 0.05, far: float = 60.0) -> list[float]:
    """OpenGL projection (column-major) that renders exactly the pinhole K (OpenCV pixel centres)."""
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2] + 0.5, K[1, 2] + 0.5
    p = np.array([[2 * fx / width, 0, (width - 2 * cx) / width, 0],
                  [0, 2 * fy / height, (2 * cy - height) / height, 0],
                  [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)],
                  [0, 0, -1, 0]])
    return p.T.flatten().tolist()


def _view_from_pose(world_from_optical: np.ndarray) -> list[float]:
    """OpenGL view matrix (column-major) of an optical frame (z forward, y down)."""
    gl_from_optical = np.diag([1.0, -1.0, -1.0, 1.0])
    return (gl_from_optical @ np.linalg.inv(world_from_optical)).T.flatten().tolist()


class Scene:
    """One pybullet client holding one world. Close it (or use ``with``) to free the client and its files."""

    def __init__(self, spec: WorldSpec, seed: int = 0, renderer: str = "auto", photos: bool = True,
                 texture_px_per_m: int = TEXTURE_PX_PER_M):
        if renderer not in RENDERERS:
            raise ValueError(f"renderer must be one of {RENDERERS}")
        self.spec = spec
        self.rng = np.random.default_rng(seed)
        self.client = pybullet.connect(pybullet.DIRECT)
        self._workdir = Path(tempfile.mkdtemp(prefix="alignav-scene-"))
        self.renderer = "tiny"
        self._egl_plugin = -1
        if renderer in ("auto", "egl"):
            self._egl_plugin = self._load_egl()
            if self._egl_plugin >= 0:
                self.renderer = "egl"
            elif renderer == "egl":
                self.close()
                raise RuntimeError("the EGL renderer plugin could not be loaded here; use --renderer tiny")
        pybullet.setGravity(0, 0, -9.81, physicsClientId=self.client)
        self.names = spec.terrains()
        self.grid = spec.terrain_grid(HEIGHT_CELL_M)  # [ny, nx], row 0 at y = 0
        library = spec.library()
        self._feels = [library[n].feel for n in self.names]
        self.texture = draw_ground_texture(spec, self.rng, texture_px_per_m, photos)
        self._pictures = 0  # textured bodies so far: each writes its own mesh and picture files
        self._build_ground()
        self._build_obstacles()
        self._build_walls()

    # -- construction -------------------------------------------------------------------------
    def _load_egl(self) -> int:
        loader = pkgutil.get_loader("eglRenderer")
        if loader is None:
            return -1
        with quiet_c_output():  # the plugin prints its GL driver banner from C
            try:
                return pybullet.loadPlugin(loader.get_filename(), "_eglRendererPlugin", physicsClientId=self.client)
            except pybullet.error:
                return -1

    def _build_ground(self) -> None:
        sx, sy = self.spec.size_m
        # Visual: a grid of 1 m quads (small triangles keep both renderers' clipping sane) with the world texture.
        nx, ny = int(np.ceil(sx)), int(np.ceil(sy))
        xs, ys = np.linspace(0, sx, nx + 1), np.linspace(0, sy, ny + 1)
        lines = [f"v {x:.4f} {y:.4f} 0" for y in ys for x in xs]
        # OBJ texture v runs bottom-up in the image, so v = 1 - y / sy puts texture row 0 at y = 0.
        lines += [f"vt {x / sx:.6f} {1.0 - y / sy:.6f}" for y in ys for x in xs]
        lines.append("vn 0 0 1")
        for j in range(ny):
            for i in range(nx):
                a = j * (nx + 1) + i + 1
                b, c, d = a + 1, a + nx + 1, a + nx + 2
                lines += [f"f {a}/{a}/1 {b}/{b}/1 {d}/{d}/1", f"f {a}/{a}/1 {d}/{d}/1 {c}/{c}/1"]
        obj = self._workdir / "ground.obj"
        obj.write_text("\n".join(lines) + "\n")
        png = self._workdir / "ground.png"
        cv2.imwrite(str(png), cv2.cvtColor(self.texture, cv2.COLOR_RGB2BGR))
        # Collision: a heightfield of each terrain's bumps, blended over 0.1 m at borders.
        heights = np.zeros(self.grid.shape, dtype=np.float32)
        for k, feel in enumerate(self._feels):
            mask = (self.grid == k).astype(np.float32)
            if mask.any():
                blend = cv2.GaussianBlur(mask, (0, 0), 0.1 / HEIGHT_CELL_M)
                heights += blend * bump_field(self.rng, self.grid.shape, HEIGHT_CELL_M, feel)
        self.heights = heights
        ny_c, nx_c = heights.shape
        shape = pybullet.createCollisionShape(
            pybullet.GEOM_HEIGHTFIELD, meshScale=[HEIGHT_CELL_M, HEIGHT_CELL_M, 1.0],
            heightfieldData=heights.ravel().tolist(), numHeightfieldRows=nx_c, numHeightfieldColumns=ny_c,
            physicsClientId=self.client)
        # pybullet centres a heightfield on its AABB, heights included: shift so height 0 sits at z = 0.
        mid = (float(heights.max()) + float(heights.min())) / 2.0
        cx = (nx_c - 1) * HEIGHT_CELL_M / 2.0 + HEIGHT_CELL_M / 2.0
        cy = (ny_c - 1) * HEIGHT_CELL_M / 2.0 + HEIGHT_CELL_M / 2.0
        # One body: the heightfield collides, the flat mesh is what renders (a body's collision shape
        # is drawn only when it has no visual shape).
        visual = pybullet.createVisualShape(pybullet.GEOM_MESH, fileName=str(obj), visualFramePosition=[-cx, -cy, -mid],
                                            physicsClientId=self.client)
        self.ground = pybullet.createMultiBody(0, shape, visual, [cx, cy, mid], physicsClientId=self.client)
        tex_id = pybullet.loadTexture(str(png), physicsClientId=self.client)
        pybullet.changeVisualShape(self.ground, -1, textureUniqueId=tex_id, rgbaColor=[1, 1, 1, 1],
                                   physicsClientId=self.client)
        pybullet.changeDynamics(self.ground, -1, lateralFriction=1.0, restitution=0.0,
                                physicsClientId=self.client)

    def _build_obstacles(self) -> None:
        self.obstacle_ids = []
        for o in self.spec.obstacles:
            if o.kind == "box" and o.texture:
                self.obstacle_ids.append(self._textured_box(o))
                continue
            if o.kind == "box":
                half = [o.size[0] / 2, o.size[1] / 2, o.size[2] / 2]
                col = pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half, physicsClientId=self.client)
                vis = pybullet.createVisualShape(pybullet.GEOM_BOX, halfExtents=half, rgbaColor=[0.55, 0.35, 0.2, 1],
                                                 physicsClientId=self.client)
                z = o.size[2] / 2
            else:
                col = pybullet.createCollisionShape(pybullet.GEOM_CYLINDER, radius=o.radius, height=o.height,
                                                    physicsClientId=self.client)
                vis = pybullet.createVisualShape(pybullet.GEOM_CYLINDER, radius=o.radius, length=o.height,
                                                 rgbaColor=[0.35, 0.25, 0.15, 1], physicsClientId=self.client)
                z = o.height / 2
            orn = pybullet.getQuaternionFromEuler([0, 0, np.radians(o.yaw_deg)])
            self.obstacle_ids.append(pybullet.createMultiBody(0, col, vis, [o.center[0], o.center[1], z + o.elevation_m],
                                                              orn, physicsClientId=self.client))
        if self.spec.fence:
            self._build_fence()

    def _textured_box(self, o: Obstacle) -> int:
        """A box with a picture on each side face (a poster, a door, a bench, a parked car)."""
        half = (o.size[0] / 2, o.size[1] / 2, o.size[2] / 2)
        picture = draw_surface(o.texture, max(o.size[0], o.size[1]), o.size[2], self.rng)
        return self._picture_body(half, picture, (o.center[0], o.center[1], half[2] + o.elevation_m), np.radians(o.yaw_deg))

    def _build_walls(self) -> None:
        """Each wall as pieces of about its span, every piece its own crop of the wall's picture. A wall reaches
        half its thickness past both ends, so two walls that share an end meet without a gap."""
        self.wall_ids = []
        for w in self.spec.walls:
            direction = (np.array(w.end) - np.array(w.start)) / w.length()
            first = np.array(w.start) - direction * w.thickness_m / 2
            length = w.length() + w.thickness_m
            yaw = float(np.arctan2(direction[1], direction[0]))
            pieces = max(1, int(np.ceil(length / w.span_m))) if w.texture else 1
            half = (length / pieces / 2, w.thickness_m / 2, w.height_m / 2)
            for k in range(pieces):
                cx, cy = first + direction * (k + 0.5) * length / pieces
                if w.texture:
                    picture = draw_surface(w.texture, 2 * half[0], w.height_m, self.rng, span_m=w.span_m)
                    self.wall_ids.append(self._picture_body(half, picture, (cx, cy, half[2]), yaw))
                    continue
                col = pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=list(half), physicsClientId=self.client)
                vis = pybullet.createVisualShape(pybullet.GEOM_BOX, halfExtents=list(half), rgbaColor=[0.8, 0.8, 0.78, 1],
                                                 physicsClientId=self.client)
                orn = pybullet.getQuaternionFromEuler([0, 0, yaw])
                self.wall_ids.append(pybullet.createMultiBody(0, col, vis, [cx, cy, half[2]], orn,
                                                              physicsClientId=self.client))

    def _picture_body(self, half: tuple[float, float, float], picture: np.ndarray, center: tuple[float, float, float],
                      yaw: float) -> int:
        """A static box body whose four side faces each show ``picture`` upright (pybullet's own box maps a
        texture atlas onto its faces, so the mesh is written here with one whole picture per face)."""
        index = self._pictures
        self._pictures += 1
        obj, png = self._workdir / f"picture-{index}.obj", self._workdir / f"picture-{index}.png"
        obj.write_text(box_obj(half))
        cv2.imwrite(str(png), cv2.cvtColor(picture, cv2.COLOR_RGB2BGR))
        col = pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=list(half), physicsClientId=self.client)
        vis = pybullet.createVisualShape(pybullet.GEOM_MESH, fileName=str(obj), physicsClientId=self.client)
        orn = pybullet.getQuaternionFromEuler([0, 0, yaw])
        body = pybullet.createMultiBody(0, col, vis, list(center), orn, physicsClientId=self.client)
        tex = pybullet.loadTexture(str(png), physicsClientId=self.client)
        pybullet.changeVisualShape(body, -1, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1], physicsClientId=self.client)
        return body

    def _build_fence(self, height_m: float = 0.6, thickness_m: float = 0.1) -> None:
        """Walls just outside the world's border: the laser sees them, so no planner drives off the map."""
        sx, sy = self.spec.size_m
        t = thickness_m
        for cx, cy, hx, hy in ((sx / 2, -t / 2, sx / 2 + t, t / 2), (sx / 2, sy + t / 2, sx / 2 + t, t / 2),
                               (-t / 2, sy / 2, t / 2, sy / 2 + t), (sx + t / 2, sy / 2, t / 2, sy / 2 + t)):
            half = [hx, hy, height_m / 2]
            col = pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half, physicsClientId=self.client)
            vis = pybullet.createVisualShape(pybullet.GEOM_BOX, halfExtents=half, rgbaColor=[0.6, 0.6, 0.62, 1],
                                             physicsClientId=self.client)
            self.obstacle_ids.append(pybullet.createMultiBody(0, col, vis, [cx, cy, height_m / 2],
                                                              physicsClientId=self.client))

    # -- queries ------------------------------------------------------------------------------
    def _cell(self, x: float, y: float) -> int:
        j = int(np.clip(y / HEIGHT_CELL_M, 0, self.grid.shape[0] - 1))
        i = int(np.clip(x / HEIGHT_CELL_M, 0, self.grid.shape[1] - 1))
        return int(self.grid[j, i])

    def feel_at(self, x: float, y: float) -> Feel:
        """The feel of the ground under a world point (used by the physics of the wheels)."""
        return self._feels[self._cell(x, y)]

    def terrain_name_at(self, x: float, y: float) -> str:
        """Ground-truth terrain name (evaluation topic ``/sim/terrain`` only)."""
        return self.names[self._cell(x, y)]

    def render(self, camera: CameraModel, world_from_base: np.ndarray) -> np.ndarray:
        """RGB uint8 image of the camera mounted on a base at ``world_from_base`` (4x4, base_footprint)."""
        view = _view_from_pose(camera.world_from_optical(world_from_base))
        proj = _projection_from_intrinsics(camera.K, camera.width, camera.height)
        renderer = pybullet.ER_BULLET_HARDWARE_OPENGL if self.renderer == "egl" else pybullet.ER_TINY_RENDERER
        night = self.spec.lighting == "night"
        _, _, rgba, _, _ = pybullet.getCameraImage(
            camera.width, camera.height, view, proj, renderer=renderer, shadow=0,
            lightDirection=[0.4, 0.3, 1.0], lightAmbientCoeff=0.75, lightDiffuseCoeff=0.3, lightSpecularCoeff=0.0,
            flags=pybullet.ER_NO_SEGMENTATION_MASK, physicsClientId=self.client)
        img = np.asarray(rgba, dtype=np.uint8).reshape(camera.height, camera.width, 4)[:, :, :3]
        if self.spec.brightness != 1.0:
            img = np.clip(img.astype(np.float32) * self.spec.brightness, 0, 255).astype(np.uint8)
        return apply_night(img, self.rng) if night else np.ascontiguousarray(img)

    def close(self) -> None:
        if self.client is not None and self.client >= 0:
            try:
                with quiet_c_output():
                    if self._egl_plugin >= 0:
                        pybullet.unloadPlugin(self._egl_plugin, physicsClientId=self.client)
                    pybullet.disconnect(self.client)
            except pybullet.error:
                pass
            self.client = -1
        shutil.rmtree(self._workdir, ignore_errors=True)

    def __enter__(self) -> Scene:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def box_obj(half: tuple[float, float, float]) -> str:
    """Wavefront OBJ of a box with half extents ``half``: each side face maps the whole texture, upright and
    unmirrored as seen from outside (u along the viewer's right, v up); top and bottom take it too."""
    hx, hy, hz = half
    faces = [  # four corners each, counter-clockwise seen from outside: bottom-left, bottom-right, top-right, top-left
        [(hx, -hy, -hz), (hx, hy, -hz), (hx, hy, hz), (hx, -hy, hz)],        # +x, the viewer's right is +y
        [(-hx, hy, -hz), (-hx, -hy, -hz), (-hx, -hy, hz), (-hx, hy, hz)],    # -x
        [(hx, hy, -hz), (-hx, hy, -hz), (-hx, hy, hz), (hx, hy, hz)],        # +y, right is -x
        [(-hx, -hy, -hz), (hx, -hy, -hz), (hx, -hy, hz), (-hx, -hy, hz)],    # -y
        [(-hx, -hy, hz), (hx, -hy, hz), (hx, hy, hz), (-hx, hy, hz)],        # top
        [(-hx, hy, -hz), (hx, hy, -hz), (hx, -hy, -hz), (-hx, -hy, -hz)],    # bottom
    ]
    normals = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]
    lines = ["vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1"]
    for k, (corners, n) in enumerate(zip(faces, normals)):
        lines += [f"v {x:.5f} {y:.5f} {z:.5f}" for x, y, z in corners]
        lines.append(f"vn {n[0]} {n[1]} {n[2]}")
        a = 4 * k + 1
        lines += [f"f {a}/1/{k + 1} {a + 1}/2/{k + 1} {a + 2}/3/{k + 1}", f"f {a}/1/{k + 1} {a + 2}/3/{k + 1} {a + 3}/4/{k + 1}"]
    return "\n".join(lines) + "\n"


def apply_night(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Night as a camera sees it: a headlight pool that falls off with distance, blue cast, sensor noise."""
    h, w = img.shape[:2]
    rows = np.linspace(0.0, 1.0, h)[:, None]
    cols = np.linspace(-1.0, 1.0, w)[None, :]
    # Brightest at the bottom centre (near ground in the headlight), dark towards the horizon.
    light = np.clip(0.08 + 0.55 * rows ** 2 * (1.0 - 0.5 * cols ** 2), 0.0, 1.0)
    out = img.astype(np.float32) * light[..., None] * np.array([0.8, 0.9, 1.15])
    out += rng.normal(0.0, 3.0, out.shape)
    return np.clip(out, 0, 255).astype(np.uint8)
