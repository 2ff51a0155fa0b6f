"""Worlds with structure to see (VOILA): walls, pictures on obstacles, brightness, a world file's own terrains."""

import json

import cv2
import numpy as np
import pytest

from alignav.models.errors import WorldSpecError
from alignav.models.geometry import pose2d_matrix
from alignav.sim.demonstrate import voila_camera
from alignav.sim.worlds import load_world, parse_world

from .conftest import run_cli

CORRIDOR = {"size_m": [8, 4], "ground": "cement",
            "walls": [{"from": [0.5, 0.5], "to": [7.5, 0.5], "texture": "skimage:astronaut", "span_m": 1.0},
                      {"from": [0.5, 3.5], "to": [7.5, 3.5]},
                      {"from": [7.5, 0.5], "to": [7.5, 3.5], "texture": "skimage:coffee"}],
            "start": {"center": [1, 2]}}


def _photo(tmp_path, name="lawn.png", colour=(40, 160, 40)):
    rng = np.random.default_rng(0)
    img = np.clip(np.array(colour) + rng.normal(0, 30, (64, 64, 3)), 0, 255).astype(np.uint8)
    cv2.imwrite(str(tmp_path / name), img[:, :, ::-1])
    return tmp_path / name


def test_walls_are_seen_by_the_camera_and_the_laser_and_pictures_are_not_plain():
    from alignav.sim.robot import HuskyRobot
    from alignav.sim.scene import Scene
    spec = parse_world(CORRIDOR)
    with Scene(spec, seed=0, renderer="tiny") as scene:
        facing_wall = scene.render(voila_camera(), pose2d_matrix(6.5, 2.0, 0.0))  # 1 m from the coffee wall
        ranges = HuskyRobot(scene, (3.0, 2.0), 0.0, np.random.default_rng(0)).scan()
    sky = np.array([0.0, 0.0, 0.0])  # pybullet's background is its clear colour, flat: a wall is not flat
    upper = facing_wall[:40].reshape(-1, 3).astype(float)
    assert upper.std(axis=0).mean() > 15 and not np.allclose(upper.mean(0), sky)
    # Beams to the side hit the walls 1.5 m away (laser origin is the chassis centre).
    beams = len(ranges)
    left, right = ranges[3 * beams // 4], ranges[beams // 4]
    assert abs(left - 1.5) < 0.25 and abs(right - 1.5) < 0.25


def test_brightness_scales_what_the_camera_sees():
    from alignav.sim.scene import Scene
    means = {}
    for b in (1.0, 0.5):
        with Scene(parse_world({**CORRIDOR, "brightness": b}), seed=0, renderer="tiny") as scene:
            means[b] = scene.render(voila_camera(), pose2d_matrix(6.5, 2.0, 0.0)).mean()
    assert 0.4 < means[0.5] / means[1.0] < 0.6


def test_a_world_file_defines_its_own_terrain_from_a_photo_and_redefines_a_library_one(tmp_path):
    from alignav.sim.scene import Scene, draw_ground_texture
    _photo(tmp_path, "lawn.png", (40, 160, 40))
    _photo(tmp_path, "red.png", (200, 30, 30))
    world = {"size_m": [4, 4], "ground": "my_lawn", "regions": [{"terrain": "cement", "rect": [2, 0, 4, 4]}],
             "terrains": {"my_lawn": {"photos": ["file:lawn.png"], "feels_like": "grass"},
                          "cement": {"photos": ["file:red.png"]}},
             "preference": [["my_lawn"], ["cement"]]}
    (tmp_path / "site.yaml").write_text(json.dumps(world))
    spec = load_world(tmp_path / "site.yaml")
    lib = spec.library()
    assert lib["my_lawn"].feel == lib["grass"].feel and lib["cement"].feel.friction == 0.9  # inherited feel
    tex = draw_ground_texture(spec, np.random.default_rng(0), 16).astype(float)
    lawn, cement = tex[:, :32].reshape(-1, 3).mean(0), tex[:, 32:].reshape(-1, 3).mean(0)
    assert lawn[1] > lawn[0] + 60 and cement[0] > cement[1] + 80  # the user's photos, not the library's
    with Scene(spec, seed=0, renderer="tiny") as scene:
        assert scene.feel_at(1.0, 1.0) == lib["grass"].feel
    # Replacing a photo's content makes a new world for the recordings' cache, though no name changed.
    before = spec.fingerprint()
    _photo(tmp_path, "lawn.png", (40, 100, 160))
    assert load_world(tmp_path / "site.yaml").fingerprint() != before


@pytest.mark.parametrize("extra, words", [
    ({"walls": [{"from": [0, 0]}]}, "wall 0 must be a mapping with 'from' and 'to'"),
    ({"walls": [{"from": [1, 1], "to": [1, 1.01]}]}, "wall 0 is shorter than 5 cm"),
    ({"walls": [{"from": [1, 1], "to": [30, 1]}]}, "wall 0 'to'"),
    ({"walls": [{"from": [1, 1], "to": [3, 1], "texture": "photo.png"}]}, "wall 0 texture must be"),
    ({"walls": [{"from": [1, 1], "to": [3, 1], "texture": "file:missing.png"}]}, "no image file"),
    ({"walls": [{"from": [1, 1], "to": [3, 1], "height_m": -1}]}, "height_m must be in"),
    ({"walls": [{"from": [1, 1], "to": [3, 1], "colour": "red"}]}, "unknown keys"),
    ({"brightness": 5}, "brightness must be in"),
    ({"obstacles": [{"kind": "box", "center": [2, 2], "texture": "file:not_an_image.png"}]}, "not an image"),
    ({"terrains": {"lava": {"photos": ["skimage:coffee"]}}}, "needs a 'feel' or 'feels_like'"),
    ({"terrains": {"lava": {"feels_like": "sand"}}}, "needs 'photos'"),
    ({"terrains": {"lava": {"photos": ["skimage:coffee"], "feels_like": "magma"}}}, "feels_like names unknown"),
    ({"terrains": {"lava": {"photos": ["skimage:coffee"], "feel": {"friction": 0.5}}}}, "feel must give exactly"),
    ({"terrains": {"lava": {"photos": ["skimage:coffee"], "feel": {"friction": 9, "drag_n_per_mps": 1,
                                                                  "roughness_m": 0.01, "wavelength_m": 0.3}}}},
     "feel.friction must be in"),
    ({"terrains": ["lava"]}, "terrains must map"),
])
def test_bad_walls_textures_and_terrains_get_one_clear_line(tmp_path, extra, words):
    (tmp_path / "not_an_image.png").write_bytes(b"\x89PNG\r\n\x1a\n but nothing after")
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"size_m": [5, 5]} | extra))
    with pytest.raises(WorldSpecError, match=words):
        load_world(path)
    if "texture" in words or "image" in words or "feel" in words:  # the command line, for a sample of the kinds
        r = run_cli("sim", "show", "--world", str(path), "--out", str(tmp_path / "map.png"))
        assert r.returncode == 2
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error:")
        assert not (tmp_path / "map.png").exists()


def test_the_hallway_patrol_is_a_loop_of_corridors_with_pictures_and_a_route():
    spec = load_world("hallway_patrol")
    length = sum(np.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(spec.route[:-1], spec.route[1:]))
    assert 40 <= length <= 60
    assert len(spec.walls) >= 8 and sum(1 for o in spec.obstacles if o.texture) >= 20
    # Clockwise: the route's signed area is negative (every corner a right turn).
    xy = np.array(spec.route)
    assert 0.5 * np.sum(xy[:-1, 0] * xy[1:, 1] - xy[1:, 0] * xy[:-1, 1]) < 0


def test_the_road_tracks_are_their_generators_output_with_a_clear_road_down_the_middle():
    import yaml

    from alignav.sim.roads import HELD_OUT_TRACKS, TRAINING_TRACKS, road_track
    from alignav.sim.worlds import BUILTIN_DIR
    assert TRAINING_TRACKS == (1, 2) and HELD_OUT_TRACKS == tuple(range(3, 13))
    lengths, lights = [], []
    for t in (*TRAINING_TRACKS, *HELD_OUT_TRACKS):
        data = road_track(t)
        assert yaml.safe_load((BUILTIN_DIR / f"road_track_{t:02d}.yaml").read_text()) == data
        spec = load_world(f"road_track_{t:02d}")
        (x0, y), (x1, _) = spec.route
        lengths.append(x1 - x0)
        lights.append(spec.brightness)
        assert spec.terrain_at(x0 + 3, y) == "asphalt" and spec.library()["asphalt"].feel == spec.library()["cement"].feel
        cars = [o for o in spec.obstacles if o.texture]
        assert 2 <= len(cars) <= 5 and len({o.texture for o in cars}) == len(cars)
        for car in cars:  # parked at a curb, at least 0.5 m clear of the route down the middle
            assert abs(car.center[1] - y) - car.size[1] / 2 >= 0.5
    assert min(lengths) >= 15 and max(lengths) <= 40 and len(set(lights)) >= 10 and min(lights) < 0.8 < 1.1 < max(lights)
    with pytest.raises(ValueError, match="1 to 12"):
        road_track(13)
