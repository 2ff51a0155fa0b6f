"""The hybrid from demonstrations (models.social_training) to a live step (models.social_step): trained on a small
crowd of walkers that swerve round each other (what it learns on ETH/UCY is the benchmark's), saved and loaded,
and planning."""

from __future__ import annotations

import numpy as np
import pytest

from alignav.models.classical import ClassicalSettings
from alignav.models.social import demonstrations_from_tracks
from alignav.models.social_bc import path_is_safe, predict
from alignav.models.social_config import NetTraining
from alignav.models.social_features import CHANNELS, RASTER_CELLS, VECTOR_SIZE
from alignav.models.social_step import PERSON_CLEARANCE_M, ScanHistory, hybrid_step, person_clearance
from alignav.models.social_training import (
    planners_checkpoint,
    planners_from_checkpoint,
    train_hybrid,
    validation_people,
)

SMALL = NetTraining(epochs=2, batch_size=32, width=8)


def _crowd(people: int = 6, seed: int = 0):
    """People walking across a plaza in both directions at 0.4 s steps, each swerving round the one before."""
    rng = np.random.default_rng(seed)
    t = np.arange(34) * 0.4
    tracks = []
    for k in range(people):
        direction = 1.0 if k % 2 else -1.0
        x = 10.0 - direction * 8.0 + direction * 1.3 * t
        y = 3.0 + 0.6 * k + rng.normal(0, 0.05) + 0.8 * np.exp(-((x - 10.0) / 2.0) ** 2) * direction
        tracks.append((k, t, np.column_stack([x, y])))
    return demonstrations_from_tracks("plaza", tracks, 0.4)


def test_held_out_people_are_whole_tracks_seeded():
    people = np.array(["a/1", "a/1", "a/2", "b/1", "b/1", "b/2", "b/3"])
    held = validation_people(people, share=0.3)
    assert held.any() and not held.all()
    for name in np.unique(people):
        assert len(set(held[people == name])) == 1  # a person is held back whole
    np.testing.assert_array_equal(held, validation_people(people, share=0.3))
    assert not validation_people(np.array(["a/1", "a/1"])).any()  # one person: nobody to hold back


def test_the_hybrid_trains_from_walkers_saves_and_plans_a_step():
    demos = _crowd()
    planners, metrics = train_hybrid(demos, config=SMALL)
    assert metrics["states"] == len(demos) and 0 < metrics["validation_states"] < len(demos)
    assert 0.0 < metrics["non_compliant_share"] < 1.0 and 0.0 <= metrics["threshold"] <= 1.0 + 1e-9
    assert {"bc_dn", "gate"} == set(metrics["networks"]) and metrics["networks"]["gate"]["kept_epoch"] >= 1
    saved = planners_checkpoint(planners, SMALL.width)
    loaded = planners_from_checkpoint(saved)
    assert loaded.gate_threshold == planners.gate_threshold
    r = np.zeros((2, CHANNELS, RASTER_CELLS, RASTER_CELLS), np.uint8)
    v = np.zeros((2, VECTOR_SIZE), np.float32)
    np.testing.assert_array_equal(predict(loaded.gate, r, v), predict(planners.gate, r, v))
    with pytest.raises(ValueError, match="not a hybrid planner checkpoint"):
        planners_from_checkpoint({"width": 8, "bc_dn": {}, "gate": {}})

    settings = ClassicalSettings(robot_radius_m=0.5, inflation_m=1.0, cost_scaling_per_m=4.0)
    history = ScanHistory()
    wall = np.column_stack([np.linspace(-2, 8, 60), np.full(60, 2.5)])  # a wall along the left
    for k in range(6):
        history.add(0.5 * k, wall, (0.5 * k * 0.5, 0.0, 0.0))
    pose = (1.25, 0.0, 0.0)
    past, past_pose = history.before(2.5, pose)
    step = hybrid_step(loaded, wall, past, past_pose, (0.5, 0.0), np.array([8.0, 0.0]), settings)
    assert step.branch in ("classical", "learned") and 0.0 <= step.p_compliant <= 1.0
    assert len(step.plan) >= 2 and np.isfinite(step.plan).all() and len(step.classical_plan) >= 2
    # A person standing on the path ahead: L's path is vetoed where L was chosen, so C's is followed.
    loaded.gate_threshold = 2.0  # the gate never picks C: every step is L's unless vetoed
    blocked = hybrid_step(loaded, wall, past, past_pose, (0.5, 0.0), np.array([8.0, 0.0]), settings,
                          np.array([[1.5, 0.0, 0.0, 0.0]]))
    assert blocked.vetoed and blocked.branch == "classical"
    assert np.min(np.linalg.norm(blocked.plan - [1.5, 0.0], axis=1)) >= PERSON_CLEARANCE_M - settings.resolution_m
    free = hybrid_step(loaded, wall, past, past_pose, (0.5, 0.0), np.array([8.0, 0.0]), settings)
    # Whichever branch it ended on (L's path, or C's where L's ran into the wall), what is followed is safe.
    assert free.branch == ("classical" if free.vetoed else "learned")
    assert path_is_safe(free.plan, free.cost, np.zeros((0, 4)), settings)
    # Among tracked people the robot follows a costmap with their social layer and, lethal, their bodies with
    # the chassis's clearance round them; C's plan then goes round them.
    aside = np.array([[3.0, 0.3, 0.0, 0.0]])
    round_them = hybrid_step(loaded, wall, past, past_pose, (0.5, 0.0), np.array([8.0, 0.0]), settings, aside)
    if round_them.branch == "classical":  # vetoed: C's plan round them
        assert round_them.vetoed
        assert np.min(np.linalg.norm(round_them.plan - aside[0, :2], axis=1)) >= PERSON_CLEARANCE_M - settings.resolution_m
    else:  # L's path kept its distance from them
        assert path_is_safe(round_them.plan, round_them.cost, aside, settings)
    assert not np.isfinite(round_them.cost[person_clearance(aside, settings)]).any()
    assert np.isfinite(free.cost[person_clearance(aside, settings)]).all()


def test_the_clearance_covers_where_people_walk_to_and_never_the_robot():
    s = ClassicalSettings()
    n = s.half_size_m / s.resolution_m
    def cell(x: float, y: float) -> tuple[int, int]:
        return int(y / s.resolution_m + n), int(x / s.resolution_m + n)
    walker = np.array([[4.0, 2.0, 0.0, -1.2]])  # 4 m ahead on the left, crossing at 1.2 m/s
    lethal = person_clearance(walker, s, 0.9, ahead_s=(0.0, 0.5, 1.0))
    assert lethal[cell(4.0, 2.0)] and lethal[cell(4.0, 0.8)]  # where they are and where they are in 1 s
    assert not lethal[cell(4.0, -0.6)]  # 1.4 m past their 1 s position
    assert not person_clearance(walker, s, 0.9, ahead_s=(0.0,))[cell(4.0, 0.8)]  # the present alone
    close = np.array([[0.5, 0.0, -1.0, 0.0]])  # within the clearance of the robot, walking into it
    near = person_clearance(close, s, 0.9)
    assert not near[cell(0.0, 0.0)] and near[cell(0.45, 0.0)]  # the robot's own cell stays free: it can plan away
    assert not person_clearance(np.zeros((0, 4)), s).any()


def test_training_refuses_demonstrations_it_cannot_learn_from():
    demos = _crowd()
    with pytest.raises(ValueError, match="no demonstration states"):
        train_hybrid(demos.select(np.zeros(0, np.int64)), config=SMALL)
    nan_velocity = demos.select(np.arange(len(demos)))
    nan_velocity.velocity[0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        train_hybrid(nan_velocity, config=SMALL)
