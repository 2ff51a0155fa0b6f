"""Path policies for scenes with two good answers (models.path_policies) and the T-junction they are
measured in (sim.t_junction): the mean-squared-error clone averages the two ways, the mixture and the
diffusion model keep both; the scripted demonstrator does what its mode says."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from alignav.models.path_policies import PATH_STEPS, PathPolicy, sample_paths, train_path_policy
from alignav.models.social_config import NetTraining


def _two_ways(n: int, seed: int):
    """Observations of a person ahead; half the demonstrators bend 1 m left round them, half 1 m right."""
    rng = np.random.default_rng(seed)
    obs = np.column_stack([rng.uniform(2, 3, n), rng.uniform(-0.1, 0.1, n), np.zeros((n, 2))]).astype(np.float32)
    side = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    t = np.linspace(0.25, 4.0, PATH_STEPS)
    paths = np.stack([np.column_stack([t, s * np.sin(np.pi * t / 4.0)]) for s in side]).astype(np.float32)
    return obs, paths


@pytest.fixture(scope="module")
def trained():
    obs, paths = _two_ways(256, seed=0)
    config = NetTraining(epochs=150, batch_size=64, weight_decay=0.0, width=64)
    return {kind: train_path_policy(kind, obs, paths, config)[0] for kind in ("simple_bc", "diffusion")}


def _sides(policy, draws: int = 40) -> np.ndarray:
    obs, _ = _two_ways(draws, seed=1)  # held-out observations
    lateral = [sample_paths(policy, o[None], torch.Generator().manual_seed(k))[0, PATH_STEPS // 2 - 1, 1]
               for k, o in enumerate(obs)]
    return np.array(lateral)


def test_the_mean_squared_error_clone_goes_between_the_two_ways(trained):
    lateral = _sides(trained["simple_bc"])
    assert np.all(np.abs(lateral) < 0.5)  # the mean of +-1 m: straight at the person


def test_the_diffusion_model_keeps_both_ways(trained):
    lateral = _sides(trained["diffusion"])
    left, right = np.mean(lateral > 0.6), np.mean(lateral < -0.6)
    assert left >= 0.2 and right >= 0.2 and left + right >= 0.75, (left, right)


def test_the_mixture_loss_is_the_mixture_negative_log_likelihood():
    """Against torch.distributions (the constant 0.5 log 2 pi per dimension aside). Trained on the two ways, this
    mixture collapses onto one broad component (the thesis's observation of GMM-BC): the benchmark reports it."""
    from torch.distributions import Categorical, Independent, MixtureSameFamily, Normal

    from alignav.models.path_policies import gmm_nll
    obs, paths = _two_ways(8, seed=3)
    policy = PathPolicy("gmm_bc", obs.shape[1], width=32)
    o, p = torch.from_numpy(obs), torch.from_numpy(paths)
    log_w, mean, log_std = policy.gmm(o)
    mixture = MixtureSameFamily(Categorical(logits=log_w), Independent(Normal(mean, log_std.exp()), 1))
    reference = -mixture.log_prob(p.reshape(8, -1) / policy.PATH_SCALE_M).mean() - 0.5 * np.log(2 * np.pi) * 2 * PATH_STEPS
    torch.testing.assert_close(gmm_nll(policy, o, p), reference)


def test_one_draw_gives_one_path_and_bad_input_is_refused(trained):
    obs, paths = _two_ways(4, seed=2)
    a = sample_paths(trained["diffusion"], obs, torch.Generator().manual_seed(5))
    b = sample_paths(trained["diffusion"], obs, torch.Generator().manual_seed(5))
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="kind must be"):
        PathPolicy("transformer", 4)
    with pytest.raises(ValueError, match="want observations"):
        train_path_policy("simple_bc", obs, paths[:, :3])
    bad = obs.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        train_path_policy("gmm_bc", bad, paths)


def test_the_way_through_the_junction_is_read_from_who_crossed_first():
    from alignav.sim.t_junction import run_mode
    robot = np.column_stack([np.linspace(1, 11, 50), np.full(50, 6.0)])
    early = np.column_stack([np.full(50, 6.0), np.linspace(0.6, 11.4, 50) + 3.0])  # crosses before the robot
    late = np.column_stack([np.full(50, 6.0), np.linspace(0.6, 11.4, 50) - 3.0])
    assert run_mode(robot, early) == "yield" and run_mode(robot, late) == "pass"
    assert run_mode(robot[:10], late) == "none"


def test_the_yielding_demonstrator_stops_short_lets_the_person_by_and_goes_on():
    from alignav.sim.t_junction import CROSSING, YIELD_GAP_M, _person_from_obs, drive_junction, expert_command
    run = drive_junction(3, lambda pose, vel, o: expert_command("yield", pose, np.array([11.0, 6.0]),
                                                                _person_from_obs(o, pose)))
    assert run.mode == "yield" and run.collisions == 0 and run.reached
    waited = run.robot[np.argmin(np.abs(run.person[:, 1] - CROSSING[1])), 0]  # where it was as they crossed
    assert waited < CROSSING[0] - YIELD_GAP_M + 0.2


@pytest.mark.slow  # two runs in the simulator
def test_the_junction_demonstrations_part_two_ways_from_one_start():
    # Each pair is one start, demonstrated both ways: the two ways part from the same state, so a policy
    # cannot tell them apart by where it started (it must model both).
    from alignav.sim.t_junction import demonstrations
    obs, paths, modes = demonstrations(2)
    assert modes == ["yield", "pass"]
    assert int(np.all(obs == obs[0], axis=1).sum()) == 2  # the first state of each run, and only those
    firsts = np.flatnonzero(np.all(obs == obs[0], axis=1))
    assert paths[firsts[0], -1, 0] < paths[firsts[1], -1, 0] - 0.5  # from it, the yielding run goes less far
