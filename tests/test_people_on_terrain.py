"""Terrain and people together: the terrain-aware planner adds the people's social cost to the terrain's, keeps
walkers out of its map, and waits where a person boxes it in; in the simulator it keeps to the preferred
terrain while it gives way."""

import numpy as np
import pytest

from alignav.models.classical import ClassicalSettings, person_costs, social_costs
from alignav.models.planner import GiveWay, PlannerSettings, choose_arc, with_people
from alignav.sim.navigate import navigate
from alignav.sim.people import Crowd
from alignav.sim.robot import HuskyRobot
from alignav.sim.scene import Scene
from alignav.sim.worlds import parse_world


def test_a_persons_cost_peaks_on_them_and_reaches_further_ahead_of_a_walker():
    walker = np.array([[0.0, 0.0, 1.2, 0.0]])  # walking along +x at 1.2 m/s
    at = lambda pts: person_costs(np.array(pts, float), walker, 0.6, 0.45, 1.0)  # noqa: E731
    assert at([[0.0, 0.0]])[0] == pytest.approx(0.6)
    ahead, behind, beside = at([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]])
    assert ahead > 0.3 > behind and behind == pytest.approx(beside)
    standing = person_costs(np.array([[1.0, 0.0], [-1.0, 0.0]]), np.zeros((1, 4)), 0.6, 0.45, 1.0)
    assert standing[0] == pytest.approx(standing[1])
    assert np.all(person_costs(np.ones((3, 2)), np.zeros((0, 4)), 0.6, 0.45, 1.0) == 0)
    # The classical planner's layer is the same function over its grid's cell centres.
    s = ClassicalSettings(half_size_m=2.0)
    grid = social_costs(walker, s)
    centre = (np.arange(40) + 0.5) * s.resolution_m - s.half_size_m
    assert grid[20, 30] == pytest.approx(person_costs(np.array([[centre[30], centre[20]]]), walker, s.social_amplitude,
                                                      s.social_sigma_m, s.social_ahead_s)[0])


def test_the_planners_cost_among_people_is_terrain_plus_theirs_and_unseen_ground_near_them_counts():
    s = PlannerSettings()
    person = np.array([[2.0, 0.0, 0.0, 0.0]])
    terrain = lambda pts: np.where(pts[:, 0] < 3.0, 0.2, np.nan)  # noqa: E731  seen up to 3 m ahead
    cost = with_people(terrain, person, s)(np.array([[2.0, 0.0], [0.0, 5.0], [2.9, 0.0], [9.0, 0.0]]))
    assert cost[0] == pytest.approx(0.2 + s.people_cost)
    assert cost[1] == pytest.approx(0.2)  # far from the person: the terrain alone
    assert 0.2 < cost[2] < 0.2 + s.people_cost
    assert np.isnan(cost[3])  # unseen and nobody near: still unknown
    near_unseen = with_people(terrain, np.array([[3.5, 0.0, 0.0, 0.0]]), s)(np.array([[3.5, 0.0]]))
    assert near_unseen[0] == pytest.approx(s.unknown_cost + s.people_cost)
    assert with_people(None, person, s)(np.array([[2.0, 0.0]]))[0] == pytest.approx(s.unknown_cost + s.people_cost)


def _corridor_with_person_ahead(person_x_m: float) -> tuple[np.ndarray, np.ndarray]:
    walls = np.concatenate([np.column_stack([np.linspace(-1, 8, 120), np.full(120, y)]) for y in (-0.9, 0.9)])
    a = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    body = np.column_stack([person_x_m + 0.25 * np.cos(a), 0.25 * np.sin(a)])
    return np.concatenate([walls, body]), np.array([[person_x_m, 0.0]])


def test_boxed_in_by_a_person_it_stands_and_waits_but_by_a_wall_it_turns():
    goal = np.array([8.0, 0.0])
    points, person = _corridor_with_person_ahead(1.4)  # a 1.8 m corridor, a person 1.4 m ahead in it
    waiting = choose_arc(goal, points, None, PlannerSettings(), people_xy=person)
    assert waiting.v == 0.0 and waiting.omega == 0.0
    # The same points untracked (a post where the person stands): boxed in by the world, it turns in place.
    turning = choose_arc(goal, points, None, PlannerSettings())
    assert turning.v == 0.0 and turning.omega != 0.0
    # In the open a person 3 m ahead leaves arcs round them: driven round, not waited for.
    body, person_far = (part[-24:] for part in _corridor_with_person_ahead(3.0))
    open_field = choose_arc(goal, body, with_people(None, np.array([[3.0, 0.0, 0.0, 0.0]]), PlannerSettings()),
                            PlannerSettings(), people_xy=person_far)
    assert open_field.v > 0 and abs(open_field.curvatures[open_field.chosen]) > 0.1


def test_a_robot_stands_for_people_only_so_long_at_a_time():
    g = GiveWay(limit_s=4.0)
    assert g.may_wait(0.0)
    assert g.planned(0.0, 0.0, 1.0) and g.may_wait(4.9)  # standing since t = 1 s
    assert g.planned(0.0, 0.0, 3.0) and not g.may_wait(5.0)  # 4 s of it: it may no longer
    assert not g.planned(0.0, 0.7, 5.2) and not g.may_wait(5.4)  # turning in place is still no way on
    assert not g.planned(0.5, 0.1, 6.0) and g.may_wait(6.1)  # driving on ends the stand


def _greenness_cost(patches: np.ndarray) -> np.ndarray:
    """A stand-in for a learned cost in procedural textures: lawn (80, 120, 50) costs 1, cement (150, 150, 148) 0."""
    rgb = patches.reshape(len(patches), -1, 3).mean(axis=1)
    return np.clip((rgb[:, 1] - 0.5 * (rgb[:, 0] + rgb[:, 2])) / 40.0, 0.0, 1.0)


SIDEWALK = {"size_m": [12, 5.4], "ground": "grass", "fence": True,
            "regions": [{"terrain": "cement", "rect": [0, 1.0, 12, 4.0]}],  # a 3 m sidewalk along x
            "start": {"center": [1.0, 2.8]}, "goal": {"center": [10.8, 2.8], "radius_m": 0.6},
            "people": [{"start": [11.5, 2.2], "goal": [0.3, 2.2], "speed_mps": 1.0, "jitter_m": 0.0}]}


@pytest.mark.slow  # a closed loop in the simulator with a walker
def test_on_a_sidewalk_a_person_coming_the_other_way_is_given_room_without_leaving_it():
    world = parse_world(SIDEWALK)
    rng = np.random.default_rng(0)
    with Scene(world, seed=0, renderer="tiny", photos=False) as scene:
        robot = HuskyRobot(scene, (1.0, 2.8), 0.0, rng)
        crowd = Crowd(scene, rng)
        apart: list[float] = []  # robot centre to person centre at each plan
        result = navigate(scene, robot, (10.8, 2.8), 0.6, _greenness_cost, timeout_s=40, crowd=crowd,
                          on_plan=lambda p: apart.append(float(np.linalg.norm(crowd.positions()[0] - p["pose"][:2]))))
    assert result.reached and result.collisions == 0
    assert result.min_person_distance_m > 0.2
    assert set(result.terrains) == {"cement"}  # the lawn beside it was never taken
    assert min(apart) < 1.6  # they met on the sidewalk (passed side by side), not apart by timing
    assert result.waits > 0  # coming head on, the person boxed it in, and it stood for them instead of turning away
