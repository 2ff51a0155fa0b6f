"""Camera geometry on flat ground: poses, projection, and the ground-plane homographies.

Frames (REP 103/105): the robot's ``base`` frame is ``base_footprint`` (x forward, y left, z up,
origin on the ground under the robot's centre); a 2-D pose ``(x, y, yaw)`` places it in the
world (odometry) frame. The camera's *body* frame is x forward, y left, z up; its *optical* frame
is z forward, x right, y down, the convention of ``CameraInfo`` intrinsics. Pixels follow OpenCV:
``(u, v)`` = (column, row) with the centre of pixel (0, 0) at (0, 0).

A ground patch is a square of ``size_m`` metres centred on a pose and aligned with its heading,
cut as ``size_px`` x ``size_px`` pixels: row 0 is the far (forward) edge, column 0 the left edge,
so a patch looks the way the ground looks on a bird's-eye view with the robot driving up.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

# Optical axes expressed in the camera body frame: columns are optical x (right), y (down), z (fwd).
OPTICAL_IN_BODY = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def rotation_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation matrix R = Rz(yaw) Ry(pitch) Rx(roll) (fixed-axis roll, pitch, yaw; radians)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def transform(rotation: np.ndarray, translation: np.ndarray | list[float]) -> np.ndarray:
    """4x4 homogeneous transform from a 3x3 rotation and a translation in metres."""
    t = np.eye(4)
    t[:3, :3] = rotation
    t[:3, 3] = np.asarray(translation, dtype=float)
    return t


def pose2d_matrix(x: float, y: float, yaw: float) -> np.ndarray:
    """4x4 world-from-base transform of a planar pose (metres, radians)."""
    return transform(rotation_rpy(0.0, 0.0, yaw), [x, y, 0.0])


@dataclass(frozen=True)
class CameraModel:
    """A pinhole camera on a robot.

    K: 3x3 intrinsics (pixels); width, height: image size (pixels);
    base_from_optical: 4x4 pose of the optical frame in the base frame (metres).
    """

    K: np.ndarray
    width: int
    height: int
    base_from_optical: np.ndarray

    @staticmethod
    def from_mount(K: np.ndarray, width: int, height: int, xyz_m: list[float], rpy_rad: list[float]) -> CameraModel:
        """Camera whose body frame sits at ``xyz_m`` with orientation ``rpy_rad`` in the base frame."""
        body = rotation_rpy(*rpy_rad)
        return CameraModel(np.asarray(K, dtype=float), int(width), int(height), transform(body @ OPTICAL_IN_BODY, xyz_m))

    def world_from_optical(self, world_from_base: np.ndarray) -> np.ndarray:
        return world_from_base @ self.base_from_optical


def project_points(camera: CameraModel, world_from_base: np.ndarray, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixels ``[N, 2]`` and depths ``[N]`` (metres along the optical axis) of world points ``[N, 3]``."""
    optical_from_world = np.linalg.inv(camera.world_from_optical(world_from_base))
    pts = np.asarray(points_world, dtype=float).reshape(-1, 3)
    cam = pts @ optical_from_world[:3, :3].T + optical_from_world[:3, 3]
    depth = cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uvw = cam @ camera.K.T
        uv = uvw[:, :2] / uvw[:, 2:3]
    return uv, depth


def ground_homography(camera: CameraModel, world_from_base: np.ndarray) -> np.ndarray:
    """3x3 H sending a ground point ``(x, y, 1)`` of the world plane z = 0 to its pixel ``(u, v, 1)``."""
    optical_from_world = np.linalg.inv(camera.world_from_optical(world_from_base))
    r, t = optical_from_world[:3, :3], optical_from_world[:3, 3]
    return camera.K @ np.column_stack([r[:, 0], r[:, 1], t])


def patch_to_ground(center_pose: tuple[float, float, float], size_m: float, size_px: int) -> np.ndarray:
    """3x3 affine sending patch pixel ``(col, row, 1)`` to the world ground point ``(x, y, 1)``."""
    x, y, yaw = center_pose
    s = size_m / size_px
    half = size_m / 2.0
    # Patch pixel -> point in the centre pose's frame: forward = half - (row + .5) s, left = half - (col + .5) s.
    local = np.array([[0.0, -s, half - 0.5 * s], [-s, 0.0, half - 0.5 * s], [0.0, 0.0, 1.0]])
    c, si = np.cos(yaw), np.sin(yaw)
    world = np.array([[c, -si, x], [si, c, y], [0.0, 0.0, 1.0]])
    return world @ local


def patch_homography(camera: CameraModel, view_pose: tuple[float, float, float], center_pose: tuple[float, float, float],
                     size_m: float, size_px: int) -> np.ndarray:
    """3x3 H sending patch pixels of the ground at ``center_pose`` to pixels of the image taken at ``view_pose``."""
    return ground_homography(camera, pose2d_matrix(*view_pose)) @ patch_to_ground(center_pose, size_m, size_px)


def warp_patch(image: np.ndarray, homography: np.ndarray, size_px: int) -> np.ndarray:
    """Cut the patch whose pixels ``homography`` sends into ``image``; unseen pixels are black."""
    return cv2.warpPerspective(image, homography, (size_px, size_px), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=0)


def bev_to_base(x_range_m: tuple[float, float], y_range_m: tuple[float, float], px_per_m: float) -> np.ndarray:
    """3x3 affine sending bird's-eye pixel ``(col, row, 1)`` to base-frame ground ``(x, y, 1)``.

    Row 0 is the far edge (x = x_max), column 0 the left edge (y = y_max), as the robot sees it.
    """
    s = 1.0 / px_per_m
    return np.array([[0.0, -s, x_range_m[1] - 0.5 * s], [-s, 0.0, y_range_m[1] - 0.5 * s], [0.0, 0.0, 1.0]])


def bird_eye_view(image: np.ndarray, camera: CameraModel, x_range_m: tuple[float, float] = (0.5, 4.0),
                  y_range_m: tuple[float, float] = (-2.0, 2.0), px_per_m: float = 150.0) -> np.ndarray:
    """Bird's-eye image of the ground ahead (flat-ground homography), in the base frame."""
    h = ground_homography(camera, np.eye(4)) @ bev_to_base(x_range_m, y_range_m, px_per_m)
    w_px = int(round((y_range_m[1] - y_range_m[0]) * px_per_m))
    h_px = int(round((x_range_m[1] - x_range_m[0]) * px_per_m))
    return cv2.warpPerspective(image, h, (w_px, h_px), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=0)


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Angle(s) wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi
