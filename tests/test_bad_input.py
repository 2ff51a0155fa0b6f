"""Bad input gets one clear line and a non-zero exit, and leaves nothing behind."""

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import StoragePlugin, Writer

from alignav.sim.bagwriter import TYPESTORE
from alignav.store.datasets import open_dataset
from alignav.store.profiles import load_profile

from .conftest import SHARED, run_cli


def _one_error_line(r, *words):
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), r.stderr
    for w in words:
        assert w in lines[0], lines[0]


def test_truncated_ros1_bag(tmp_path):
    src = SHARED / "data" / "bags" / "husky_outdoor_imu_odom.bag"
    if not src.exists():
        pytest.skip("shared bags missing")
    cut = tmp_path / "cut.bag"
    cut.write_bytes(src.read_bytes()[: src.stat().st_size * 6 // 10])
    _one_error_line(run_cli("bag", "info", str(cut)), "cut.bag")
    _one_error_line(run_cli("dataset", "build", str(cut), "--profile", "husky-sim", "--out", str(tmp_path / "ds")),
                    "cut.bag")
    assert not (tmp_path / "ds").exists()


def test_corrupt_bag(tmp_path):
    junk = tmp_path / "junk.bag"
    junk.write_bytes(np.random.default_rng(0).bytes(50_000))
    _one_error_line(run_cli("dataset", "build", str(junk), "--profile", "husky-sim", "--out", str(tmp_path / "ds")),
                    "junk.bag", "not a readable")


def _copy_as_rosbag2_directory(src, out, topic=None, edit=None):
    """``src``'s messages written again as a rosbag2 directory at ``out``; ``edit(msg)`` may change a message on
    ``topic`` in place and return True to have it re-serialised."""
    from alignav.store.bags import open_bag
    writer = Writer(out, version=8, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    conns = {}
    with open_bag(src) as reader:
        for c in reader.connections:
            conns[c.topic] = writer.add_connection(c.topic, c.msgtype, typestore=TYPESTORE)
        for c, t, raw in reader.messages():
            if edit is not None and c.topic == topic:
                msg = reader.deserialize(raw, c.msgtype)
                if edit(msg):
                    raw = TYPESTORE.serialize_cdr(msg, c.msgtype)
            writer.write(conns[c.topic], t, raw)
    writer.close()


def test_truncated_mcap_file(tmp_path, short_bag):
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(short_bag.read_bytes()[: short_bag.stat().st_size // 2])
    _one_error_line(run_cli("bag", "info", str(cut)), "cut.mcap", "truncated")
    _one_error_line(run_cli("dataset", "build", str(cut), "--profile", "husky-sim", "--out", str(tmp_path / "ds")),
                    "cut.mcap", "truncated")
    assert not (tmp_path / "ds").exists()
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x89MCAP0\r\n" + np.random.default_rng(0).bytes(5_000) + b"\x89MCAP0\r\n")
    _one_error_line(run_cli("bag", "info", str(junk)), "junk.mcap", "not a readable")


def test_truncated_mcap_in_a_rosbag2_directory(tmp_path, short_bag):
    cut = tmp_path / "cut"
    _copy_as_rosbag2_directory(short_bag, cut)
    storage = cut / "cut.mcap"
    storage.write_bytes(storage.read_bytes()[: storage.stat().st_size // 2])
    _one_error_line(run_cli("dataset", "build", str(cut), "--profile", "husky-sim", "--out", str(tmp_path / "ds")),
                    "cut")
    assert not (tmp_path / "ds").exists()


def test_bag_missing_a_topic_the_profile_needs(tmp_path):
    src = SHARED / "data" / "bags" / "husky_outdoor_imu_odom.bag"
    if not src.exists():
        pytest.skip("shared bags missing")
    _one_error_line(run_cli("dataset", "build", str(src), "--profile", "husky-sim", "--out", str(tmp_path / "ds")),
                    "missing topic", "/camera/image/compressed")


def test_profile_whose_camera_never_sees_the_ground(tmp_path, short_bag):
    data = load_profile("husky-sim").to_dict()
    data["camera"]["rpy_deg"] = [0.0, -30.0, 0.0]  # pitched up at the sky
    p = tmp_path / "skyward.yaml"
    p.write_text(yaml.safe_dump(data))
    _one_error_line(run_cli("dataset", "build", str(short_bag), "--profile", str(p), "--out", str(tmp_path / "ds")),
                    "never sees the ground")


def test_unknown_profile_and_world_names(tmp_path):
    _one_error_line(run_cli("dataset", "build", "x.bag", "--profile", "no-such-robot", "--out", str(tmp_path / "d")),
                    "no-such-robot")
    _one_error_line(run_cli("sim", "record", "--world", "atlantis", "--duration", "1", "--out", str(tmp_path / "b")),
                    "atlantis")


def test_nan_odometry_is_dropped_and_counted(tmp_path, short_bag):
    """A bag whose odometry has NaN poses still builds: those messages are dropped, and the manifest says how many."""
    out = tmp_path / "nan"  # a rosbag2 directory: the dataset build reads those as well as .mcap files
    odom_seen = 0

    def nan_every_tenth_pose(msg):
        nonlocal odom_seen
        odom_seen += 1
        if odom_seen % 10:
            return False
        msg.pose.pose.position.x = float("nan")
        return True

    _copy_as_rosbag2_directory(short_bag, out, "/odom", nan_every_tenth_pose)
    r = run_cli("dataset", "build", str(out), "--profile", "husky-sim", "--out", str(tmp_path / "ds"), "--quiet")
    assert r.returncode == 0, r.stderr
    ds = open_dataset(tmp_path / "ds")
    assert ds.manifest["bags"][0]["odom_nonfinite"] == odom_seen // 10
    assert len(ds) > 30 and np.all(np.isfinite([[float(s["x"]), float(s["y"])] for s in ds.samples]))
