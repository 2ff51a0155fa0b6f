"""People and social navigation (chapter 5, part 1): the social-force model against a per-person reference and
its behaviours, the laser of circles and walls, demonstrations from real ETH/UCY tracks, the classical
planner C, the measures, the world file's people and their errors, and C driving the simulated Husky among
people (a doorway where it must give way). How compliant C is on the real tracks and how
often it succeeds is the benchmark's (``alignav bench social``), not a test's."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from alignav.models.classical import ClassicalSettings, classical_step, global_plan, inflated_costs, obstacle_grid, social_costs, to_cell
from alignav.models.errors import DatasetError, WorldSpecError
from alignav.models.social import (
    SocialDemos,
    alpha,
    alpha_curve,
    circle_scan,
    demonstrations_from_tracks,
    densify,
    run_measures,
    unicycle_commands,
)
from alignav.models.social_force import CrowdState, SocialForceParams, social_force_step
from alignav.sim.worlds import load_world, parse_world
from alignav.store.pedestrians import read_scene, scene_files

from .conftest import shared_data


def _crowd(pos, goal, vel=None, speed=1.2, group=None) -> CrowdState:
    pos = np.asarray(pos, float)
    n = len(pos)
    return CrowdState(pos, np.zeros((n, 2)) if vel is None else np.asarray(vel, float), np.asarray(goal, float),
                      np.full(n, speed), np.full(n, 0.25), np.full(n, -1) if group is None else np.asarray(group))


def _reference_forces(s: CrowdState, p: SocialForceParams) -> np.ndarray:
    """The goal and person terms written per person and per pair, as the papers state them."""
    out = np.zeros_like(s.position)
    for i in range(len(s.position)):
        to_goal = s.goal[i] - s.position[i]
        e = to_goal / np.linalg.norm(to_goal)
        f = (s.speed_mps[i] * e - s.velocity[i]) / p.relaxation_s
        v = s.velocity[i]
        heading = v / np.linalg.norm(v) if np.linalg.norm(v) > 1e-3 else e
        for j in range(len(s.position)):
            if i == j:
                continue
            d = s.position[i] - s.position[j]
            y = (s.velocity[j] - s.velocity[i]) * p.anticipation_s
            nd, ndy = np.linalg.norm(d), np.linalg.norm(d - y)
            b = 0.5 * np.sqrt((nd + ndy) ** 2 - y @ y)
            grad = (nd + ndy) / (4 * b) * (d / nd + (d - y) / ndy)
            w = p.anisotropy + (1 - p.anisotropy) * (1 + np.dot(-d / nd, heading)) / 2
            f = f + p.person_potential_m2ps2 / p.person_range_m * np.exp(-b / p.person_range_m) * w * grad
        out[i] = f
    return out


def test_the_repulsion_is_the_gradient_of_its_potential():
    """Specification II's force is -grad V(b): checked against central differences of the potential."""
    from alignav.models.social_force import person_repulsion
    p = SocialForceParams(anisotropy=1.0)  # isotropic: a pure gradient
    s = _crowd([[0.0, 0.0], [1.2, 0.4]], [[5, 0], [-5, 0]], vel=[[1.0, 0.1], [-0.8, 0.0]])

    def potential(x):
        d = x - s.position[1]
        y = (s.velocity[1] - s.velocity[0]) * p.anticipation_s
        b = 0.5 * np.sqrt((np.linalg.norm(d) + np.linalg.norm(d - y)) ** 2 - y @ y)
        return p.person_potential_m2ps2 * np.exp(-b / p.person_range_m)
    h = 1e-6
    grad = np.array([(potential(s.position[0] + h * e) - potential(s.position[0] - h * e)) / (2 * h) for e in np.eye(2)])
    np.testing.assert_allclose(person_repulsion(s, p)[0], -grad, rtol=1e-5)


def test_the_vectorised_force_equals_the_per_person_reference():
    rng = np.random.default_rng(0)
    s = _crowd(rng.uniform(0, 6, (7, 2)), rng.uniform(0, 6, (7, 2)), vel=rng.normal(0, 0.8, (7, 2)))
    p = SocialForceParams()
    dt = 0.05
    stepped = social_force_step(s, dt, p)
    expected_v = s.velocity + dt * _reference_forces(s, p)
    speed = np.linalg.norm(expected_v, axis=1, keepdims=True)
    cap = p.max_speed_factor * s.speed_mps[:, None]
    expected_v = np.where(speed > cap, expected_v * cap / speed, expected_v)
    np.testing.assert_allclose(stepped.velocity, expected_v, atol=1e-9)
    np.testing.assert_allclose(stepped.position, s.position + dt * expected_v, atol=1e-9)


def _walk(s: CrowdState, seconds: float, **kw) -> list[CrowdState]:
    states = [s]
    for _ in range(int(seconds / 0.05)):
        states.append(social_force_step(states[-1], 0.05, **kw))
    return states


def test_two_people_walking_at_each_other_pass_without_touching_and_arrive():
    # Offset by 10 cm, as two people never meet exactly head on; they swerve apart and both arrive.
    states = _walk(_crowd([[0, 0], [10, 0.1]], [[10, 0], [0, 0.1]]), 14.0)
    gap = min(np.linalg.norm(s.position[0] - s.position[1]) for s in states)
    assert gap > 0.5  # bodies 0.25 m round: they never touch
    np.testing.assert_allclose(states[-1].position, [[10, 0], [0, 0.1]], atol=0.35)
    assert max(abs(s.position[0, 1]) for s in states) > 0.2  # they stepped aside, not through


def test_walls_the_robot_and_the_group_push_and_pull():
    wall = np.array([[[2.0, -1.0], [2.0, 1.0]]])  # across the way, the goal behind it
    states = _walk(_crowd([[0, 0]], [[4, 0]]), 6.0, segments=wall)
    assert max(s.position[0, 0] for s in states) < 2.0 - 0.2  # never through the wall
    alone = _walk(_crowd([[0, 0.05]], [[6, 0.05]]), 6.0)
    beside = _walk(_crowd([[0, 0.05]], [[6, 0.05]]), 6.0, robot_xy=np.array([3.0, 0.0]))
    assert max(abs(s.position[0, 1]) for s in beside) > max(abs(s.position[0, 1]) for s in alone) + 0.3
    assert min(np.linalg.norm(s.position[0] - [3.0, 0.0]) for s in beside) > 0.6
    # Two people of a group with goals 3 m apart stay nearer each other than the same two walking alone.
    together = _walk(_crowd([[0, 0], [0, 1]], [[8, -1.5], [8, 2.5]], group=[1, 1]), 5.0)
    apart = _walk(_crowd([[0, 0], [0, 1]], [[8, -1.5], [8, 2.5]]), 5.0)
    assert np.linalg.norm(np.diff(together[-1].position, axis=0)) < np.linalg.norm(np.diff(apart[-1].position, axis=0)) - 0.5


def test_a_crowd_state_refuses_nan_and_bad_shapes():
    with pytest.raises(ValueError, match="position"):
        _crowd([[0, np.nan]], [[1, 1]])
    with pytest.raises(ValueError, match="speed"):
        CrowdState(np.zeros((1, 2)), np.zeros((1, 2)), np.ones((1, 2)), np.array([0.0]), np.array([0.25]), np.array([-1]))


def test_the_laser_of_circles_and_walls():
    ranges = circle_scan(np.zeros(2), 0.0, np.array([[3.0, 0.0]]), 0.25, segments=np.array([[[5, -5], [5, 5]]]), beams=360)
    assert ranges[180] == pytest.approx(2.75, abs=1e-9)  # beam 180 looks straight ahead (-pi + pi)
    assert ranges[270] == np.inf  # to the left: nothing within 12 m
    assert ranges[180 + 20] == pytest.approx(5 / np.cos(np.radians(20)), abs=1e-9)  # past the person: the wall
    turned = circle_scan(np.zeros(2), np.pi / 2, np.array([[0.0, 2.0]]), 0.25)
    assert turned[180] == pytest.approx(1.75)


def test_demonstrations_of_a_straight_walk_have_the_goal_ahead_and_a_straight_path():
    t = np.arange(40) * 0.4
    walker = np.column_stack([1.0 + 1.25 * t, np.full_like(t, 2.0)])  # 1.25 m/s along +x
    other = np.column_stack([np.full_like(t, 9.0), 4.0 - 0.5 * t])
    demos = demonstrations_from_tracks("line", [(1, t, walker), (2, t, other)], 0.4)
    mine = demos.select(np.flatnonzero(demos.person == 1))
    assert len(mine) > 10
    assert np.all((np.linalg.norm(mine.goal, axis=1) >= 8.0) & (np.linalg.norm(mine.goal, axis=1) <= 10.0))
    np.testing.assert_allclose(mine.goal[:, 1], 0.0, atol=1e-9)  # straight ahead in the walker's frame
    np.testing.assert_allclose(mine.velocity, np.tile([1.25, 0.0], (len(mine), 1)), atol=1e-9)
    path = mine.path_of(0)
    assert path[0] == pytest.approx([0, 0]) and np.all(np.abs(path[:, 1]) < 1e-9)
    assert mine.people_of(0).shape == (1, 4)  # the other person, in the walker's frame
    # The last 2 s at 2 Hz: where the walker was (behind, on the same line) and what it saw of the other there.
    later = mine.select(np.flatnonzero(mine.t_s >= 3.0))
    np.testing.assert_allclose(later.history_pose[0, :, 0], [-0.625, -1.25, -1.875, -2.5], atol=1e-9)
    np.testing.assert_allclose(later.history_pose[0, :, 1:], 0.0, atol=1e-9)
    assert later.history.shape == (len(later), 4, 360) and np.isfinite(later.history[0]).any()
    first = mine.select([0])  # 0.4 s into the track: the scans before it began are its first one's
    np.testing.assert_allclose(first.history_pose[0, :, 0], -0.5, atol=1e-9)
    roundtrip = SocialDemos.from_arrays(mine.to_arrays())
    np.testing.assert_array_equal(roundtrip.path, mine.path)
    np.testing.assert_array_equal(roundtrip.history, mine.history)
    np.testing.assert_allclose(unicycle_commands(np.array([[0, 0], [1, 0], [1, 1]]), 1.0), [[1, 0], [1, np.pi / 2]])


def test_real_tracks_are_read_and_bad_files_refused(tmp_path):
    files = scene_files(shared_data("pedestrians"))
    assert set(files) == {"biwi_eth", "biwi_hotel", "crowds_zara01", "crowds_zara02", "students001", "uni_examples"}
    scene = read_scene(files["crowds_zara01"])
    assert len(scene.tracks) == 148 and 350 < scene.duration_s < 370
    assert all(np.allclose(np.diff(tr.t_s), 0.4) for tr in scene.tracks)
    bad = tmp_path / "bad.txt"
    bad.write_text("10\t1.0\t1.0\t2.0\n20\t1.0\tnope\t2.0\n")
    with pytest.raises(DatasetError, match=r"bad.txt:2: expected"):
        read_scene(bad)
    bad.write_text("10\t1.0\t1.0\tnan\n")
    with pytest.raises(DatasetError, match=r"bad.txt:1:.*finite"):
        read_scene(bad)
    bad.write_text("10\t1.0\t1.0\t2.0\n10\t1.0\t1.5\t2.0\n")
    with pytest.raises(DatasetError, match="twice in one frame"):
        read_scene(bad)
    bad.write_text("")
    with pytest.raises(DatasetError, match="no observations"):
        read_scene(bad)
    gap = tmp_path / "gap.txt"  # a person lost for 3 observations: two tracks, not one invented across the gap
    gap.write_text("".join(f"{f}\t1.0\t{f / 10}\t0\n" for f in (0, 10, 20, 60, 70, 80)))
    assert [len(t.t_s) for t in read_scene(gap).tracks] == [3, 3]
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(DatasetError, match=r"no \*\.txt"):
        scene_files(empty)
    with pytest.raises(DatasetError, match="not a folder"):
        scene_files(tmp_path / "nowhere")


def test_the_classical_planner_goes_through_the_gap_and_keeps_off_people():
    s = ClassicalSettings()
    wall = np.array([[3.0, y] for y in np.arange(-6, 6, 0.05) if not (1.0 < y < 2.6)])  # a 1.6 m gap at y 1..2.6
    plan, command, rollout = classical_step(wall, np.array([6.0, 0.0]), (0.5, 0.0), s)
    at_wall = plan[np.argmin(np.abs(plan[:, 0] - 3.0))]
    assert 1.0 + s.robot_radius_m - 0.1 <= at_wall[1] <= 2.6 - s.robot_radius_m + 0.1
    assert np.linalg.norm(plan[-1] - [6.0, 0.0]) < 0.15 and command[0] >= 0
    cost = inflated_costs(obstacle_grid(wall, s), s)
    rc = to_cell(rollout, s)
    assert np.all(np.isfinite(cost[rc[:, 0], rc[:, 1]]))  # the command's rollout keeps off lethal cells
    closed = np.array([[3.0, y] for y in np.arange(-12, 12, 0.05)])
    assert len(global_plan(inflated_costs(obstacle_grid(closed, s), s), np.array([6.0, 0.0]), s)) == 0
    # The social layer: a person walking towards +x costs more ahead of them than behind.
    layer = social_costs(np.array([[2.0, 0.0, 1.2, 0.0]]), s)
    ahead, behind = to_cell(np.array([[3.0, 0.0], [1.0, 0.0]]), s)
    assert layer[ahead[0], ahead[1]] > 2 * layer[behind[0], behind[1]]
    plain, _, _ = classical_step(np.zeros((0, 2)), np.array([8.0, 0.0]), (0.5, 0.0), s)
    social, _, _ = classical_step(np.zeros((0, 2)), np.array([8.0, 0.0]), (0.5, 0.0), s, np.array([[4.0, 0.3, -1.0, 0.0]]))
    assert np.abs(plain[:, 1]).max() < 0.1 and np.abs(social[:, 1]).max() > 0.5  # it gives the person room


def test_the_measures():
    d = np.array([0.2, 0.8, 1.0, 1.7, 4.0])
    assert alpha(d) == {"0.5": 0.2, "1.0": 0.6, "2.0": 0.8, "3.0": 0.8}
    eps, a = alpha_curve(d, max_m=5.0, points=11)
    assert a[0] == 0.0 and a[2] == 0.6 and a[-1] == 1.0 and np.all(np.diff(a) >= 0)
    line = densify(np.array([[0, 0], [1, 0]]), 0.25)
    assert len(line) == 5 and line[-1] == pytest.approx([1, 0])
    robot = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    people = np.array([[[3.0, 0.0]], [[2.0, 0.0]], [[np.nan, np.nan]]])
    m = run_measures(robot, people, 0.5, 0.5)
    assert m["min_person_distance_m"] == pytest.approx(0.25) and m["personal_space_s"] == 0.5


@pytest.mark.parametrize("person, words", [
    ({"start": [1, 1]}, "'start' and 'goal'"),
    ({"start": [1, 1], "goal": [30, 1]}, "outside the world"),
    ({"start": [1, 1], "goal": [2, 2], "speed": 1}, "unknown keys"),
    ({"start": [1, 1], "goal": [2, 2], "group": "a"}, "group must be a whole number"),
    ({"start": [1, 1], "goal": [2, 2], "speed_mps": 9}, "speed_mps must be in"),
    ({"start": [1, float("nan")], "goal": [2, 2]}, "must be finite"),
])
def test_bad_people_get_one_clear_line(person, words):
    with pytest.raises(WorldSpecError, match=words):
        parse_world({"size_m": [10, 10], "people": [person]}, "w")


def test_replays_and_fingerprints(tmp_path):
    with pytest.raises(WorldSpecError, match="no trajectory file"):
        parse_world({"size_m": [10, 10], "replay": {"scene": "file:missing.txt"}}, "w", source=str(tmp_path / "w.yaml"))
    with pytest.raises(WorldSpecError, match="unknown keys"):
        parse_world({"size_m": [10, 10], "replay": {"scene": "biwi_eth", "speed": 2}}, "w")
    from alignav.sim.people import replay_tracks
    unknown = parse_world({"size_m": [10, 10], "replay": {"scene": "atlantis"}}, "w")
    with pytest.raises(WorldSpecError, match="no scene file .*atlantis.txt.*ALIGNAV_PEDESTRIANS"):
        replay_tracks(unknown.replay)
    plain = parse_world({"size_m": [10, 10]}, "w")
    walked = parse_world({"size_m": [10, 10], "people": [{"start": [1, 1], "goal": [2, 2]}]}, "w")
    assert plain.fingerprint() != walked.fingerprint()
    # A world without people keeps the fingerprint it had before people existed (its cached recordings stay).
    assert load_world("collection").fingerprint() == "93beaa4cc6c2"


def _drive(world: str, method: str, seed: int = 0):
    from alignav.sim.people import Crowd
    from alignav.sim.robot import HuskyRobot
    from alignav.sim.scene import Scene
    from alignav.sim.social_drive import drive_among_people
    spec = load_world(world)
    rng = np.random.default_rng(seed)
    with Scene(spec, seed=seed, renderer="tiny", photos=False) as scene:
        robot = HuskyRobot(scene, spec.start.center, np.radians(spec.start.yaw_deg), rng)
        crowd = Crowd(scene, rng)
        before = robot.scan()
        for _ in range(120):  # 6 s: the person has appeared and walked to within the laser's range
            crowd.step(0.05, np.array(spec.start.center))
        seen = int(np.sum(np.nan_to_num(before, posinf=99) - np.nan_to_num(robot.scan(), posinf=99) > 1.0))
    with Scene(spec, seed=seed, renderer="tiny", photos=False) as scene:
        robot = HuskyRobot(scene, spec.start.center, np.radians(spec.start.yaw_deg), rng)
        return seen, drive_among_people(scene, robot, Crowd(scene, np.random.default_rng(seed)), spec.goal.center,
                                        spec.goal.radius_m, method, timeout_s=40.0)


def test_in_a_doorway_the_husky_gives_way_and_both_get_through():
    """The doorway's person and the robot reach the door together: the robot waits, backs off, lets them through
    and goes on (the closed-loop measures of every scenario are the benchmark's)."""
    seen, run = _drive("social_doorway", "classical")
    assert seen >= 2  # the person is a body the laser sees: beams through the door end on them
    assert run.reached and run.collisions == 0 and run.min_person_distance_m > 0.0
    assert np.any(np.diff(run.path[:, 0]) < -0.005)  # it backed off at some point
    assert run.person_delay_s > 0.0 and run.personal_space_s > 0.0 and 10.0 < run.time_to_goal_s < 40.0
    person = run.people[:, 0]
    walked = person[np.isfinite(person[:, 0])]
    assert walked[0, 0] > 10.0 and walked[-1, 0] < 3.0  # they walked through the door the other way


def test_a_replayed_crowd_is_real_until_the_robot_comes_near():
    from alignav.sim.people import Crowd
    from alignav.sim.scene import Scene
    from alignav.store.pedestrians import read_scene
    spec = parse_world({"size_m": [16, 16], "replay": {"scene": "crowds_zara01", "origin": [0.5, 1.0], "switch_m": 2.0}},
                       "replay")
    scene_tracks = read_scene(shared_data("pedestrians", "crowds_zara01.txt")).tracks
    with Scene(spec, seed=0, renderer="tiny", photos=False) as scene:
        crowd = Crowd(scene, np.random.default_rng(0))
        assert len(crowd) == len(scene_tracks)
        far = np.array([100.0, 100.0])
        for _ in range(200):  # 10 s with the robot far away: everyone where their recording has them
            crowd.step(0.05, far)
        live = np.flatnonzero(crowd.present)
        assert len(live) > 0 and not crowd.switched.any()
        for i in live:
            tr = scene_tracks[i]
            np.testing.assert_allclose(crowd.positions()[i], tr.at(crowd.time_s) + [0.5, 1.0], atol=1e-6)
        near = crowd.positions()[live[0]]
        crowd.step(0.05, near + [1.0, 0.0])
        assert crowd.switched[live[0]]
        assert Path(spec.replay.scene).name == "crowds_zara01"
