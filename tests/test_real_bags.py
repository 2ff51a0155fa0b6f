"""The reader takes real ROS 1 bags recorded on real robots (../shared/data/bags, see its SOURCE.md)."""

import cv2
import numpy as np
import pytest

from alignav.models.errors import BagError
from alignav.models.profile import profile_from_dict
from alignav.store.bags import open_bag, read_streams, topic_summary

from .conftest import SHARED

BAGS = SHARED / "data" / "bags"
pytestmark = pytest.mark.skipif(not BAGS.exists(), reason="../shared/data/bags is not beside the repository")


def _messages(path, topic):
    with open_bag(path) as r:
        conns = [c for c in r.connections if c.topic == topic]
        return [(t, r.deserialize(raw, c.msgtype)) for c, t, raw in r.messages(connections=conns)]


def test_husky_bag_types_rates_and_stamps():
    path = BAGS / "husky_outdoor_imu_odom.bag"
    s = topic_summary(path)
    assert s["/imu/data"]["type"] == "sensor_msgs/msg/Imu"
    assert s["/husky_velocity_controller/odom"]["type"] == "nav_msgs/msg/Odometry"
    assert 29 < s["/imu/data"]["rate_hz"] < 31 and 9.5 < s["/husky_velocity_controller/odom"]["rate_hz"] < 10.5
    imu = _messages(path, "/imu/data")
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in imu])
    assert np.all(np.diff(stamps) >= 0) and 380 < stamps[-1] - stamps[0] < 410
    # The IMU was mounted tilted: gravity shows on its y axis.
    ay = np.mean([m.linear_acceleration.y for _, m in imu])
    assert abs(abs(ay) - 9.8) < 0.5


def test_husky_bag_odometry_through_a_profile():
    profile = profile_from_dict({
        "name": "husky-real", "topics": {"image": "/none", "odometry": "/husky_velocity_controller/odom",
                                         "imu": "/imu/data"},
        "camera": {"width": 640, "height": 480, "K": np.eye(3).tolist(), "xyz_m": [0.3, 0, 0.6], "rpy_deg": [0, 30, 0]},
        "ipt": {"channels": [{"source": "imu", "field": "angular_velocity.z", "rate_hz": 30}]}})
    # No camera on this bag: the builder's reader says exactly what is missing.
    with pytest.raises(BagError, match="missing topic.*/none"):
        read_streams(BAGS / "husky_outdoor_imu_odom.bag", profile)
    odom = _messages(BAGS / "husky_outdoor_imu_odom.bag", "/husky_velocity_controller/odom")
    xy = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for _, m in odom])
    t = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in odom])
    speed = np.linalg.norm(np.diff(xy, axis=0), axis=1).sum() / (t[-1] - t[0])
    assert np.all(np.isfinite(xy)) and 0.1 < speed < 1.2  # a Husky tops out at 1.0 m/s


def test_real_compressed_image_and_intrinsics():
    path = BAGS / "camera_compressed_single.bag"
    (_, img_msg), = _messages(path, "/raspicam_node/image/compressed")
    infos = _messages(path, "/raspicam_node/camera_info")
    assert len(infos) == 15
    img = cv2.imdecode(np.asarray(img_msg.data, dtype=np.uint8), cv2.IMREAD_COLOR)
    info = infos[0][1]
    assert img is not None and img.shape[:2] == (info.height, info.width)
    K = np.asarray(info.K).reshape(3, 3)
    assert K[0, 0] > 100 and K[1, 1] > 100 and 0 < K[0, 2] < info.width and 0 < K[1, 2] < info.height
    assert img_msg.format.lower() in ("jpg", "jpeg") and bytes(img_msg.data[:2]) == b"\xff\xd8"  # JPEG SOI marker


def test_a_bag_under_another_name_is_read_by_its_contents(tmp_path):
    """rosbags picks its reader by the suffix; open_bag goes by the file's first bytes (an upload, a renamed file)."""
    src = BAGS / "camera_compressed_single.bag"
    (tmp_path / "recording").write_bytes(src.read_bytes())
    assert topic_summary(tmp_path / "recording") == topic_summary(src)
