"""Generated navigation worlds (``alignav sim generate``): valid, reproducible, and tests of alignment."""

import numpy as np
import pytest
import yaml

from alignav.bench.navigation import reference_path, terrain_ranks
from alignav.sim.generate import generate_world, straight_line_off_path
from alignav.sim.worlds import load_world, parse_world

from .conftest import run_cli

TERRAINS = load_world("collection").terrains()
SEEDS = range(40)


@pytest.fixture(scope="module")
def worlds():
    return {s: generate_world(s, TERRAINS) for s in SEEDS}


def test_the_same_seed_gives_the_same_world_and_seeds_differ(worlds):
    assert generate_world(5, TERRAINS) == worlds[5]
    assert len({yaml.safe_dump(w) for w in worlds.values()}) == len(worlds)


def test_generated_worlds_keep_the_issues_ranges(worlds):
    widths, corners, orders = set(), set(), set()
    for s, w in worlds.items():
        spec = parse_world(w, source=f"seed {s}")  # valid: no overlaps, known terrains, inside the field
        assert spec.fence and 2 <= len(spec.terrains()) <= 4
        path_terrain = spec.preference[0][0]
        assert spec.terrain_at(*spec.start.center) == path_terrain == spec.terrain_at(*spec.goal.center)
        assert sorted(t for g in spec.preference for t in g) == sorted(spec.terrains())  # every terrain ranked
        assert straight_line_off_path(w) >= 0.15  # the straight line leaves the path: a test of alignment
        for o in spec.obstacles:  # boxes beside the path, never on it, clear of the start and the goal
            assert spec.terrain_at(*o.center) != path_terrain
            for end in (spec.start.center, spec.goal.center):
                assert np.hypot(o.center[0] - end[0], o.center[1] - end[1]) > 2.0
        route = np.array(spec.route)
        assert (np.diff(route, axis=0) == 0).any(axis=1).all()  # right-angle corners only
        rects = [r["rect"] for r in w["regions"] if r["terrain"] == path_terrain]
        # Runs alternate horizontal, vertical, ...: the width is across each run.
        across = {round(r[3] - r[1] if i % 2 == 0 else r[2] - r[0], 1) for i, r in enumerate(rects)}
        assert len(across) == 1
        widths |= across
        corners.add(len(route) - 2)
        orders.add(tuple(t for g in spec.preference for t in g))
    assert min(widths) >= 1.5 and max(widths) <= 3.0 and len(widths) >= 5
    assert corners >= {2, 4}  # steps and S-bends both occur
    # Orders opposite to the collection world's occur: some world prefers a terrain the collection ranks worse.
    general = load_world("collection").preference_rank()
    assert any(general[o[0]] > general[o[1]] for o in orders)


def test_the_reference_path_keeps_to_the_preferred_path(worlds):
    for s in (0, 1, 2, 3):
        spec = parse_world(worlds[s])
        ranks = terrain_ranks(spec)
        ref = reference_path(spec, spec.start.center)
        on_path = np.mean([ranks[spec.terrain_at(x, y)] == 0 for x, y in ref])
        assert on_path > 0.97, s


def test_cli_writes_a_world_file_that_loads(tmp_path):
    out = tmp_path / "w.yaml"
    r = run_cli("sim", "generate", "--seed", "3", "--out", str(out))
    assert r.returncode == 0, r.stderr
    spec = load_world(out)
    assert spec.name == "generated_3" and spec.fingerprint() == parse_world(generate_world(3, TERRAINS)).fingerprint()
    bad = run_cli("sim", "generate", "--seed", "3", "--out", str(tmp_path / "b.yaml"), "--terrains", "cement", "tarmac")
    assert bad.returncode == 2 and "unknown terrain 'tarmac'" in bad.stderr and not (tmp_path / "b.yaml").exists()
