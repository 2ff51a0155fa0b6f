"""MEDIRL's pieces against their definitions: the soft values' gradient is what the training applies
(mu_demo - E[mu]), visitation conserves the robot's one unit of mass, A* finds the cheapest path, and a
residual cost learnt from demonstrators who keep their distance keeps a planned path away on states it
was not trained on."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from alignav.models.medirl import (
    MOVE_LENGTHS,
    MOVES,
    STEP_COST,
    astar,
    base_costs,
    cell_of,
    demo_visitation,
    expected_visitation,
    goal_cell,
    medirl_costs,
    medirl_plan,
    medirl_surrogate,
    path_nll,
    soft_value_iteration,
    train_medirl,
)
from alignav.models.social_config import NetTraining
from alignav.models.social_features import CHANNELS, RASTER_CELLS

START = torch.tensor(cell_of(np.zeros((1, 2)))[0])[None]


def test_the_training_gradient_is_the_gradient_of_the_demonstrations_likelihood():
    rng = np.random.default_rng(0)
    cost = torch.tensor(STEP_COST + rng.uniform(0, 2, (1, RASTER_CELLS, RASTER_CELLS)), dtype=torch.float64,
                        requires_grad=True)
    goal = torch.tensor(goal_cell(np.array([6.0, 2.0])))[None]
    mu_demo = torch.from_numpy(demo_visitation(np.array([[0, 0], [3, 2], [6, 2]]))).double()[None]
    v, q = soft_value_iteration(cost, goal)
    nll = path_nll(cost, v, mu_demo, START).sum()
    (autograd,) = torch.autograd.grad(nll, cost)
    with torch.no_grad():
        v, q = soft_value_iteration(cost, goal)
        mu = expected_visitation(v, q, START, goal)
    c = cost.detach().clone().requires_grad_(True)
    (surrogate,) = torch.autograd.grad(medirl_surrogate(c, mu_demo, mu), c)
    torch.testing.assert_close(surrogate, autograd, atol=1e-5, rtol=1e-4)
    assert float(nll.detach()) > 0.0


def test_the_robot_walks_one_unit_of_mass_to_the_goal():
    cost = torch.full((1, RASTER_CELLS, RASTER_CELLS), STEP_COST)
    goal = torch.tensor(goal_cell(np.array([8.0, 0.0])))[None]
    v, q = soft_value_iteration(cost, goal)
    mu = expected_visitation(v, q, START, goal)
    # Every path ends in the goal once: its entries weigh one step's length each (1 or sqrt 2).
    assert 1.0 <= float(mu[0, goal[0, 0], goal[0, 1]]) <= 2 ** 0.5
    straight = float(goal[0, 1] - START[0, 1])
    assert straight <= float(mu.sum()) < 1.3 * straight  # on free ground, close to the straight line
    assert float(v[0, START[0, 0], START[0, 1]]) <= -STEP_COST * straight + 1e-3 + np.log(1e6)


def _dijkstra_cost(cost: np.ndarray, start, goal) -> float:
    n = cost.shape[0]
    idx = np.arange(n * n).reshape(n, n)
    src, dst, w = [], [], []
    for (dr, dc), length in zip(MOVES, MOVE_LENGTHS.tolist()):
        for r in range(max(0, -dr), n - max(0, dr)):
            for c in range(max(0, -dc), n - max(0, dc)):
                src.append(idx[r, c])
                dst.append(idx[r + dr, c + dc])
                w.append(length * cost[r + dr, c + dc])
    graph = coo_matrix((w, (src, dst)), shape=(n * n, n * n)).tocsr()
    return float(dijkstra(graph, directed=True, indices=idx[start])[idx[goal]])


def test_astar_finds_the_cheapest_way_round_a_wall():
    cost = np.full((RASTER_CELLS, RASTER_CELLS), STEP_COST)
    cost[20:44, 40] = 80.0  # a wall across the way, open above and below
    start, goal = tuple(cell_of(np.zeros((1, 2)))[0]), tuple(goal_cell(np.array([6.0, 0.0])))
    path = astar(cost, np.array(start), np.array(goal))
    assert tuple(path[0]) == start and tuple(path[-1]) == goal
    assert np.abs(np.diff(path, axis=0)).max() == 1  # 8-connected steps
    assert not any(tuple(p) in {(r, 40) for r in range(20, 44)} for p in path)
    along = sum(float(np.hypot(*(b - a))) * cost[tuple(b)] for a, b in zip(path[:-1], path[1:]))
    assert along == pytest.approx(_dijkstra_cost(cost, start, goal), rel=1e-6)
    metres = medirl_plan(cost, np.array([6.0, 0.0]))
    assert metres[0] == pytest.approx([0, 0]) and metres[-1] == pytest.approx([6, 0])


def test_refusals():
    with pytest.raises(ValueError, match="no training states"):
        train_medirl(np.zeros((0, CHANNELS, RASTER_CELLS, RASTER_CELLS), np.uint8), np.zeros((0, 64, 64), np.float32),
                     np.zeros((0, 2), np.int64), np.zeros((0, 64, 64), np.float32))
    with pytest.raises(ValueError, match="must be"):
        train_medirl(np.zeros((2, CHANNELS, RASTER_CELLS, RASTER_CELLS), np.uint8), np.zeros((2, 8, 8), np.float32),
                     np.zeros((2, 2), np.int64), np.zeros((2, 64, 64), np.float32))


def _keep_away_states(n: int, seed: int):
    """A person stands on the straight way to a goal 8 m ahead (at 3 to 5 m, a little to one side); the
    demonstrator passes them 1.5 m off on the far side. C's base costs only inflate 0.55 m round them."""
    rng = np.random.default_rng(seed)
    rasters = np.zeros((n, CHANNELS, RASTER_CELLS, RASTER_CELLS), np.uint8)
    base, goals, mu, people = [], [], [], []
    for i in range(n):
        x, y = rng.uniform(3.0, 5.0), rng.choice([-0.3, 0.3])
        r, c = cell_of(np.array([[x, y]]))[0]
        rasters[i, :, r, c] = 1
        base.append(base_costs(rasters[i, 0] > 0))
        goals.append(goal_cell(np.array([8.0, 0.0])))
        mu.append(demo_visitation(np.array([[0, 0], [x - 1.5, -np.sign(y) * 1.5], [x + 1.5, -np.sign(y) * 1.5], [8, 0]])))
        people.append((x, y))
    return rasters, np.array(base), np.array(goals), np.array(mu), np.array(people)


def test_a_residual_learnt_from_people_who_keep_their_distance_keeps_the_plan_away():
    rasters, base, goals, mu, _ = _keep_away_states(32, seed=0)
    net, history = train_medirl(rasters, base, goals, mu, NetTraining(epochs=5, batch_size=8, lr=1e-2, weight_decay=0.0, width=8))
    assert history[-1] < history[0]  # the demonstrations became more likely
    t_rasters, t_base, _, _, people = _keep_away_states(16, seed=1)  # held out: other places
    learned = medirl_costs(net, t_rasters, t_base)

    def clearance(cost, person):
        plan = medirl_plan(cost, np.array([8.0, 0.0]))
        return float(np.min(np.linalg.norm(plan - person, axis=1)))
    with_residual = [clearance(c, p) for c, p in zip(learned, people)]
    base_only = [clearance(c, p) for c, p in zip(t_base, people)]
    assert np.median(with_residual) > np.median(base_only) + 0.3
