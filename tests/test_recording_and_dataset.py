"""A simulated recording is a real ROS 2 bag, and the dataset built from it is what STERLING needs."""

import csv
import hashlib
import json

import numpy as np
import pytest

from alignav.models.patches import view_agreement_ratio
from alignav.sim.record import record
from alignav.sim.robot import husky_camera
from alignav.sim.worlds import parse_world
from alignav.store.bags import open_bag, topic_summary
from alignav.store.datasets import open_dataset
from alignav.store.profiles import load_profile

from .conftest import run_cli

EXPECTED_TYPES = {
    "/camera/image/compressed": "sensor_msgs/msg/CompressedImage",
    "/camera/camera_info": "sensor_msgs/msg/CameraInfo",
    "/imu": "sensor_msgs/msg/Imu",
    "/odom": "nav_msgs/msg/Odometry",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/scan": "sensor_msgs/msg/LaserScan",
    "/sim/terrain": "std_msgs/msg/String",
}


def test_bag_round_trips_with_types_and_rates(short_bag):
    summary = topic_summary(short_bag)
    assert {t: e["type"] for t, e in summary.items()} == EXPECTED_TYPES
    assert summary["/camera/image/compressed"]["rate_hz"] >= 10 * 0.99
    assert summary["/imu"]["rate_hz"] >= 190
    assert summary["/odom"]["rate_hz"] >= 25 and summary["/joint_states"]["rate_hz"] >= 25
    assert summary["/imu"]["count"] == 16 * 200
    r = run_cli("bag", "info", str(short_bag))
    assert r.returncode == 0 and "/imu" in r.stdout


def test_a_recording_named_mcap_is_one_self_contained_mcap_file(short_bag, short_dataset, tmp_path):
    """``--out short.mcap`` is one MCAP file that the MCAP project's own reader opens as Foxglove does: the ROS 2
    message definitions in its schemas (ros2msg, decodable without ROS), CDR channels, chunk indexes and a summary
    whose statistics match the messages. The dataset build and ``bag info`` take the file directly."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    assert short_bag.is_file() and list(short_bag.parent.iterdir()) == [short_bag]  # no scratch left beside it
    data = short_bag.read_bytes()
    assert data[:8] == data[-8:] == b"\x89MCAP0\r\n"
    with open(short_bag, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes and summary.statistics is not None
        topics = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
        assert {t: sc.name for t, sc in topics.items()} == EXPECTED_TYPES
        assert {sc.encoding for sc in topics.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        # Nested types are defined in the schema too (a reader without ROS needs them).
        assert "MSG: geometry_msgs/Pose" in topics["/odom"].data.decode()
        counts = {c.topic: summary.statistics.channel_message_counts[c.id] for c in summary.channels.values()}
        assert counts == {t: e["count"] for t, e in topic_summary(short_bag).items()}
        odom = [(m.log_time, d.pose.pose.position.x, d.header.frame_id)
                for _, _, m, d in reader.iter_decoded_messages(topics=["/odom"])]
        terrain = {d.data for _, _, _, d in reader.iter_decoded_messages(topics=["/sim/terrain"])}
    with open_bag(short_bag) as r:
        conns = [c for c in r.connections if c.topic == "/odom"]
        ours = [(t, m.pose.pose.position.x, m.header.frame_id)
                for t, m in ((t, r.deserialize(raw, c.msgtype)) for c, t, raw in r.messages(connections=conns))]
    assert odom == ours and len(odom) == 16 * 50
    m = json.loads((short_dataset / "manifest.json").read_text())
    assert [b["name"] for b in m["bags"]] == ["short.mcap"] and set(m["tags"]) <= terrain
    # The file under another name (as an upload arrives) reads the same: open_bag goes by its first bytes.
    (tmp_path / "upload").write_bytes(data)
    assert topic_summary(tmp_path / "upload") == topic_summary(short_bag)


def test_a_recording_named_otherwise_is_a_rosbag2_directory_and_a_failed_one_leaves_nothing(tmp_path):
    from alignav.sim.bagwriter import BagWriter
    world = parse_world({"size_m": [8, 6], "ground": "grass", "start": {"center": [2, 3]}})
    record(world, 0.5, 1, tmp_path / "run", renderer="tiny", progress=False)
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == ["metadata.yaml", "run.mcap"]
    assert "- run.mcap" in (tmp_path / "run" / "metadata.yaml").read_text()
    assert topic_summary(tmp_path / "run")["/imu"]["count"] == 100
    for name in ("broken.mcap", "broken"):
        with pytest.raises(RuntimeError, match="the robot fell over"):
            with BagWriter(tmp_path / name) as bag:
                bag.terrain(1, "grass")
                raise RuntimeError("the robot fell over")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    (tmp_path / "run.mcap").write_bytes(b"mine")
    with pytest.raises(FileExistsError):
        BagWriter(tmp_path / "run.mcap")
    assert (tmp_path / "run.mcap").read_bytes() == b"mine"


@pytest.mark.slow  # two recordings
def test_same_seed_same_bag(tmp_path):
    world = parse_world({"size_m": [8, 6], "ground": "grass", "regions": [{"terrain": "cement", "rect": [0, 2, 8, 4]}],
                         "start": {"center": [2, 3]}})

    def digest(path):
        """Hash of every message (topic, time stamp, serialised bytes), in bag order."""
        h = hashlib.sha256()
        with open_bag(path) as reader:
            for conn, t, raw in reader.messages():
                h.update(conn.topic.encode())
                h.update(t.to_bytes(8, "little"))
                h.update(bytes(raw))
        return h.hexdigest()

    a = record(world, 2.0, 7, tmp_path / "a.mcap", renderer="tiny", progress=False)
    record(world, 2.0, 7, tmp_path / "b.mcap", renderer="tiny", progress=False)
    record(world, 2.0, 8, tmp_path / "c.mcap", renderer="tiny", progress=False)
    assert a.counts["camera"] == 20
    assert digest(tmp_path / "a.mcap") == digest(tmp_path / "b.mcap")
    assert digest(tmp_path / "a.mcap") != digest(tmp_path / "c.mcap")


def test_the_benchmarks_record_again_when_the_world_changes_and_reuse_otherwise(tmp_path):
    from alignav.bench.representation import recordings
    world = {"name": "w", "size_m": [8, 6], "ground": "grass", "regions": [{"terrain": "cement", "rect": [0, 2, 8, 4]}],
             "start": {"center": [2, 3]}}
    path = tmp_path / "w.json"
    path.write_text(json.dumps(world))
    (first,) = recordings(str(path), [1], 1.0, tmp_path / "cache")
    made = first.stat().st_mtime_ns
    assert recordings(str(path), [1], 1.0, tmp_path / "cache") == [first] and first.stat().st_mtime_ns == made
    # The same name with a region moved must not reuse the old bag (the benchmarks once did).
    path.write_text(json.dumps({**world, "regions": [{"terrain": "cement", "rect": [0, 1, 8, 3]}]}))
    (second,) = recordings(str(path), [1], 1.0, tmp_path / "cache")
    assert second != first and second.exists() and first.exists()


@pytest.mark.parametrize("product, entry", [
    ("recorder", "alignav.sim.record"),
    ("training", "alignav.store.datasets, alignav.workers.training, alignav.models.sterling, alignav.models.patern"),
])
def test_the_cache_keys_cover_exactly_the_code_that_records_and_trains(product, entry):
    # A cached bag or dataset is reused while its key is unchanged, so its key must cover every module of
    # ours that makes it (a recorder key once missed the camera model) and may leave out only modules it
    # never imports (the planner, the closed loop). A fresh interpreter lists what the entry points import.
    import subprocess
    import sys
    from pathlib import Path

    import alignav.bench.representation as br
    sources, excluded = {"recorder": (br.RECORDER_SOURCES, br.NOT_RECORDER),
                         "training": (br.TRAINING_SOURCES, br.NOT_TRAINING)}[product]
    root = Path(br.__file__).resolve().parent.parent
    code = (f"import sys, pathlib\nimport {entry}\nroot = pathlib.Path({str(root)!r})\n"
            "for m in list(sys.modules.values()):\n"
            "    f = getattr(m, '__file__', None)\n"
            "    if f and pathlib.Path(f).is_absolute() and pathlib.Path(f).resolve().is_relative_to(root):\n"
            "        print(pathlib.Path(f).resolve().relative_to(root).as_posix())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=root)
    ours = {f for f in out.stdout.split() if f.split("/")[0] in ("sim", "models", "store", "workers")}
    assert ours, out.stderr
    covered = {f for f in ours if any(f == s or f.startswith(s + "/") for s in sources)}
    assert covered == ours, f"imported but not in the {product} key: {sorted(ours - covered)}"
    assert not ours & set(excluded), f"left out of the {product} key but imported: {sorted(ours & set(excluded))}"


def test_builtin_profile_matches_the_simulated_camera():
    cam = load_profile("husky-sim").camera()
    sim = husky_camera()
    np.testing.assert_allclose(cam.K, sim.K)
    np.testing.assert_allclose(cam.base_from_optical, sim.base_from_optical, atol=1e-12)
    assert (cam.width, cam.height) == (sim.width, sim.height)


def test_dataset_layout_is_the_contract(short_dataset):
    files = {p.name for p in short_dataset.iterdir()}
    assert files == {"manifest.json", "views.npy", "view_offsets.npy", "ipt.npy", "samples.csv"}
    m = json.loads((short_dataset / "manifest.json").read_text())
    ds = open_dataset(short_dataset)
    n = len(ds)
    assert n == m["counts"]["samples"] > 50
    assert ds.views.dtype == np.uint8 and ds.views.shape[1:] == (64, 64, 3)
    assert ds.offsets.dtype == np.int64 and ds.offsets.shape == (n + 1,) and np.all(np.diff(ds.offsets) >= 2)
    assert np.all(np.diff(ds.offsets) <= 20)
    assert ds.ipt.dtype == np.float32 and ds.ipt.shape == (n, 7, 201)
    assert np.all(np.isfinite(ds.ipt)) and ds.ipt.min() >= 0 and ds.ipt.max() <= 1
    assert m["ipt"]["channels"][0] == "imu.wx" and len(m["ipt"]["freqs_hz"]) == 201
    assert np.array(m["ipt"]["min"]).shape == (7, 201)
    with open(short_dataset / "samples.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["index", "bag", "stamp", "x", "y", "yaw", "tag"] and len(rows) == n + 1
    assert set(m["tags"]) <= {"cement", "pebble_pavement", "red_bricks", "yellow_bricks", "grass", "bush", "mulch",
                              "marble_rocks", "dirt", "sand"} and len(m["tags"]) >= 3


def test_two_views_of_a_spot_agree_far_better_than_views_of_different_spots(short_dataset):
    ds = open_dataset(short_dataset)
    rng = np.random.default_rng(0)
    ratios = []
    for i in range(len(ds)):
        v = ds.sample_views(i)
        j = (i + len(ds) // 2) % len(ds)
        a, b = rng.choice(len(v), 2, replace=False)
        ratios.append(view_agreement_ratio(v[a], v[b], ds.sample_views(j)[0]))
    assert np.nanmedian(ratios) <= 0.6


def test_failed_build_leaves_nothing(tmp_path, short_bag):
    bad_profile = tmp_path / "p.yaml"
    import yaml
    data = load_profile("husky-sim").to_dict()
    data["topics"]["imu"] = "/no_such_imu"
    bad_profile.write_text(yaml.safe_dump(data))
    out = tmp_path / "ds"
    r = run_cli("dataset", "build", str(short_bag), "--profile", str(bad_profile), "--out", str(out), "--quiet")
    assert r.returncode == 2 and "missing topic" in r.stderr and "/no_such_imu" in r.stderr
    assert list(tmp_path.iterdir()) == [bad_profile]


def test_dataset_refuses_to_overwrite(short_bag, short_dataset):
    r = run_cli("dataset", "build", str(short_bag), "--profile", "husky-sim", "--out", str(short_dataset), "--quiet")
    assert r.returncode == 2 and "exists" in r.stderr


@pytest.mark.parametrize("renderer", ["tiny"])
def test_night_lighting_is_darker(tmp_path, renderer):
    from alignav.sim.robot import HuskyRobot
    from alignav.sim.scene import Scene
    means = {}
    for lighting in ("day", "night"):
        w = parse_world({"size_m": [6, 6], "ground": "cement", "lighting": lighting})
        with Scene(w, seed=0, renderer=renderer) as s:
            img = HuskyRobot(s, (2, 3), 0.0, np.random.default_rng(0)).render()
            means[lighting] = img[240:].mean()
    assert means["night"] < 0.5 * means["day"]


@pytest.mark.slow  # a drive on rocks
def test_odometry_keeps_its_heading_on_rocks_that_tilt_the_chassis():
    """On marble rocks the chassis pitches and rolls by several degrees; odometry's heading must not pay
    for it. Integrating the chassis-frame gyro z rate (the flat-ground model) turned the heading by 1 to
    1.5 degrees in these 10 s and put the estimate 0.17 m off; a real fused estimator integrates the
    3-D attitude, so only the gyro noise remains."""
    from alignav.models.geometry import wrap_angle
    from alignav.sim.robot import HuskyRobot
    from alignav.sim.scene import Scene
    world = parse_world({"size_m": [24, 24], "ground": "marble_rocks", "goal": {"center": [22, 12]}})
    with Scene(world, seed=0, renderer="tiny", photos=False) as scene:
        robot = HuskyRobot(scene, (2.0, 12.0), 0.0, np.random.default_rng(0))
        for omega in (0.1, 0.0):
            robot.command(0.9, omega)
            tilt = 0.0
            for _ in range(int(5.0 / robot.dt)):
                robot.step()
                r = robot.world_from_chassis()[:3, :3]
                tilt = max(tilt, float(np.degrees(np.arccos(np.clip(r[2, 2], -1, 1)))))
            assert tilt > 5.0  # the rocks do tilt it
        x, y, yaw = robot.true_pose()
        ox, oy, oyaw = robot.odom_pose
    assert abs(np.degrees(wrap_angle(yaw - oyaw))) < 0.3
    assert np.hypot(x - ox, y - oy) < 0.05  # 1 % scale error over about 9 m
