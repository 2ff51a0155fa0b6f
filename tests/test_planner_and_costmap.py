"""The costmap contract, the planner's steps, and a closed-loop drive in the simulator."""

import numpy as np
import pytest

from alignav.models.costmap import (
    NAV2_UNKNOWN,
    CostmapProjector,
    CostmapSpec,
    CostMemory,
    terrain_cost_grid,
    to_base,
    to_nav2,
)
from alignav.models.planner import (
    PlannerSettings,
    arc_clearance,
    choose_arc,
    sample_arcs,
    terrain_term,
    time_optimal_command,
)
from alignav.sim.navigate import navigate
from alignav.sim.robot import HuskyRobot, husky_camera
from alignav.sim.scene import Scene
from alignav.sim.worlds import parse_world


def test_costmap_contract_and_one_batched_call():
    spec = CostmapSpec()
    proj = CostmapProjector(husky_camera(), spec)
    calls = []

    def cost(patches):
        calls.append(len(patches))
        return patches.reshape(len(patches), -1).mean(1) / 255.0

    img = np.zeros((480, 640, 3), np.uint8)
    img[:, 320:] = 255  # right half of the image white
    grid = terrain_cost_grid(proj, img, cost)
    assert len(calls) == 1 and calls[0] == proj.visible.sum() > 30
    nav = to_nav2(grid)
    assert nav.dtype == np.uint8 and nav.shape == spec.shape
    assert np.all(nav[~proj.visible] == NAV2_UNKNOWN) and np.all(nav[proj.visible] <= 252)
    # Row 0 is minimum y (the robot's right): the white right half of the image is the low rows.
    centres = spec.cell_centres()
    right = proj.visible & (centres[..., 1] < -0.6)
    left = proj.visible & (centres[..., 1] > 0.6)
    assert np.nanmean(grid[right]) > 0.9 and np.nanmean(grid[left]) < 0.1
    # Cells behind the camera's first view of the ground are unknown.
    assert not proj.visible[:, 0].any()


def test_cost_memory_keeps_what_was_seen_in_the_world_frame():
    spec = CostmapSpec()
    mem = CostMemory((0.0, 0.0))
    grid = np.full(spec.shape, np.nan, np.float32)
    grid[6, 4] = 0.7  # cell centre (x 2.25, y 0.25) in the base frame
    mem.update((1.0, 2.0, np.pi / 2), grid, spec)
    world = np.array([[1.0 - 0.25, 2.0 + 2.25]])
    assert mem.query(to_base(world, (0.0, 0.0, 0.0)), (0.0, 0.0, 0.0))[0] == pytest.approx(0.7)
    assert np.isnan(mem.query(np.array([[10.0, 10.0]]), (0.0, 0.0, 0.0))[0])


def test_arcs_clearance_terrain_and_controller():
    s = PlannerSettings()
    k, pts = sample_arcs(s)
    assert len(k) == 31 and pts.shape == (31, s.n_points, 2)
    np.testing.assert_allclose(np.linalg.norm(np.diff(pts, axis=1), axis=2).sum(1), s.horizon_m, rtol=1e-2)
    free, clearance, _ = arc_clearance(pts, np.array([[2.0, 0.0]]), s)
    assert free[15] < s.min_horizon_m and free[0] == s.horizon_m  # the straight arc is blocked, a hard turn is not
    costs = np.zeros((31, s.n_points))
    costs[:, 0] = 1.0
    near = terrain_term(costs, s)
    costs = np.zeros((31, s.n_points))
    costs[:, -1] = 1.0
    assert np.all(near > terrain_term(costs, s))  # gamma^i: the near field weighs more
    v, w = time_optimal_command(0.5, 0.2, s)
    assert v == pytest.approx(np.sqrt(2 * s.max_accel_mps2 * 0.2)) and w == pytest.approx(0.5 * v)


def test_planner_prefers_cheap_terrain_over_the_straight_line():
    s = PlannerSettings()
    goal = np.array([6.0, 0.0])
    costly_band = lambda p: np.where(np.abs(p[:, 1]) < 0.8, 1.0, 0.0)  # noqa: E731  straight ahead is costly
    plan = choose_arc(goal, np.zeros((0, 2)), costly_band, s)
    assert abs(plan.curvatures[plan.chosen]) > 0.1
    geometric = choose_arc(goal, np.zeros((0, 2)), None, s)
    assert abs(geometric.curvatures[geometric.chosen]) < 0.05 and geometric.v > 0
    assert plan.as_json()["command"]["v"] == plan.v


@pytest.mark.slow  # a closed loop in the simulator
def test_closed_loop_reaches_the_goal_around_an_obstacle():
    world = parse_world({"size_m": [10, 6], "ground": "cement",
                         "obstacles": [{"kind": "box", "center": [5.0, 3.0], "size": [0.6, 1.6, 1.0]}],
                         "start": {"center": [1.0, 3.0]}, "goal": {"center": [9.0, 3.0], "radius_m": 0.5}})
    with Scene(world, seed=0, renderer="tiny", photos=False) as scene:
        robot = HuskyRobot(scene, (1.0, 3.0), 0.0, np.random.default_rng(0))
        result = navigate(scene, robot, (9.0, 3.0), 0.5, None, timeout_s=40)
    assert result.reached
    d = np.hypot(result.path[:, 0] - 5.0, result.path[:, 1] - 3.0)
    assert d.min() > 0.8  # passed the box (half-length 0.8 m) without touching it


def test_a_near_goal_beside_the_robot_is_turned_to_not_orbited():
    s = PlannerSettings()
    plan = choose_arc(np.array([0.2, 1.0]), np.zeros((0, 2)), None, s)
    assert plan.v == 0.0 and plan.omega > 0
    plan = choose_arc(np.array([0.2, -1.0]), np.zeros((0, 2)), None, s)
    assert plan.v == 0.0 and plan.omega < 0


def test_cost_to_go_goes_round_costly_ground_and_steers_the_progress_term():
    from alignav.models.planner import cost_to_go
    res = 0.5
    grid = np.zeros((20, 20), np.float32)  # rows along y, columns along x, 0.5 m cells
    grid[4:20, 8:12] = 1.0  # a costly wall of terrain with a free gap at rows 0..3 (low y)
    field = cost_to_go(grid, (10, 18), res, unknown_cost=0.5, terrain_weight=4.0)
    assert field[10, 18] == 0 and np.isfinite(field).all()
    row = grid[10, 2:19]
    through = float(np.sum(res * (1 + 4.0 * 0.5 * (row[:-1] + row[1:]))))  # straight along row 10, over the band
    assert field[10, 2] < through  # round through the gap is cheaper
    assert field[2, 10] < field[12, 10]  # in the gap it is cheaper than on the band
    # The progress term follows the field: with it the planner heads for the gap side (right turn here is -y).
    s = PlannerSettings(alpha=1.0)

    def distance_at(pts: np.ndarray) -> np.ndarray:  # robot at cell (10, 2) facing +x, base = world offset
        c = np.clip(np.floor(pts[:, 0] / res).astype(int) + 2, 0, 19)
        r = np.clip(np.floor(pts[:, 1] / res).astype(int) + 10, 0, 19)
        return field[r, c]
    plan = choose_arc(np.array([8.0, 0.0]), np.zeros((0, 2)), None, s, distance_at)
    assert plan.curvatures[plan.chosen] < 0  # towards low y, where the gap is
    straight_plan = choose_arc(np.array([8.0, 0.0]), np.zeros((0, 2)), None, s)  # no field: the straight line
    assert straight_plan.curvatures[straight_plan.chosen] == 0


def test_boxed_in_facing_a_wall_it_turns_towards_the_goal_and_keeps_turning():
    # A wall 1 m ahead across the whole field of arcs, the goal 10 m behind: every arc is blocked.
    wall = np.column_stack([np.full(200, 1.0), np.linspace(-5, 5, 200)])
    for bearing_deg in (150, 165, 179, -150, -179):
        b = np.radians(bearing_deg)
        goal = 10.0 * np.array([np.cos(b), np.sin(b)])
        plan = choose_arc(goal, wall, None)
        assert plan.v == 0.0 and np.sign(plan.omega) == np.sign(bearing_deg), bearing_deg
    # As it turns left towards a goal behind-left, the bearing shrinks and the turn keeps its direction.
    yaws = np.radians([0, 10, 20, 30])
    omegas = [choose_arc(to_base(np.array([[-10.0, 1.0]]), (0, 0, y))[0], wall, None).omega for y in yaws]
    assert all(w > 0 for w in omegas)


def test_pressed_against_a_wall_it_drives_out_instead_of_turning_in_place():
    # A wall along the robot's left, 0.4 m from its centre (nearer than its 0.6 m radius), the goal ahead-right.
    # Every arc starts inside the radius; the old rule cut them all at the start, and the robot turned in
    # place, which a body flush against a wall cannot do (a benchmark trial sat so from t = 12 s to its timeout).
    wall = np.column_stack([np.linspace(-3, 8, 300), np.full(300, 0.4)])
    s = PlannerSettings()
    k, pts = sample_arcs(s)
    free, _, _ = arc_clearance(pts, wall, s)
    assert np.all(free[k <= 0] == s.horizon_m)  # straight on and away from the wall stay open
    assert np.all(free[k > 0.1] < s.min_horizon_m)  # turning into it is still cut
    plan = choose_arc(np.array([8.0, -3.0]), wall, None, s)
    assert plan.v > 0 and plan.curvatures[plan.chosen] <= 0
    # Clear of the wall, the radius rule is as before: an arc passing 0.5 m from a point is cut there.
    free, _, _ = arc_clearance(pts, np.array([[2.0, 0.5]]), s)
    assert free[15] < s.min_horizon_m


# Start poses (x, y, yaw) and scene seeds (each a different rock field): 0.38 m from the fence's centre line
# (nearer than the 0.6 m radius; the chassis is 0.335 m wide each side), and (3.5, 5.08), where the AMD
# machine's run stuck. Before stall recovery seeds 1 and (3.5, 5.08) stayed stuck (at (3.53, 5.08) there);
# over 22 such starts (these, six more, and 12 held out while tuning) 14 reached the goal in 25 s then, 20 now.
FENCE_STARTS = [((2.0, 5.62, -0.08), 0), ((2.0, 5.62, -0.08), 1), ((2.0, 5.62, -0.08), 3), ((3.5, 5.08, 0.0), 0)]


@pytest.mark.slow
@pytest.mark.parametrize("start,seed", FENCE_STARTS, ids=[f"{x}-{y}-seed{s}" for (x, y, _), s in FENCE_STARTS])
def test_closed_loop_pressed_against_the_fence_on_rocks_it_gets_out_and_reaches_the_goal(start, seed):
    # As in a PATERN benchmark trial: on marble rocks, pressed against the fence, heading along it. The wheels
    # spin in a hollow between rocks or the body is held against the fence: the base reports a stall, the loop
    # marks the spot, backs off and plans round it (sim/navigate.py, stall recovery).
    x, y, yaw = start
    world = parse_world({"size_m": [10, 6], "ground": "marble_rocks", "fence": True,
                         "start": {"center": [x, y]}, "goal": {"center": [8.0, 3.0], "radius_m": 0.5}})
    with Scene(world, seed=seed, renderer="tiny", photos=False) as scene:
        robot = HuskyRobot(scene, (x, y), yaw, np.random.default_rng(seed))
        result = navigate(scene, robot, (8.0, 3.0), 0.5, None, timeout_s=25)
    assert result.reached, (result.path[-1], result.stall_recoveries)


def test_a_stall_mark_cuts_the_arcs_through_it_and_a_boxed_in_turn_keeps_its_side():
    s = PlannerSettings()
    k, pts = sample_arcs(s)
    mark = np.array([[1.5, 0.0]])  # where the wheels spun, 1.5 m ahead after the back-off
    plan = choose_arc(np.array([6.0, 0.0]), np.zeros((0, 2)), None, s, marks_xy=mark)
    assert plan.lengths[k == 0][0] < 1.5  # the straight arc is cut before the mark
    assert plan.v > 0 and abs(plan.curvatures[plan.chosen]) > 0  # and the robot goes round it
    # Marks cut at their own radius (0.4 m), not the robot's: an arc passing 0.5 m from one stays whole.
    free, _, _ = arc_clearance(pts, np.zeros((0, 2)), s)
    assert plan.lengths[np.argmin(np.abs(k - 0.6))] == free[np.argmin(np.abs(k - 0.6))]
    # Boxed in (a wall 1 m ahead), the goal ahead-left: it turns left; already turning right, it goes on right.
    wall = np.column_stack([np.full(200, 1.0), np.linspace(-5, 5, 200)])
    assert choose_arc(np.array([10.0, 0.5]), wall, None, s).omega > 0
    assert choose_arc(np.array([10.0, 0.5]), wall, None, s, previous_turn=-0.6).omega < 0


def test_stall_recovery_backs_off_as_far_as_the_laser_says_is_clear_behind():
    from alignav.sim.navigate import StallRecovery, back_off_distance
    r = StallRecovery()
    assert back_off_distance(np.zeros((0, 2)), r) == r.back_off_m  # nothing behind: the whole back-off
    wall_behind = np.column_stack([np.full(50, -1.2), np.linspace(-2, 2, 50)])
    assert back_off_distance(wall_behind, r) == pytest.approx(1.2 - 0.495 - r.rear_margin_m, abs=1e-6)
    assert back_off_distance(np.column_stack([np.full(50, -0.6), np.linspace(-2, 2, 50)]), r) == 0.0  # no room
    # Pressed against a fence alongside (0.36 m, inside the strip the chassis sweeps), the fence is not "behind".
    fence = np.column_stack([np.linspace(-3, 3, 120), np.full(120, 0.36)])
    assert back_off_distance(fence, r) == r.back_off_m


def test_commitment_keeps_the_side_it_chose_when_two_ways_round_tie():
    # A costly block straight ahead, symmetric about the heading, the goal beyond it: left and right tie.
    def block(pts: np.ndarray) -> np.ndarray:
        return ((np.abs(pts[:, 1]) < 0.5) & (pts[:, 0] > 2.0) & (pts[:, 0] < 4.0)).astype(float)
    goal = np.array([8.0, 0.0])
    s = PlannerSettings(commitment_weight=0.1)
    for previous in (0.3, -0.3):
        plan = choose_arc(goal, np.zeros((0, 2)), block, s, previous_curvature=previous)
        assert np.sign(plan.curvatures[plan.chosen]) == np.sign(previous)
        assert plan.terrain[plan.chosen] < 0.5 * plan.terrain[len(plan.curvatures) // 2]  # round, not through
    free = choose_arc(goal, np.zeros((0, 2)), None, s, previous_curvature=0.3)  # nothing in the way: straight
    assert abs(free.curvatures[free.chosen]) <= 0.1


def test_clearance_penalty_makes_the_way_round_beside_a_wall_dearer():
    from alignav.models.planner import clearance_penalty, cost_to_go
    res = 0.5
    s = PlannerSettings(cost_to_go_clearance=1.0)
    hits = np.zeros((20, 20), bool)
    hits[0, :] = True  # a wall along the low-y edge
    pen = clearance_penalty(hits, res, s)
    assert pen[0, 5] == 1.0 and pen[1, 5] == 1.0  # within the robot's radius (0.6 m)
    assert 0 < pen[2, 5] < 1.0 and pen[4, 5] == 0.0  # falls to nothing at the soft clearance (1.2 m)
    assert not clearance_penalty(hits, res, PlannerSettings(cost_to_go_clearance=0.0)).any()  # off: no penalty
    # A costly band across the middle with two equal gaps: one beside the wall, one in the open.
    cost = np.zeros((20, 20), np.float32)
    cost[:, 9:11] = 1.0
    cost[1:3, 9:11] = 0.0  # gap beside the wall (rows 1-2)
    cost[13:15, 9:11] = 0.0  # open gap, as far from the start row as the other
    start, goal = (8, 2), (8, 18)
    plain = cost_to_go(cost, goal, res, 0.5, 4.0)
    penalised = cost_to_go(cost, goal, res, 0.5, 4.0, pen)
    via = lambda f, r: f[r, 9]  # noqa: E731  the field at the band's near edge in each gap
    assert abs(via(plain, 1) - via(plain, 14)) < 1.0 and via(penalised, 1) > via(penalised, 14) + 1.0
    assert np.isfinite(penalised[start])


def _driven_radius(ground: str, closed_loop: bool, v: float = 0.9, k: float = 0.6) -> float:
    """Radius (m) the robot drives, seconds 1.5 to 5 of a steady command of speed v and curvature k."""
    from alignav.sim.base_control import BaseController
    # The 1.67 m circle (k = 0.6) from (4, 2) spans x 2.3 to 5.7 and y 2 to 5.3: an 8 x 8 m world holds it.
    world = parse_world({"size_m": [8, 8], "ground": ground, "goal": {"center": [7.0, 4.0]}})
    with Scene(world, seed=0, renderer="tiny", photos=False) as scene:
        robot = HuskyRobot(scene, (4.0, 2.0), 0.0, np.random.default_rng(0))
        base = BaseController(robot)
        base.set(v, v * k)
        poses = []
        for i in range(int(5.0 / robot.dt)):
            if closed_loop:
                base.step()
            else:
                robot.command(v, v * k)
                robot.step()
            if i * robot.dt > 1.5:
                poses.append(robot.true_pose())
    p = np.array(poses)
    length = np.hypot(*np.diff(p[:, :2], axis=0).T).sum()
    return float(length / (np.unwrap(p[:, 2])[-1] - p[0, 2]))


@pytest.mark.slow  # four drives in the simulator
@pytest.mark.parametrize("ground", ["cement", "grass"])
def test_the_base_drives_the_arc_the_planner_chose(ground):
    # Open-loop, the skid-steer's slip makes it turn tighter than told (1.23 m for 1.67 on cement), so the robot
    # cut inside the corners it planned round; the yaw-rate loop holds it to the plan.
    planned = 1.0 / 0.6
    assert abs(_driven_radius(ground, closed_loop=True) / planned - 1.0) < 0.07
    assert _driven_radius(ground, closed_loop=False) < 0.8 * planned


def test_an_arc_cut_short_by_a_wall_is_not_as_cheap_as_a_whole_one():
    # Uniform cheap ground, a wall across the left: arcs turning into it are cut after 2.5 to 5 m. Scored on
    # their free part alone they cost what a whole arc does, and a tight turn into the fence looked like a
    # good way (trail_narrow: with the 2.5 m minimum it turned off the trail so). Past the cut, blocked_cost.
    s = PlannerSettings()
    wall = np.column_stack([np.linspace(0.0, 6.0, 61), np.full(61, 2.4)])
    plan = choose_arc(np.array([8.0, 0.0]), wall, lambda pts: np.full(len(pts), 0.2), s)
    cut = (plan.lengths < s.horizon_m) & (plan.lengths >= s.min_horizon_m)
    whole = plan.lengths >= s.horizon_m
    assert cut.any() and whole.any()
    assert plan.terrain[cut].min() > plan.terrain[whole].max() + 0.005  # the shorter, the dearer
    assert np.allclose(plan.terrain[whole], 0.2)


def test_cornered_by_costly_ground_it_turns_in_place_onto_the_cheap_ground_behind():
    # Everything ahead (x > 0.3 m) is the costliest terrain, the ground behind is free: every arc, the tightest
    # included, ends on it. patern_pebble: a fence ahead, marble rocks to the right, and the robot drove over them.
    # A skid-steer can turn on the spot; a planner of forward arcs alone cannot.
    ahead_costly = lambda pts: np.where(pts[:, 0] > 0.3, 1.0, 0.0)  # noqa: E731
    goal = np.array([8.0, 0.0])
    plan = choose_arc(goal, np.zeros((0, 2)), ahead_costly, PlannerSettings())
    assert plan.v == 0.0 and abs(plan.omega) > 0.5
    forward_only = choose_arc(goal, np.zeros((0, 2)), ahead_costly, PlannerSettings(rotations=0))
    assert forward_only.v > 0.3  # the old planner drove over it


def test_it_does_not_turn_back_from_middling_ground_towards_the_goal():
    # Ahead, ground of the middle rank (0.5); behind, free ground. Turning round would only retreat from the goal
    # over cheaper ground (sidewalk_lawn: a 1.6 m sidewalk's corner looked middling through the 0.6 m footprint,
    # and with no threshold the robot drove back along the first leg, then forth, until the timeout).
    middling = lambda pts: np.where(pts[:, 0] > 0.3, 0.5, 0.0)  # noqa: E731
    plan = choose_arc(np.array([8.0, 0.0]), np.zeros((0, 2)), middling, PlannerSettings())
    assert plan.v > 0.3 and plan.total[plan.chosen] < PlannerSettings().rotate_above
    eager = choose_arc(np.array([8.0, 0.0]), np.zeros((0, 2)), middling, PlannerSettings(rotate_above=0.0))
    assert eager.v == 0.0  # what the threshold prevents
