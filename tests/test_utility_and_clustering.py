import numpy as np
import pytest

from alignav.models.clustering import matched_accuracy, select_k
from alignav.models.utility import (
    RankingError,
    UtilityConfig,
    cost_from_utility,
    fit_utility,
    utility_of,
    validate_ranking,
)

from .conftest import run_cli


@pytest.mark.parametrize("ranking, words", [
    ([[2], [0, 7], [1]], "unknown cluster(s) [7]"),
    ([[2], [0], [1], [0, 3]], "repeated cluster(s) [0]"),
    ([[2], [0]], "missing cluster(s) [1, 3]"),
    ([], "non-empty"),
    ([["a"], [0, 1, 2, 3]], "integers"),
    ([[2], [], [0, 1, 3]], "empty"),
])
def test_bad_rankings_are_refused(ranking, words):
    with pytest.raises(RankingError) as err:
        validate_ranking(ranking, [0, 1, 2, 3])
    assert words in str(err.value)


def test_good_ranking_with_ties():
    assert validate_ranking([[2], [0, 3], [1]], [0, 1, 2, 3]) == [[2], [0, 3], [1]]
    assert validate_ranking([2, [0, 3], 1], [0, 1, 2, 3]) == [[2], [0, 3], [1]]


@pytest.mark.parametrize("loss", ["margin", "bradley_terry"])
def test_utility_orders_held_out_points_as_ranked(loss):
    rng = np.random.default_rng(0)
    centres = rng.normal(size=(4, 8)) * 3
    labels = np.repeat(np.arange(4), 60)
    z = centres[labels] + rng.normal(size=(240, 8))
    groups = [[2], [0, 3], [1]]
    model, history = fit_utility(z, labels, groups, UtilityConfig(loss=loss, steps=300))
    assert history[-1] < history[0]
    held_labels = np.repeat(np.arange(4), 30)
    held = centres[held_labels] + rng.normal(size=(120, 8))
    u = utility_of(model, held)
    assert np.all(u >= 0)
    cost = {c: cost_from_utility(u[held_labels == c]).mean() for c in range(4)}
    assert cost[2] < min(cost[0], cost[3]) and max(cost[0], cost[3]) < cost[1]
    assert abs(cost[0] - cost[3]) < 0.5 * (cost[1] - cost[2])  # ties within a small margin


def test_select_k_and_matched_accuracy():
    rng = np.random.default_rng(1)
    z = np.concatenate([rng.normal(loc=c, size=(50, 2)) for c in ([0, 0], [8, 0], [0, 8])])
    tags = np.repeat(np.array(["a", "b", "c"]), 50)
    result = select_k(z, k_max=6)
    assert result.k == 3
    assert matched_accuracy(result.labels, tags) == 1.0
    assert matched_accuracy(np.zeros(150, int), tags) == pytest.approx(1 / 3)


def test_cli_rejects_a_ranking_that_is_not_json(tmp_path):
    r = run_cli("utility", str(tmp_path), "--ranking", "[[2], [0")
    assert r.returncode == 2 and "not JSON" in r.stderr


def test_calibrated_cost_is_the_rescaled_cost_and_survives_large_utilities():
    from alignav.models.utility import calibrated_cost
    u = np.array([0.5, 1.0, 2.0, 3.0, 5.0])
    best, worst = np.exp(-3.0), np.exp(-1.0)  # best-ranked terrain has the higher utility
    reference = np.clip((np.exp(-u) - best) / (worst - best), 0, 1)
    assert np.allclose(calibrated_cost(u, best, worst), reference, atol=1e-6)
    # The same utilities shifted by 20 (as a short training can leave them): costs near 1e-10, same answer.
    # A fixed floor on C_worst - C_best (as once here) made this all zeros.
    assert np.allclose(calibrated_cost(u + 20.0, best * np.exp(-20.0), worst * np.exp(-20.0)), reference, atol=1e-5)
    assert np.all(calibrated_cost(u, best, best) == 0)  # everything tied: nothing is costly
    with pytest.raises(ValueError, match="positive"):
        calibrated_cost(u, 0.0, worst)


def test_rank_calibration_gives_each_rank_its_place():
    from alignav.models.utility import calibrated_cost, group_costs, rank_calibrated_cost
    u = np.linspace(-1.0, 6.0, 57)
    # Two groups: the plain rescaling of C between the best and worst groups' means.
    two = (np.exp(-3.0), np.exp(-1.0))
    assert np.allclose(rank_calibrated_cost(u, two), calibrated_cost(u, *two), atol=1e-6)
    # Three groups with PATERN-'s utilities: exp(-u) rescaled end to end leaves the middle rank at 0.16;
    # calibrated, each group's mean lands on rank / 2, and the cost rises monotonically with C.
    knots = tuple(np.exp(-np.array([3.48, 2.09, 0.50])))
    assert calibrated_cost(np.array([2.09]), knots[0], knots[-1])[0] < 0.2
    assert np.allclose(rank_calibrated_cost(np.array([3.48, 2.09, 0.50]), knots), [0.0, 0.5, 1.0], atol=1e-6)
    costs = rank_calibrated_cost(u, knots)
    assert np.all(np.diff(costs) <= 1e-7) and costs[0] == 1.0 and costs[-1] == 0.0  # u grows: cost falls
    # Large utilities (C near 1e-10) give the same answer, without cancellation.
    assert np.allclose(rank_calibrated_cost(u + 20.0, tuple(np.array(knots) * np.exp(-20.0))), costs, atol=1e-5)
    # Groups out of order on average are made monotone; groups tied on average make a step.
    assert np.allclose(rank_calibrated_cost(np.array([3.48, 0.3]), (knots[0], knots[2], knots[1])), [0.0, 1.0])
    step = rank_calibrated_cost(np.array([4.0, 1.5, 1.0, 0.0]), (np.exp(-3.0), np.exp(-1.5), np.exp(-1.5)))
    assert np.allclose(step, [0.0, 0.5, 1.0, 1.0])
    assert np.all(rank_calibrated_cost(u, (0.2,)) == 0) and np.all(rank_calibrated_cost(u, (0.2, 0.2)) == 0)
    with pytest.raises(ValueError, match="positive"):
        rank_calibrated_cost(u, (0.0, 0.5))
    # group_costs: the mean C of each group's samples, best first, groups without samples skipped.
    labels = np.array([0, 0, 1, 2])
    assert np.allclose(group_costs(np.array([1.0, 3.0, 0.0, 2.0]), labels, [[0], [3], [2], [1]]),
                       [(np.exp(-1) + np.exp(-3)) / 2, np.exp(-2.0), np.exp(0.0)])
