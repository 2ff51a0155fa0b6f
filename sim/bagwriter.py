"""Writing what the simulated robot senses as a ROS 2 bag (MCAP storage), with standard message types.

``--out run.mcap`` makes one self-contained MCAP file: the ROS 2 message definitions in its schemas
(``ros2msg``), CDR messages, chunk indexes, statistics and a summary, as rosbag2's MCAP storage writes
them, so Foxglove, the ``mcap`` tools and ``ros2 bag`` open it. Any other name makes a rosbag2 directory
(``metadata.yaml`` plus ``NAME.mcap``), as ``ros2 bag record -s mcap -o NAME`` does. Either is written in a
scratch directory beside the target and renamed into place when complete, so a killed or failed
recording leaves nothing at the final path.
"""

from __future__ import annotations

import logging
import os
import shutil
import sys
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

log = logging.getLogger(__name__)

TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)
T = TYPESTORE.types

TOPICS = {
    "/camera/image/compressed": "sensor_msgs/msg/CompressedImage",
    "/camera/camera_info": "sensor_msgs/msg/CameraInfo",
    "/imu": "sensor_msgs/msg/Imu",
    "/odom": "nav_msgs/msg/Odometry",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/scan": "sensor_msgs/msg/LaserScan",
    "/sim/terrain": "std_msgs/msg/String",
}


def is_mcap_file_path(path: str | Path) -> bool:
    """Whether a bag to be written at ``path`` is one MCAP file (a name ending in ``.mcap``) or a rosbag2 directory."""
    return Path(path).suffix.lower() == ".mcap"


def _header(stamp_ns: int, frame: str):
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=stamp_ns // 1_000_000_000,
                                                                          nanosec=stamp_ns % 1_000_000_000),
                                    frame_id=frame)


def _vec(v) -> object:
    return T["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _quat_xyzw(q) -> object:
    return T["geometry_msgs/msg/Quaternion"](x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))


class BagWriter:
    """Context manager writing the simulator's topics; ``path`` appears only once the bag is complete.

    A ``path`` ending in ``.mcap`` becomes one MCAP file, any other a rosbag2 directory."""

    def __init__(self, path: str | Path, topics: dict[str, str] = TOPICS):
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"{self.path} exists already; not overwriting")
        self.single_file = is_mcap_file_path(self.path)
        self._tmp = self.path.with_name(f".{self.path.name}.partial-{os.getpid()}")
        shutil.rmtree(self._tmp, ignore_errors=True)
        # rosbags writes a rosbag2 directory DIR holding DIR.mcap and metadata.yaml. Naming DIR after the final
        # name (its stem for a single file) keeps the storage file's name, and the rosbag2 metadata that rosbags
        # also embeds in the MCAP file, consistent with what ends up at ``path``: no renaming inside.
        self._bag = self._tmp / (self.path.stem if self.single_file else self.path.name)
        self._writer = Writer(self._bag, version=8, storage_plugin=StoragePlugin.MCAP)
        self._topics = topics
        self._conn = {}

    def __enter__(self) -> BagWriter:
        try:
            self._writer.open()
            for topic, msgtype in self._topics.items():
                self._conn[topic] = self._writer.add_connection(topic, msgtype, typestore=TYPESTORE)
        except BaseException:
            self.__exit__(*sys.exc_info())
            raise
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            try:
                self._writer.close()
            except Exception:  # the recording failed already; its error is the one to raise
                log.warning("%s: could not close the partial bag", self._tmp, exc_info=True)
            shutil.rmtree(self._tmp, ignore_errors=True)
            return
        try:
            self._writer.close()
            if self.path.exists():
                raise FileExistsError(f"{self.path} appeared while recording; not overwriting")
            if self.single_file:
                (self._bag / f"{self._bag.name}.mcap").rename(self.path)
            else:
                self._bag.rename(self.path)
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)

    def _write(self, topic: str, stamp_ns: int, msg) -> None:
        self._writer.write(self._conn[topic], stamp_ns, TYPESTORE.serialize_cdr(msg, self._topics[topic]))

    def image(self, stamp_ns: int, jpeg: bytes, frame: str = "camera_optical") -> None:
        msg = T["sensor_msgs/msg/CompressedImage"](header=_header(stamp_ns, frame), format="rgb8; jpeg compressed bgr8",
                                                   data=np.frombuffer(jpeg, dtype=np.uint8))
        self._write("/camera/image/compressed", stamp_ns, msg)

    def camera_info(self, stamp_ns: int, K: np.ndarray, width: int, height: int, frame: str = "camera_optical") -> None:
        p = np.zeros((3, 4))
        p[:, :3] = K
        roi = T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
        msg = T["sensor_msgs/msg/CameraInfo"](header=_header(stamp_ns, frame), height=height, width=width,
                                              distortion_model="plumb_bob", d=np.zeros(5), k=K.astype(float).ravel(),
                                              r=np.eye(3).ravel(), p=p.ravel(), binning_x=0, binning_y=0, roi=roi)
        self._write("/camera/camera_info", stamp_ns, msg)

    def imu(self, stamp_ns: int, orientation_xyzw, angular_velocity, linear_acceleration, frame: str = "imu_link") -> None:
        cov = np.zeros(9)
        msg = T["sensor_msgs/msg/Imu"](header=_header(stamp_ns, frame), orientation=_quat_xyzw(orientation_xyzw),
                                       orientation_covariance=cov, angular_velocity=_vec(angular_velocity),
                                       angular_velocity_covariance=cov, linear_acceleration=_vec(linear_acceleration),
                                       linear_acceleration_covariance=cov)
        self._write("/imu", stamp_ns, msg)

    def odometry(self, stamp_ns: int, x: float, y: float, yaw: float, vx: float, vy: float, omega: float) -> None:
        q = [0.0, 0.0, float(np.sin(yaw / 2)), float(np.cos(yaw / 2))]
        pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0),
                                           orientation=_quat_xyzw(q))
        twist = T["geometry_msgs/msg/Twist"](linear=_vec([vx, vy, 0]), angular=_vec([0, 0, omega]))
        msg = T["nav_msgs/msg/Odometry"](header=_header(stamp_ns, "odom"), child_frame_id="base_footprint",
                                         pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                                         twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))
        self._write("/odom", stamp_ns, msg)

    def joint_states(self, stamp_ns: int, names, position, velocity, effort) -> None:
        msg = T["sensor_msgs/msg/JointState"](header=_header(stamp_ns, "base_link"), name=list(names),
                                              position=np.asarray(position, float), velocity=np.asarray(velocity, float),
                                              effort=np.asarray(effort, float))
        self._write("/joint_states", stamp_ns, msg)

    def scan(self, stamp_ns: int, ranges: np.ndarray, angle_min: float, angle_increment: float, range_min: float,
             range_max: float, scan_time: float, frame: str = "laser") -> None:
        msg = T["sensor_msgs/msg/LaserScan"](header=_header(stamp_ns, frame), angle_min=float(angle_min),
                                             angle_max=float(angle_min + angle_increment * (len(ranges) - 1)),
                                             angle_increment=float(angle_increment), time_increment=0.0,
                                             scan_time=float(scan_time), range_min=float(range_min),
                                             range_max=float(range_max), ranges=np.asarray(ranges, np.float32),
                                             intensities=np.zeros(0, np.float32))
        self._write("/scan", stamp_ns, msg)

    def terrain(self, stamp_ns: int, name: str) -> None:
        self._write("/sim/terrain", stamp_ns, T["std_msgs/msg/String"](data=name))
