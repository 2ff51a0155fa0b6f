"""VOILA's demonstrations: a walker's phone or the robot's camera along a route, written as a video that
carries frames only; and reading a user's own video, image folder or bag the same way."""

import json
import shutil

import cv2
import numpy as np
import pytest

from alignav.sim.demonstrate import Gait, demo_poses, route_path
from alignav.sim.worlds import parse_world
from alignav.store.demos import read_demo_frames, read_demo_path
from alignav.store.errors import BadInput

from .conftest import SHARED, run_cli

CORRIDOR = {"name": "corridor", "size_m": [10, 6], "ground": "cement",
            "walls": [{"from": [0.5, 1], "to": [9.5, 1], "texture": "skimage:astronaut", "span_m": 1.5},
                      {"from": [0.5, 5], "to": [9.5, 5], "texture": "skimage:coffee", "span_m": 1.5}],
            "route": [[1, 3], [5, 3], [5, 4], [8.5, 4]]}


def _distance_to_route(points, route):
    route = np.asarray(route, float)
    best = np.full(len(points), np.inf)
    for a, b in zip(route[:-1], route[1:]):
        t = np.clip(((points - a) @ (b - a)) / ((b - a) @ (b - a)), 0, 1)
        best = np.minimum(best, np.linalg.norm(points - (a + t[:, None] * (b - a)), axis=1))
    return best


def test_a_walker_walks_the_route_at_walking_speed_with_a_gait_and_the_robot_drives_it_level():
    spec = parse_world(CORRIDOR)
    length = float(np.sum(np.linalg.norm(np.diff(route_path(spec), axis=0), axis=1)))
    walker, robot = demo_poses(spec, "walker", seed=0), demo_poses(spec, "robot", seed=0)
    assert abs(len(walker) - length / Gait().speed_mps * 10) <= 2 and abs(len(robot) - length / 0.6 * 10) <= 2
    assert np.allclose(np.diff(walker[:, 0]), 0.1)
    # Bob: a sine of 3 cm amplitude (std 2.1 cm) once per step; the robot's camera does not bob or wander.
    assert 0.018 < walker[:, 3].std() < 0.024 and np.all(robot[:, 3] == 0) and np.all(robot[:, 5:] == 0)
    spectrum = np.abs(np.fft.rfft(walker[:, 3]))
    assert abs(np.fft.rfftfreq(len(walker), 0.1)[spectrum.argmax()] - Gait().step_hz) < 0.15
    assert 0.005 < np.degrees(walker[:, 5]).std() < 3.0  # pitch wanders by a degree or two
    # Both stay on the route, the walker's sway and the rounded corners within 0.35 m of it.
    assert _distance_to_route(walker[:, 1:3], spec.route).max() < 0.35
    assert _distance_to_route(robot[:, 1:3], spec.route).max() < 0.3
    with pytest.raises(ValueError, match="agent"):
        demo_poses(spec, "drone")
    assert not np.array_equal(demo_poses(spec, "walker", seed=1)[:, 3], walker[:, 3])


def test_sim_demonstrate_writes_a_video_of_frames_only_and_the_true_path_beside_it(tmp_path):
    world = tmp_path / "corridor.json"
    world.write_text(json.dumps(CORRIDOR))
    r = run_cli("sim", "demonstrate", "--world", str(world), "--agent", "walker", "--out", str(tmp_path / "demo.mp4"),
                "--renderer", "tiny", "--quiet")
    assert r.returncode == 0, r.stderr
    frames = read_demo_frames(tmp_path / "demo.mp4")
    poses = demo_poses(parse_world(CORRIDOR), "walker", seed=0)
    assert len(frames) == len(poses) and frames[0].shape == (240, 320, 3)
    assert np.mean([f.std() for f in frames]) > 20  # pictures, not a blank render
    path = read_demo_path(tmp_path / "demo.mp4")
    assert path.shape == (len(poses), 2) and np.allclose(path, poses[:, 1:3], atol=1e-3)
    meta = json.loads((tmp_path / "demo.path.json").read_text())
    assert meta["agent"] == "walker" and meta["world"] == "corridor"
    # A world with nowhere to walk is refused in one line, nothing written.
    no_route = tmp_path / "open.json"
    no_route.write_text(json.dumps({k: v for k, v in CORRIDOR.items() if k != "route"}))
    r = run_cli("sim", "demonstrate", "--world", str(no_route), "--out", str(tmp_path / "none.mp4"), "--quiet")
    assert r.returncode == 2 and r.stderr.strip().startswith("error:") and "route" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "none.mp4").exists()


def _video(path, n=12):
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10, (160, 120))
    rng = np.random.default_rng(0)
    for i in range(n):
        out.write(np.clip(rng.normal(100 + 5 * i, 30, (120, 160, 3)), 0, 255).astype(np.uint8))
    out.release()
    return path


def test_a_users_video_folder_or_bag_reads_as_frames_and_broken_media_gets_a_clear_error(tmp_path):
    frames = read_demo_frames(_video(tmp_path / "walk.mp4"))
    assert len(frames) == 12 and frames[0].shape == (120, 160, 3) and frames[0].dtype == np.uint8
    assert len(read_demo_frames(tmp_path / "walk.mp4", every=3)) == 4
    # A 4K frame is shrunk so its long side is 320 px: the matcher needs no more.
    big = tmp_path / "big"
    big.mkdir()
    for i in range(3):
        cv2.imwrite(str(big / f"{i:03d}.jpg"), np.full((2160, 3840, 3), 60 * i, np.uint8))
    shots = read_demo_frames(big)
    assert len(shots) == 3 and shots[0].shape == (180, 320, 3) and shots[2].mean() > shots[1].mean()
    # A real ROS 1 bag from a robot: its one image topic is found without naming it.
    bag = SHARED / "data" / "bags" / "camera_compressed_single.bag"
    if bag.exists():
        assert len(read_demo_frames(bag)) == 1
        with pytest.raises(BadInput, match="no image topic '/front/image'"):
            read_demo_frames(bag, topic="/front/image")
    # Broken media: each refused with the file's name.
    (tmp_path / "cut.mp4").write_bytes((tmp_path / "walk.mp4").read_bytes()[:600])
    (tmp_path / "notes.mp4").write_text("not a video")
    shutil.copytree(big, tmp_path / "bad")
    (tmp_path / "bad" / "001.jpg").write_bytes(b"\xff\xd8\xff\xe0 truncated")
    (tmp_path / "empty").mkdir()
    (tmp_path / "walk.txt").write_text("?")
    for source, words in ((tmp_path / "cut.mp4", "cut.mp4: the video has no frames|cut.mp4: not a video"),
                          (tmp_path / "notes.mp4", "notes.mp4: the video has no frames|notes.mp4: not a video"),
                          (tmp_path / "bad", "001.jpg: not an image that decodes"),
                          (tmp_path / "empty", "holds no PNG or JPEG"),
                          (tmp_path / "walk.txt", "a demonstration is a video"),
                          (tmp_path / "missing.mp4", "no such demonstration")):
        with pytest.raises(BadInput, match=words):
            read_demo_frames(source)
