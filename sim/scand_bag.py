"""Writing a social-navigation demonstration as a ROS 1 bag with SCAND's topics and types.

SCAND's Jackal bags carry ``/velodyne_points`` (sensor_msgs/PointCloud2), ``/jackal_velocity_controller/odom``
(nav_msgs/Odometry) and ``/bluetooth_teleop/joy`` (sensor_msgs/Joy); its Spot bags ``/velodyne_points``,
``/odom`` and ``/joystick``. A teleoperated simulator run is written the Spot way plus ``/scan``
(sensor_msgs/LaserScan), ``/cmd_vel`` (geometry_msgs/Twist), the camera (``/camera/image/compressed``)
and the operator's tags on ``/tags`` (std_msgs/String), so ``alignav social import`` reads SCAND's bags
and ours alike. The bag is written under a scratch name and renamed into place when complete.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from rosbags.rosbag1 import Writer
from rosbags.typesys import Stores, get_typestore

TYPESTORE = get_typestore(Stores.ROS1_NOETIC)
T = TYPESTORE.types

SCAND_TOPICS = {
    "jackal": {"cloud": "/velodyne_points", "odom": "/jackal_velocity_controller/odom", "joy": "/bluetooth_teleop/joy"},
    "spot": {"cloud": "/velodyne_points", "odom": "/odom", "joy": "/joystick"},
}
EXTRA_TOPICS = {"scan": "/scan", "cmd_vel": "/cmd_vel", "tags": "/tags", "image": "/camera/image/compressed"}
TYPES = {"cloud": "sensor_msgs/msg/PointCloud2", "odom": "nav_msgs/msg/Odometry", "joy": "sensor_msgs/msg/Joy",
         "scan": "sensor_msgs/msg/LaserScan", "cmd_vel": "geometry_msgs/msg/Twist", "tags": "std_msgs/msg/String",
         "image": "sensor_msgs/msg/CompressedImage"}


def _header(stamp_ns: int, frame: str, seq: int = 0):
    return T["std_msgs/msg/Header"](seq=seq, stamp=T["builtin_interfaces/msg/Time"](sec=stamp_ns // 1_000_000_000,
                                                                                  nanosec=stamp_ns % 1_000_000_000),
                                    frame_id=frame)


class ScandBagWriter:
    """Context manager; ``robot`` picks SCAND's topic names (``jackal`` or ``spot``), ``extra`` adds /scan,
    /cmd_vel and /tags."""

    def __init__(self, path: str | Path, robot: str = "spot", extra: bool = True):
        if robot not in SCAND_TOPICS:
            raise ValueError(f"robot must be one of {sorted(SCAND_TOPICS)}, got {robot!r}")
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"{self.path} exists already; not overwriting")
        self._tmp = self.path.with_name(f".{self.path.name}.partial-{os.getpid()}.bag")
        self._tmp.unlink(missing_ok=True)
        self.topics = SCAND_TOPICS[robot] | (EXTRA_TOPICS if extra else {})
        self._writer = Writer(self._tmp)
        self._conn: dict = {}

    def __enter__(self) -> ScandBagWriter:
        self._writer.open()
        for kind, topic in self.topics.items():
            self._conn[kind] = self._writer.add_connection(topic, TYPES[kind], typestore=TYPESTORE)
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self._writer.close()
        finally:
            if exc_type is None:
                self._tmp.rename(self.path)
            else:
                self._tmp.unlink(missing_ok=True)

    def _write(self, kind: str, stamp_ns: int, msg) -> None:
        self._writer.write(self._conn[kind], stamp_ns, TYPESTORE.serialize_ros1(msg, TYPES[kind]))

    def cloud(self, stamp_ns: int, points_xyz: np.ndarray, frame: str = "velodyne") -> None:
        """Points ``[N, 3]`` (m, the sensor's frame) as a PointCloud2 with float32 x, y, z."""
        pts = np.ascontiguousarray(points_xyz, dtype=np.float32).reshape(-1, 3)
        fields = [T["sensor_msgs/msg/PointField"](name=n, offset=4 * i, datatype=7, count=1) for i, n in enumerate("xyz")]
        msg = T["sensor_msgs/msg/PointCloud2"](header=_header(stamp_ns, frame), height=1, width=len(pts), fields=fields,
                                               is_bigendian=False, point_step=12, row_step=12 * len(pts),
                                               data=np.frombuffer(pts.tobytes(), dtype=np.uint8), is_dense=True)
        self._write("cloud", stamp_ns, msg)

    def odometry(self, stamp_ns: int, x: float, y: float, yaw: float, v: float, omega: float) -> None:
        q = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=float(np.sin(yaw / 2)), w=float(np.cos(yaw / 2)))
        pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0), orientation=q)
        vec = T["geometry_msgs/msg/Vector3"]
        twist = T["geometry_msgs/msg/Twist"](linear=vec(x=float(v), y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=float(omega)))
        msg = T["nav_msgs/msg/Odometry"](header=_header(stamp_ns, "odom"), child_frame_id="base_link",
                                         pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                                         twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))
        self._write("odom", stamp_ns, msg)

    def joy(self, stamp_ns: int, axes, buttons) -> None:
        msg = T["sensor_msgs/msg/Joy"](header=_header(stamp_ns, "joy"), axes=np.asarray(axes, np.float32),
                                       buttons=np.asarray(buttons, np.int32))
        self._write("joy", stamp_ns, msg)

    def cmd_vel(self, stamp_ns: int, v: float, omega: float) -> None:
        vec = T["geometry_msgs/msg/Vector3"]
        self._write("cmd_vel", stamp_ns, T["geometry_msgs/msg/Twist"](linear=vec(x=float(v), y=0.0, z=0.0),
                                                                      angular=vec(x=0.0, y=0.0, z=float(omega))))

    def scan(self, stamp_ns: int, ranges: np.ndarray, angle_min: float, angle_increment: float, range_max: float) -> None:
        r = np.asarray(ranges, np.float32)
        msg = T["sensor_msgs/msg/LaserScan"](header=_header(stamp_ns, "laser"), angle_min=float(angle_min),
                                             angle_max=float(angle_min + angle_increment * (len(r) - 1)),
                                             angle_increment=float(angle_increment), time_increment=0.0, scan_time=0.1,
                                             range_min=0.1, range_max=float(range_max), ranges=r,
                                             intensities=np.zeros(0, np.float32))
        self._write("scan", stamp_ns, msg)

    def tag(self, stamp_ns: int, text: str) -> None:
        self._write("tags", stamp_ns, T["std_msgs/msg/String"](data=str(text)))

    def image(self, stamp_ns: int, jpeg: bytes) -> None:
        msg = T["sensor_msgs/msg/CompressedImage"](header=_header(stamp_ns, "camera"), format="jpeg",
                                                   data=np.frombuffer(jpeg, dtype=np.uint8))
        self._write("image", stamp_ns, msg)
