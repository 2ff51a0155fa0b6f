import json

import numpy as np
import pytest

from alignav.models.errors import WorldSpecError
from alignav.sim.terrains import LIBRARY, draw_tile, load_photo
from alignav.sim.worlds import builtin_worlds, load_world, parse_world

from .conftest import run_cli

THESIS_TERRAINS = {"cement", "red_bricks", "yellow_bricks", "pebble_pavement", "grass", "bush", "mulch", "marble_rocks"}


def test_library_has_the_thesis_terrains():
    assert THESIS_TERRAINS <= set(LIBRARY) and len(LIBRARY) >= 8


def test_builtin_worlds_load_and_collection_has_every_terrain():
    names = builtin_worlds()
    assert {"collection"} <= set(names) and len(names) >= 3
    for n in names:
        load_world(n)
    assert set(load_world("collection").terrains()) == set(LIBRARY)


def test_the_second_photo_set_changes_every_terrains_look_and_nothing_else():
    first, second = load_world("collection"), load_world("collection_photos2")
    assert repr(second.regions) == repr(first.regions) and second.preference == first.preference
    assert second.ground == first.ground
    mine, library = second.library(), first.library()
    for name in first.terrains():
        assert mine[name].feel == library[name].feel  # the same feel: only what the camera sees changes
        assert set(mine[name].appearance.photos).isdisjoint(library[name].appearance.photos), name
        assert any(load_photo(src) is not None for src in mine[name].appearance.photos), name  # a photo, not the fallback
    assert second.fingerprint() != first.fingerprint()  # its recordings are its own


def test_a_worlds_fingerprint_follows_its_layout_and_terrains_not_its_file(tmp_path):
    spec = {"name": "w", "size_m": [6, 4], "ground": "grass", "regions": [{"terrain": "cement", "rect": [0, 1, 6, 2]}],
            "start": {"center": [1, 1.5]}, "goal": {"center": [5, 1.5]}}
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "w.json").write_text(json.dumps(spec))
    (tmp_path / "w.json").write_text(json.dumps(spec))
    same = load_world(tmp_path / "a" / "w.json").fingerprint()
    assert load_world(tmp_path / "w.json").fingerprint() == same and len(same) == 12
    # Cached recordings are keyed by it: a moved region or another terrain must not reuse them.
    moved = parse_world({**spec, "regions": [{"terrain": "cement", "rect": [0, 1.5, 6, 2.5]}]}).fingerprint()
    other = parse_world({**spec, "regions": [{"terrain": "bush", "rect": [0, 1, 6, 2]}]}).fingerprint()
    night = parse_world({**spec, "lighting": "night"}).fingerprint()
    assert len({same, moved, other, night}) == 4


def test_cli_lists_worlds():
    r = run_cli("sim", "worlds")
    assert r.returncode == 0
    for n in builtin_worlds():
        assert n in r.stdout


def test_world_file_from_anywhere_works(tmp_path):
    spec = {"size_m": [6, 4], "ground": "grass", "regions": [{"terrain": "cement", "rect": [0, 1, 6, 2]}],
            "start": {"center": [1, 1.5]}, "goal": {"center": [5, 1.5]}, "lighting": "night"}
    path = tmp_path / "mine.json"
    path.write_text(json.dumps(spec))
    w = load_world(path)
    assert w.name == "mine" and w.lighting == "night"
    assert w.terrain_at(3, 1.5) == "cement" and w.terrain_at(3, 3.0) == "grass"
    r = run_cli("sim", "show", "--world", str(path), "--out", str(tmp_path / "map.png"))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "map.png").stat().st_size > 1000


def test_terrain_grid_rows_start_at_minimum_y():
    w = parse_world({"size_m": [4, 4], "ground": "grass", "regions": [{"terrain": "sand", "rect": [0, 0, 4, 1]}]})
    g = w.terrain_grid(0.5)
    assert w.terrains()[g[0, 0]] == "sand" and w.terrains()[g[-1, 0]] == "grass"


@pytest.mark.parametrize("spec, words", [
    ({"size_m": [5, 5], "regions": [{"terrain": "cement", "rect": [0, 0, 3, 3]},
                                    {"terrain": "grass", "rect": [2, 2, 5, 5]}]}, "overlaps"),
    ({"size_m": [5, 5], "regions": [{"terrain": "lava", "rect": [0, 0, 3, 3]}]}, "unknown terrain 'lava'"),
    ({"size_m": [5, 5], "regions": [{"terrain": "grass", "rect": [0, 0, 6, 3]}]}, "outside the world"),
    ({"size_m": [5, 5], "lighting": "dusk"}, "lighting"),
    ({"size_m": [5, 5], "colour": "red"}, "unknown keys"),
    ({"size_m": [5, 5], "shadows": [{"center": [2, 2], "darkness": 1.5}]}, "shadow 0 needs"),
    ({"size_m": [5, 5], "shadows": [{"radius_m": 1}]}, "shadow 0 must"),
])
def test_bad_world_files_get_one_clear_line(tmp_path, spec, words):
    with pytest.raises(WorldSpecError, match=words):
        parse_world(spec)
    if words not in ("overlaps", "unknown terrain 'lava'"):
        return  # the command line's one line, for a sample of the kinds (each run is a fresh interpreter)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(spec))
    r = run_cli("sim", "record", "--world", str(path), "--duration", "1", "--out", str(tmp_path / "x.mcap"))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and words.split()[0] in lines[0]
    assert not (tmp_path / "x.mcap").exists()


def test_touching_regions_are_not_overlaps():
    parse_world({"size_m": [5, 5], "regions": [{"terrain": "cement", "rect": [0, 0, 2.5, 5]},
                                               {"terrain": "grass", "rect": [2.5, 0, 5, 5]}]})


@pytest.mark.parametrize("photos", [True, False])
def test_no_two_tiles_of_a_terrain_are_alike(photos):
    rng = np.random.default_rng(0)
    for name in ("grass", "cement", "marble_rocks"):
        tiles = [draw_tile(LIBRARY[name], rng, 64, 0.5, photos=photos).astype(int) for _ in range(6)]
        for i in range(len(tiles)):
            for j in range(i + 1, len(tiles)):
                assert np.abs(tiles[i] - tiles[j]).mean() > 3.0


def _mean_colour(name, photos=True):
    rng = np.random.default_rng(0)
    return np.mean([draw_tile(LIBRARY[name], rng, 64, 0.5, photos=photos).reshape(-1, 3).mean(0) for _ in range(20)], 0)


def test_the_two_hard_cases_are_expressed():
    grass, bush, cement, pebble = (LIBRARY[n].feel for n in ("grass", "bush", "cement", "pebble_pavement"))
    # Grass and bush: alike to the eye, far apart to the wheels.
    assert np.linalg.norm(_mean_colour("grass") - _mean_colour("bush")) < 40
    assert bush.roughness_m > 3 * grass.roughness_m and bush.drag_n_per_mps > 3 * grass.drag_n_per_mps
    # Pebble pavement and cement: different to the eye, alike to the wheels.
    assert abs(pebble.friction - cement.friction) < 0.1 and pebble.roughness_m < 2 * cement.roughness_m
    assert pebble.drag_n_per_mps < 2 * cement.drag_n_per_mps


def test_a_fenced_world_walls_its_border_so_the_laser_sees_it():
    from alignav.sim.robot import HuskyRobot
    from alignav.sim.scene import Scene
    data = {"size_m": [6, 4], "ground": "grass", "goal": {"center": [5, 2]}}
    for fence, expect_walls in ((True, True), (False, False)):
        spec = parse_world({**data, "fence": fence})
        with Scene(spec, seed=0, renderer="tiny") as scene:
            ranges = HuskyRobot(scene, (3.0, 2.0), 0.0, np.random.default_rng(0)).scan()
        assert np.isfinite(ranges).all() == expect_walls
        if expect_walls:
            assert ranges.max() < np.hypot(3.1, 2.1) + 0.1 and ranges.min() > 1.8
    with pytest.raises(WorldSpecError, match="fence is true or false"):
        parse_world({**data, "fence": "yes"})


def test_tree_shadows_darken_the_ground_they_cover_and_change_no_feel():
    from alignav.sim.scene import draw_ground_texture, shadow_light
    base = {"size_m": [6, 4], "ground": "cement", "regions": [{"terrain": "grass", "rect": [3, 0, 6, 4]}]}
    plain = parse_world(base)
    shaded = parse_world(base | {"shadows": [{"center": [1.5, 2.0], "radius_m": 1.0, "darkness": 0.5}]})
    light = shadow_light(shaded, 32)
    assert light[64, 48] < 0.7 and light[10, 180] == 1.0  # under the canopy at (1.5, 2.0); full sun at (5.6, 0.3)
    a = draw_ground_texture(plain, np.random.default_rng(0), 32).astype(float)
    b = draw_ground_texture(shaded, np.random.default_rng(0), 32).astype(float)
    assert b[48:80, 32:64].mean() < 0.75 * a[48:80, 32:64].mean()  # darker where shaded
    assert np.array_equal(a[:, 150:], b[:, 150:])  # untouched outside it
    assert np.array_equal(plain.terrain_grid(0.1), shaded.terrain_grid(0.1))  # looks only: same terrain, same feel
    # Shadows are the world's, not the seed's: another seed's ground is shaded in the same places.
    c = draw_ground_texture(shaded, np.random.default_rng(1), 32).astype(float)
    d = draw_ground_texture(plain, np.random.default_rng(1), 32).astype(float)
    region = (slice(48, 80), slice(32, 64))
    assert abs(c[region].mean() / d[region].mean() - b[region].mean() / a[region].mean()) < 0.03
