"""Robot profiles: what a dataset builder must know about a robot (topics, camera, patches, IPT channels).

A profile is plain data (a YAML file a user writes for their robot; see ``store/profiles/``); this
module validates it and derives the camera model and the view rules from it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ProfileError
from .geometry import CameraModel
from .patches import ViewSelection, visible_fractions

IPT_SOURCES = ("imu", "joint_states")
IMU_FIELDS = tuple(f"{a}.{c}" for a in ("angular_velocity", "linear_acceleration") for c in "xyz")
JOINT_FIELDS = ("position", "velocity", "effort")


@dataclass(frozen=True)
class IptChannel:
    name: str
    source: str  # imu | joint_states
    field: str  # imu: angular_velocity.x ...; joint_states: position | velocity | effort
    rate_hz: float
    joint: str = ""


@dataclass(frozen=True)
class RobotProfile:
    name: str
    topics: dict[str, str]  # image, camera_info?, imu?, odometry, joint_states?, terrain?
    image_width: int
    image_height: int
    K: np.ndarray | None  # None: read from the camera_info topic
    camera_xyz_m: tuple[float, float, float]
    camera_rpy_deg: tuple[float, float, float]
    footprint_m: tuple[float, float]
    views: ViewSelection
    ipt_window_s: float
    ipt_channels: tuple[IptChannel, ...]

    def camera(self, K: np.ndarray | None = None) -> CameraModel:
        k = self.K if K is None else np.asarray(K, dtype=float)
        if k is None:
            raise ProfileError(f"profile {self.name!r} gives no intrinsics and no camera_info was read")
        return CameraModel.from_mount(k, self.image_width, self.image_height, list(self.camera_xyz_m),
                                      [float(np.radians(a)) for a in self.camera_rpy_deg])

    def to_dict(self) -> dict:
        return {
            "name": self.name, "topics": dict(self.topics),
            "camera": {"width": self.image_width, "height": self.image_height,
                       "K": None if self.K is None else np.asarray(self.K).tolist(),
                       "xyz_m": list(self.camera_xyz_m), "rpy_deg": list(self.camera_rpy_deg)},
            "footprint_m": list(self.footprint_m),
            "patch": {k: getattr(self.views, k) for k in ViewSelection.__dataclass_fields__},
            "ipt": {"window_s": self.ipt_window_s,
                    "channels": [{"name": c.name, "source": c.source, "field": c.field, "rate_hz": c.rate_hz,
                                  **({"joint": c.joint} if c.joint else {})} for c in self.ipt_channels]},
        }


def _require(d: dict, key: str, where: str):
    if not isinstance(d, dict) or key not in d:
        raise ProfileError(f"profile {where}: missing '{key}'")
    return d[key]


def profile_from_dict(d: dict, default_name: str = "profile") -> RobotProfile:
    """Validate a profile mapping; raises ProfileError naming the first problem."""
    if not isinstance(d, dict):
        raise ProfileError("a profile must be a mapping")
    name = str(d.get("name", default_name))
    topics = _require(d, "topics", name)
    for t in ("image", "odometry"):
        _require(topics, t, f"{name}.topics")
    cam = _require(d, "camera", name)
    try:
        width, height = int(_require(cam, "width", f"{name}.camera")), int(_require(cam, "height", f"{name}.camera"))
        xyz = tuple(float(v) for v in _require(cam, "xyz_m", f"{name}.camera"))
        rpy = tuple(float(v) for v in cam.get("rpy_deg", (0, 0, 0)))
        K = None if cam.get("K") is None else np.asarray(cam["K"], dtype=float).reshape(3, 3)
    except (TypeError, ValueError) as err:
        raise ProfileError(f"profile {name}: camera fields must be numbers ({err})") from None
    if len(xyz) != 3 or len(rpy) != 3 or width <= 0 or height <= 0:
        raise ProfileError(f"profile {name}: camera needs width, height > 0, xyz_m and rpy_deg of three numbers")
    if K is None and "camera_info" not in topics:
        raise ProfileError(f"profile {name}: give camera.K or a camera_info topic")
    patch = d.get("patch", {}) or {}
    unknown = set(patch) - set(ViewSelection.__dataclass_fields__)
    if unknown:
        raise ProfileError(f"profile {name}: unknown patch settings {sorted(unknown)}")
    views = ViewSelection(**{k: type(getattr(ViewSelection, k))(v) for k, v in patch.items()})
    ipt = d.get("ipt", {}) or {}
    window = float(ipt.get("window_s", 2.0))
    channels = []
    for i, c in enumerate(ipt.get("channels", []) or []):
        src, field = c.get("source"), c.get("field")
        if src not in IPT_SOURCES:
            raise ProfileError(f"profile {name}: ipt channel {i} source must be one of {IPT_SOURCES}")
        if src == "imu" and field not in IMU_FIELDS:
            raise ProfileError(f"profile {name}: imu channel {i} field must be one of {IMU_FIELDS}")
        if src == "joint_states" and (field not in JOINT_FIELDS or not c.get("joint")):
            raise ProfileError(f"profile {name}: joint channel {i} needs a joint and a field in {JOINT_FIELDS}")
        if src == "imu" and "imu" not in topics or src == "joint_states" and "joint_states" not in topics:
            raise ProfileError(f"profile {name}: ipt channel {i} reads {src} but topics has no {src}")
        rate = float(c.get("rate_hz", 0))
        if not rate > 0:
            raise ProfileError(f"profile {name}: ipt channel {i} needs rate_hz > 0")
        channels.append(IptChannel(str(c.get("name", f"{src}.{c.get('joint', '')}.{field}")), src, field, rate,
                                   str(c.get("joint", ""))))
    if not channels:
        raise ProfileError(f"profile {name}: at least one ipt channel is needed")
    footprint_m = [float(v) for v in d.get("footprint_m", (0.5, 0.5))]
    if len(footprint_m) != 2:
        raise ProfileError(f"profile {name}: footprint_m is [width, length] in metres, got {footprint_m}")
    footprint = (footprint_m[0], footprint_m[1])
    return RobotProfile(name, dict(topics), width, height, K, xyz, rpy, footprint, views, window, tuple(channels))


def check_camera_sees_ground(camera: CameraModel, views: ViewSelection) -> float:
    """The nearest distance ahead (m) at which a patch is visible enough; ProfileError when none is within range."""
    ahead = np.arange(0.0, views.max_distance_m + 1e-9, 0.05)
    poses = np.column_stack([-ahead, np.zeros_like(ahead), np.zeros_like(ahead)])  # views from behind the spot
    vis = visible_fractions(camera, poses, (0.0, 0.0, 0.0), views.patch_size_m)
    ok = np.flatnonzero(vis >= views.min_visible)
    if len(ok) == 0:
        raise ProfileError(f"the camera never sees the ground within {views.max_distance_m} m ahead "
                           f"(best visible fraction of a patch {vis.max():.2f}, need {views.min_visible}): "
                           "check camera.xyz_m, rpy_deg (pitch down is positive) and the intrinsics")
    return float(ahead[ok[0]])
