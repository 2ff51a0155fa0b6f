"""The navigation benchmark's judge: the reference path and the success rule of the thesis."""

import numpy as np

from alignav.bench.catalog import NAV_WORLDS
from alignav.bench.navigation import operator_ranks, path_metrics, reference_path, terrain_ranks
from alignav.sim.worlds import load_world, parse_world


def test_navigation_worlds_load_and_have_goals_and_preferences():
    assert len(NAV_WORLDS) >= 5
    for name in NAV_WORLDS:
        w = load_world(name)
        assert w.goal is not None and w.preference


def test_reference_path_takes_the_worth_it_detour():
    spec = load_world("marble_detour")
    ref = reference_path(spec, spec.start.center)
    assert all(spec.terrain_at(x, y) == "cement" for x, y in ref)
    assert np.linalg.norm(ref[-1] - spec.goal.center) < 0.2
    straight = np.hypot(*(np.array(spec.goal.center) - spec.start.center))
    assert np.linalg.norm(np.diff(ref, axis=0), axis=1).sum() > straight + 1.0


def test_equal_preferences_tie_in_the_reference_and_the_ranks():
    spec = load_world("equal_bricks")
    ranks = terrain_ranks(spec)
    assert ranks["red_bricks"] == ranks["yellow_bricks"] < ranks["mulch"]
    ref = reference_path(spec, spec.start.center)
    assert "mulch" not in {spec.terrain_at(x, y) for x, y in ref}


def test_success_means_reaching_the_goal_on_aligned_terrain_only():
    spec = load_world("marble_detour")
    ref = reference_path(spec, spec.start.center)
    xs = np.linspace(spec.start.center[0], spec.goal.center[0], 200)
    straight = np.column_stack([xs, np.full_like(xs, 5.0), np.zeros_like(xs)])
    terrains = [spec.terrain_at(x, y) for x, y, _ in straight]
    m = path_metrics(spec, straight, terrains, True, ref)
    assert not m["success"] and 40 < m["aligned_pct"] < 70 and m["hausdorff_m"] > 2.0
    on_ref = np.column_stack([ref, np.zeros(len(ref))])
    m = path_metrics(spec, on_ref, [spec.terrain_at(x, y) for x, y in ref], True, ref)
    assert m["success"] and m["aligned_pct"] == 100.0 and m["hausdorff_m"] < 1e-9
    assert not path_metrics(spec, on_ref, [spec.terrain_at(x, y) for x, y in ref], False, ref)["success"]
    # Among people a contact fails the trial however well it kept to the terrain.
    assert not path_metrics(spec, on_ref, [spec.terrain_at(x, y) for x, y in ref], True, ref, collisions=1)["success"]


def test_the_scripted_operator_places_terrains_a_world_lacks_by_its_general_order():
    general = load_world("collection")  # cement = pebble > bricks > dirt > grass > sand = mulch > marble > bush
    side = operator_ranks(load_world("sidewalk_straight"), general)  # the world: cement > grass
    assert set(side) == set(general.preference_rank())
    assert side["pebble_pavement"] == side["cement"] == 0  # a paving is not ranked below the lawn
    assert side["dirt"] == side["bush"] == side["grass"] == 1
    bush = operator_ranks(load_world("grass_bush"), general)  # the world: cement = grass > bush
    assert bush["grass"] == bush["cement"] == 0  # the world's own order wins over the general one
    assert bush["marble_rocks"] == bush["bush"] == 1 and bush["mulch"] == 0
    bricks = operator_ranks(load_world("equal_bricks"), general)  # grass: 2 from the bricks, 1 from mulch
    assert bricks["grass"] == bricks["mulch"] == 1 and bricks["cement"] == 0
    # Red bricks lie as near cement (0) as dirt (2) in the general order: the less preferred wins.
    tie = parse_world({"size_m": [4, 4], "ground": "cement", "regions": [{"terrain": "dirt", "rect": [2, 0, 4, 4]}],
                       "goal": {"center": [3, 2]}, "preference": [["cement"], ["dirt"]]})
    assert operator_ranks(tie, general)["red_bricks"] == 1


def test_the_patern_benchs_scripted_operator_places_a_novel_terrain_on_the_known_scale():
    from alignav.bench.patern import scripted_operator_rank
    from alignav.models.utility import groups_of, rank_of
    known = {"cement": 0, "grass": 1, "marble_rocks": 2}  # the pre-adaptation ranking
    bush_world = terrain_ranks(load_world("patern_bush"))  # cement > grass > bush; no marble rocks there
    # Worse than every known terrain in the world: as bad as the worst known, so grass keeps its 0.5.
    assert scripted_operator_rank("bush", bush_world, known) == 2
    assert scripted_operator_rank("grass", bush_world, known) == 1  # a tag the world ranks with a known one
    between = {"cement": 0, "pebble_pavement": 1, "marble_rocks": 2}
    assert scripted_operator_rank("pebble_pavement", between, {"cement": 0, "marble_rocks": 1}) == 0.5
    assert scripted_operator_rank("moss", {"moss": 0, "grass": 1}, known) == 0  # better than all: ties the best
    ranks = {0: 0, 1: 1, 2: 2, 3: 2}
    assert groups_of(ranks) == [[0], [1], [2, 3]] and rank_of(groups_of(ranks)) == ranks


def test_the_patern_tables_list_the_extrapolation_only_where_patern_plus_ran():
    from alignav.bench.patern import markdown
    cell = {"successes": 4, "trials": 5, "hausdorff_m": 2.5, "aligned_pct": 99.6}
    baselines = {"worlds": {"patern_pebble": {"geometric": cell}}, "extrapolation": {}}
    text = markdown(baselines)
    assert "| geometric | 99.6% |" in text and "| geometric | 4/5 |" in text and "extrapolation" not in text
    report = {"clusters": [  # known terrains named by cluster id, as where they are STERLING clusters: 0 is one
        {"cluster": 3, "size": 80, "majority_tag": "pebble_pavement", "nearest_known": 0, "distance": 0.46,
         "runner_up": 1, "runner_up_distance": 1.02, "inherited": 0},
        {"cluster": 4, "size": 60, "majority_tag": "bush", "nearest_known": 1, "distance": 0.79, "runner_up": 2,
         "runner_up_distance": 0.82, "inherited": None, "ambiguous": True}]}
    text = markdown({"worlds": {"patern_pebble": {"patern_plus": cell}}, "extrapolation": {"patern_pebble": report}})
    assert "| patern_pebble | 3 | 80 | pebble_pavement | 0 | 0.46 | 1 (1.02) | 0 |" in text
    assert "| patern_pebble | 4 | 60 | bush | 1 | 0.79 | 2 (0.82) | needs the operator: ambiguous |" in text
