"""The hybrid planner's learned parts (models.social_features, models.social_bc): inputs drawn where they
belong, the losses against their definitions, refusals, and a planner that learns on some states a
rule it then shows on others."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from alignav.models.social import HISTORY_S, circle_scan
from alignav.models.social_bc import (
    BC_OUTPUTS,
    bc_loss,
    choose_threshold,
    compliant_labels,
    gate_loss,
    hybrid_choice,
    predict,
    split_bc_output,
    train_bc,
    train_gate,
)
from alignav.models.social_config import NetTraining
from alignav.models.social_features import (
    CHANNELS,
    COMMAND_STEPS,
    PATH_POINTS,
    RASTER_CELLS,
    RASTER_HALF_M,
    VECTOR_SIZE,
    command_target,
    commands_from_output,
    path_from_output,
    path_target,
    resample_path,
    scan_rasters,
    state_vector,
)


def _cell(x: float, y: float) -> tuple[int, int]:
    k = RASTER_CELLS / (2 * RASTER_HALF_M)
    return int(np.floor((y + RASTER_HALF_M) * k)), int(np.floor((x + RASTER_HALF_M) * k))


def test_resampled_paths_keep_their_ends_and_equal_steps():
    p = resample_path(np.array([[0, 0], [3, 0], [3, 4]]), 8)
    assert p.shape == (8, 2) and p[0] == pytest.approx([0, 0]) and p[-1] == pytest.approx([3, 4])
    np.testing.assert_allclose(np.linalg.norm(np.diff(p, axis=0), axis=1), 1.0, atol=1e-9)
    np.testing.assert_array_equal(resample_path(np.array([[1.0, 2.0]]), 3), [[1, 2]] * 3)
    np.testing.assert_array_equal(resample_path(np.zeros((0, 2)), 2), [[0, 0]] * 2)


def test_past_scans_are_drawn_where_they_were_taken():
    # A person standing 4 m ahead of where the robot is now; 0.5 s ago the robot stood 1 m further back and
    # turned 90 degrees to the left, so that scan saw the person 5 m to its right.
    person = np.array([[4.0, 0.0]])
    now = circle_scan(np.zeros(2), 0.0, person)
    history = np.stack([circle_scan(np.array([-1.0, 0.0]), np.pi / 2, person)] * len(HISTORY_S))
    poses = np.tile([-1.0, 0.0, np.pi / 2], (len(HISTORY_S), 1))
    r = scan_rasters(now, history, poses)
    assert r.shape == (CHANNELS, RASTER_CELLS, RASTER_CELLS) and r.dtype == np.uint8
    near = _cell(3.75, 0.0)  # the body's near side, 0.25 m round
    for channel in r:
        rows, cols = np.nonzero(channel)
        assert len(rows) > 0 and np.abs(rows - near[0]).max() <= 2 and np.abs(cols - near[1]).max() <= 2


def test_paths_round_trip_through_the_network_units_and_an_empty_plan_is_the_straight_line():
    goal = np.array([8.0, 2.0])
    walked = np.array([[0, 0], [4, 2], [8, 2]], dtype=float)
    target = path_target(walked, goal)
    assert target.shape == (PATH_POINTS, 2)
    np.testing.assert_allclose(path_from_output(target, goal), resample_path(walked, PATH_POINTS), atol=1e-5)
    v = state_vector(np.array([1.0, 0.1]), goal, np.zeros((0, 2)))
    assert v.shape == (VECTOR_SIZE,) and v.dtype == np.float32
    np.testing.assert_allclose(v[:4], [1.0, 0.1, 0.8, 0.2], atol=1e-6)
    np.testing.assert_allclose(v[4:], 0.0, atol=1e-6)


def test_bc_loss_is_the_two_mses_and_skips_unknown_commands():
    g = torch.Generator().manual_seed(0)
    out = torch.randn(3, BC_OUTPUTS, generator=g)
    path = torch.randn(3, PATH_POINTS, 2, generator=g)
    cmds = torch.randn(3, COMMAND_STEPS, 2, generator=g)
    pred_path, pred_cmd = split_bc_output(out)
    expected = ((pred_path - path) ** 2).mean() + ((pred_cmd - cmds) ** 2).mean()
    torch.testing.assert_close(bc_loss(out, path, cmds), expected)
    cmds[2] = float("nan")  # a track that ends: its commands are not known
    expected = ((pred_path - path) ** 2).mean() + ((pred_cmd[:2] - cmds[:2]) ** 2).mean()
    torch.testing.assert_close(bc_loss(out, path, cmds), expected)
    with pytest.raises(ValueError, match="bc_loss wants"):
        bc_loss(out[:, :10], path, cmds)


def test_gate_loss_is_binary_cross_entropy_and_labels_follow_epsilon():
    logits, labels = torch.tensor([0.0, 2.0, -1.0]), torch.tensor([1.0, 0.0, 0.0])
    p = torch.sigmoid(logits)
    expected = -(labels * p.log() + (1 - labels) * (1 - p).log()).mean()
    torch.testing.assert_close(gate_loss(logits, labels), expected)
    np.testing.assert_array_equal(compliant_labels(np.array([0.2, 1.0, 1.01, np.inf])), [1, 1, 0, 0])
    np.testing.assert_array_equal(hybrid_choice(np.array([0.2, 0.5, 0.9])), [False, True, True])


def _states(n: int, seed: int):
    """Synthetic states: a person stands 3 m ahead, offset to one side; the demonstrator bends 1 m away
    from them (to the other side) on the way to a goal 8 m straight ahead."""
    rng = np.random.default_rng(seed)
    side = rng.choice([-1.0, 1.0], n)
    rasters = np.zeros((n, CHANNELS, RASTER_CELLS, RASTER_CELLS), np.uint8)
    paths, vectors = [], []
    goal = np.array([8.0, 0.0])
    for i in range(n):
        r, c = _cell(3.0 + rng.uniform(-0.3, 0.3), 0.4 * side[i])
        rasters[i, :, r - 1:r + 2, c - 1:c + 2] = 1
        walked = np.array([[0, 0], [3.0, -1.0 * side[i]], [8, 0]])
        paths.append(path_target(walked, goal))
        vectors.append(state_vector(np.array([1.0, 0.0]), goal, np.zeros((0, 2))))
    cmds = np.stack([command_target(np.tile([1.2, 0.1 * s], (COMMAND_STEPS, 1)), np.array([1.0, 0.0])) for s in side])
    return rasters, np.array(vectors), np.array(paths), cmds, side


def test_the_bc_planner_learns_to_pass_on_the_far_side_of_people_it_has_not_seen():
    rasters, vectors, paths, cmds, _ = _states(256, seed=0)
    net, record = train_bc(rasters, vectors, paths, cmds, NetTraining(epochs=24, batch_size=32, width=8))
    assert record.loss[-1] < record.loss[0] / 3 and record.kept_epoch == 24 and not record.validation_loss
    t_r, t_v, _, _, side = _states(64, seed=1)  # held-out states: other people, other offsets
    offsets, changes = split_bc_output(torch.from_numpy(predict(net, t_r, t_v)))
    turn = np.array([commands_from_output(c.numpy(), np.array([1.0, 0.0]))[0, 1] for c in changes])
    assert np.mean(np.sign(turn) == side) >= 0.95
    lateral = np.array([path_from_output(o.numpy(), np.array([8.0, 0.0]))[PATH_POINTS * 3 // 8, 1] for o in offsets])
    assert np.mean(np.sign(lateral) == -side) >= 0.95  # away from the person
    again, _ = train_bc(rasters, vectors, paths, cmds, NetTraining(epochs=24, batch_size=32, width=8))
    np.testing.assert_array_equal(predict(again, t_r, t_v), predict(net, t_r, t_v))  # seeded


def test_training_refuses_inputs_it_cannot_use():
    rasters, vectors, paths, cmds, _ = _states(8, seed=0)
    small = NetTraining(epochs=1, width=8)
    with pytest.raises(ValueError, match="no training states"):
        train_bc(rasters[:0], vectors[:0], paths[:0], cmds[:0], small)
    bad = vectors.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        train_bc(rasters, bad, paths, cmds, small)
    with pytest.raises(ValueError, match="rasters must be"):
        train_gate(rasters[:, :2], vectors, np.ones(8, np.float32), small)
    with pytest.raises(ValueError, match="0/1 label"):
        train_gate(rasters, vectors, np.full(8, 0.5, np.float32), small)
    gate, _ = train_gate(rasters, vectors, (np.arange(8) % 2).astype(np.float32), small)
    assert predict(gate, rasters, vectors).shape == (8, 1)
    with pytest.raises(ValueError, match="validation must be"):
        train_bc(rasters, vectors, paths, cmds, small, validation=(rasters, vectors, paths))
    with pytest.raises(ValueError, match="0/1 label"):
        train_gate(rasters, vectors, np.ones(8, np.float32), small, validation=(rasters, vectors, np.full(8, 2.0)))


def test_training_keeps_the_epoch_best_on_held_out_states():
    """A gate asked to learn labels that are noise memorises its training states; on held-out states its loss
    then rises, and the kept network is the epoch where the held-out loss was lowest, not the last."""
    rasters, vectors, _, _, _ = _states(96, seed=0)
    noise = np.random.default_rng(3).integers(0, 2, 96).astype(np.float32)
    v_r, v_v, _, _, _ = _states(64, seed=1)
    v_labels = np.random.default_rng(4).integers(0, 2, 64).astype(np.float32)
    config = NetTraining(epochs=12, batch_size=16, width=8, lr=3e-3)
    gate, record = train_gate(rasters, vectors, noise, config, validation=(v_r, v_v, v_labels))
    assert len(record.validation_loss) == 12 and record.loss[-1] < record.loss[0]
    best = int(np.argmin(record.validation_loss))
    assert record.kept_epoch == best + 1 and record.validation_loss[-1] > record.validation_loss[best]
    kept = gate_loss(torch.from_numpy(predict(gate, v_r, v_v)), torch.from_numpy(v_labels))
    assert float(kept) == pytest.approx(record.validation_loss[best], rel=1e-4)


def test_the_threshold_hands_each_state_to_the_branch_that_was_compliant_there():
    # C was compliant on the states the gate is sure of, L on the rest: the best threshold splits them.
    p = np.array([0.95, 0.9, 0.8, 0.6, 0.55, 0.3, 0.1])
    c_ok = np.array([1, 1, 1, 0, 0, 0, 0], bool)
    l_ok = np.array([0, 1, 0, 1, 1, 1, 0], bool)
    t = choose_threshold(p, c_ok, l_ok)
    assert 0.6 < t <= 0.8
    assert np.where(hybrid_choice(p, t), c_ok, l_ok).mean() == pytest.approx(6 / 7)
    # L compliant everywhere C is: the threshold rises above every probability (L always), ties to C otherwise.
    assert choose_threshold(p, np.zeros(7, bool), np.ones(7, bool)) > 1.0
    assert choose_threshold(p, np.ones(7, bool), np.ones(7, bool)) == 0.0
    with pytest.raises(ValueError, match="finite"):
        choose_threshold(np.array([np.nan]), np.ones(1, bool), np.ones(1, bool))
    with pytest.raises(ValueError, match="alike"):
        choose_threshold(p, c_ok[:3], l_ok)


def test_the_hybrid_drives_the_simulated_robot_and_records_which_branch_planned():
    """A hybrid with briefly trained networks (synthetic states; what it learns on real walkers is the
    benchmark's) in the loop of the frontal scenario: it plans every step from the scan and its 2 s of
    history, follows C's plan where its gate says so and its own elsewhere, and keeps off the person."""
    from alignav.models.social_bc import SocialPlanners
    from alignav.sim.people import Crowd
    from alignav.sim.robot import HuskyRobot
    from alignav.sim.scene import Scene
    from alignav.sim.social_drive import drive_among_people
    from alignav.sim.worlds import load_world
    rasters, vectors, paths, cmds, side = _states(64, seed=0)
    small = NetTraining(epochs=4, batch_size=32, width=8)
    bc, _ = train_bc(rasters, vectors, paths, cmds, small)
    gate, _ = train_gate(rasters, vectors, (side > 0).astype(np.float32), small)
    spec = load_world("social_frontal")
    with Scene(spec, seed=0, renderer="tiny", photos=False) as scene:
        robot = HuskyRobot(scene, spec.start.center, np.radians(spec.start.yaw_deg), np.random.default_rng(0))
        crowd = Crowd(scene, np.random.default_rng(0))
        with pytest.raises(ValueError, match="needs the trained bc_dn, gate"):
            drive_among_people(scene, robot, crowd, spec.goal.center, spec.goal.radius_m, "hybrid", timeout_s=1.0)
        run = drive_among_people(scene, robot, crowd, spec.goal.center, spec.goal.radius_m, "hybrid", timeout_s=12.0,
                                 planners=SocialPlanners(bc_dn=bc, gate=gate), settle_s=0.0)
    assert len(run.classical_branch) >= 50 and len(run.plan_ms) == len(run.classical_branch)
    assert 0.0 <= run.measures()["classical_share"] <= 1.0
    assert run.collisions == 0 and np.linalg.norm(run.path[-1, :2] - run.path[0, :2]) > 2.0  # it drove


def test_a_learned_path_through_a_wall_or_beside_a_person_is_not_safe():
    from alignav.models.classical import ClassicalSettings, inflated_costs, obstacle_grid
    from alignav.models.social_bc import path_is_safe
    s = ClassicalSettings(robot_radius_m=0.5)
    straight = np.column_stack([np.linspace(0, 6, 31), np.zeros(31)])
    open_ground = inflated_costs(obstacle_grid(np.zeros((0, 2)), s), s)
    assert path_is_safe(straight, open_ground, np.zeros((0, 4)), s)
    wall = inflated_costs(obstacle_grid(np.column_stack([np.full(21, 2.0), np.linspace(-1, 1, 21)]), s), s)
    assert not path_is_safe(straight, wall, np.zeros((0, 4)), s)
    far_wall = inflated_costs(obstacle_grid(np.column_stack([np.full(21, 5.0), np.linspace(-1, 1, 21)]), s), s)
    assert path_is_safe(straight, far_wall, np.zeros((0, 4)), s)  # beyond the 3 m it checks: the next plan's
    standing = np.array([[2.0, 0.6, 0.0, 0.0]])
    assert not path_is_safe(straight, open_ground, standing, s)
    assert path_is_safe(straight, open_ground, np.array([[2.0, 1.5, 0.0, 0.0]]), s)
    walking_in = np.array([[2.0, 1.5, 0.0, -1.0]])  # 1.5 m aside now, on the path within the second
    assert not path_is_safe(straight, open_ground, walking_in, s)
    assert not path_is_safe(np.zeros((1, 2)), open_ground, np.zeros((0, 4)), s)
