"""MEDIRL: a residual social costmap learned by maximum-entropy deep inverse reinforcement learning
(Wulfmeier, Ondruska and Posner 2015; the dissertation's chapter 6 names it as future work).

On the rasters' grid (``models.social_features``: 64 x 64 cells of 0.3125 m round the robot, 8-connected
moves), a step into cell s' costs its length (cells) x c(s'), with

    c = base + residual,  base = STEP_COST x (1 + cost_weight x inflation), residual = f_theta(rasters) >= -RESIDUAL_FLOOR

(inflation: C's, of the laser's hits). STEP_COST sets the distribution's temperature: below about log 8
per step, the number of 8-connected paths grows faster than their cost and the soft values diverge.
The residual may lower free ground by up to RESIDUAL_FLOOR (so every step still costs MIN_STEP_COST): a
residual that could only add cost was pushed to zero everywhere at once, because the demonstrations'
detours are longer than the expected path and the first thing the likelihood asks is cheaper length.

f_theta is a fully convolutional network (dilated 3 x 3 convolutions, softplus output). Training makes the
demonstrated paths likely under the maximum-entropy path distribution P(path) ~ exp(-cost(path)):

1. ``soft_value_iteration``: V(goal) = 0, V(s) = logsumexp_a [-len_a c(s + a) + V(s + a)] (the forward pass
   of the thesis's description: value iteration);
2. ``expected_visitation``: from the robot's cell, the policy pi(a|s) = exp(Q(s, a) - V(s)) propagated until
   the goal absorbs it: E[mu], the expected (length-weighted) entries of each cell;
3. the gradient of the negative log-likelihood with respect to c is mu_demo - E[mu] (backward: into
   f_theta through ``medirl_surrogate``); the likelihood itself is reported (``path_nll``).

Planning (``medirl_plan``): A* (``astar``: 8-connected, the straight-line distance to the goal as its
heuristic, admissible because every step costs at least its length) on base + residual.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable

import cv2
import numpy as np
import torch
from torch import Tensor, nn

from .classical import ClassicalSettings, inflated_costs
from .social import densify
from .social_config import MEDIRL_TRAINING, NetTraining
from .social_features import CHANNELS, RASTER_CELLS, RASTER_HALF_M, raster_cells

CELL_M = 2 * RASTER_HALF_M / RASTER_CELLS
MOVES = ((0, 1), (1, 0), (0, -1), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1))  # (row, col) steps
MOVE_LENGTHS = torch.tensor([float(np.hypot(dr, dc)) for dr, dc in MOVES])
STEP_COST = 4.0  # per cell length on free ground
RESIDUAL_FLOOR = 1.5
MIN_STEP_COST = STEP_COST - RESIDUAL_FLOOR  # above log 8
LETHAL_STEP_COST = 20.0 * STEP_COST  # into a laser hit (a finite stand-in for infinity: the recursion stays finite)
UNREACHED = -1e4  # V of a cell the iterations have not yet connected to the goal
# Inflation on the coarse grid: a person's body and inflation radius (models.social_training.PERSON_PLANNING's).
COARSE_INFLATION = ClassicalSettings(robot_radius_m=0.25, inflation_m=0.55, resolution_m=CELL_M, cost_scaling_per_m=4.0)


def cell_of(points_xy: np.ndarray) -> np.ndarray:
    """Grid cells ``[M, 2]`` (row = y, column = x) of ego-frame points (m), clipped onto the grid."""
    return np.clip(raster_cells(points_xy), 0, RASTER_CELLS - 1)


def point_of(rc: np.ndarray) -> np.ndarray:
    """Centres (m, ego frame) of cells ``[M, 2]``."""
    return (np.asarray(rc, dtype=np.float64)[:, ::-1] + 0.5) * CELL_M - RASTER_HALF_M


def base_costs(hits: np.ndarray, settings: ClassicalSettings = COARSE_INFLATION) -> np.ndarray:
    """float32 ``[CELLS, CELLS]`` per-length step cost from a raster of hits: STEP_COST x (1 + cost_weight x
    inflation), LETHAL_STEP_COST on and round the hits."""
    inflation = inflated_costs(np.asarray(hits, bool), settings)
    return np.where(np.isfinite(inflation), STEP_COST * (1.0 + settings.cost_weight * inflation),
                    LETHAL_STEP_COST).astype(np.float32)


def demo_visitation(path_xy: np.ndarray) -> np.ndarray:
    """float32 ``[CELLS, CELLS]``: the demonstrated path's length-weighted entries of each cell (its cells in
    order, consecutive repeats dropped, joined by 8-connected steps)."""
    dense = densify(path_xy, CELL_M / 4)  # points every quarter cell, so that no cell on the way is skipped
    cells = cell_of(dense)
    out = np.zeros((RASTER_CELLS, RASTER_CELLS), np.float32)
    prev = cells[0]
    for rc in cells[1:]:
        while not np.array_equal(rc, prev):  # walk there a neighbour at a time
            step = np.sign(rc - prev)
            prev = prev + step
            out[prev[0], prev[1]] += float(np.hypot(*step))
    return out


def _shifted(x: Tensor, dr: int, dc: int, fill: float) -> Tensor:
    """``x[..., r + dr, c + dc]`` at every (r, c) of ``[B, H, W]``, ``fill`` off the grid."""
    h, w = x.shape[-2:]
    pad = nn.functional.pad(x, (1, 1, 1, 1), value=fill)
    return pad[..., 1 + dr:1 + dr + h, 1 + dc:1 + dc + w]


def soft_value_iteration(cost: Tensor, goal_rc: Tensor, iterations: int = 2 * RASTER_CELLS) -> tuple[Tensor, Tensor]:
    """V ``[B, H, W]`` and Q ``[B, 8, H, W]`` of the maximum-entropy path distribution to each goal cell
    (``goal_rc`` ``[B, 2]``), a step into s' costing its length x ``cost[s']``."""
    b, h, w = cost.shape
    goal = torch.zeros(b, h, w, dtype=torch.bool)
    goal[torch.arange(b), goal_rc[:, 0], goal_rc[:, 1]] = True
    step = torch.stack([-MOVE_LENGTHS[k] * _shifted(cost, dr, dc, LETHAL_STEP_COST) for k, (dr, dc) in enumerate(MOVES)], 1)
    v = torch.where(goal, 0.0, torch.full_like(cost, UNREACHED))
    q = step
    for _ in range(iterations):
        q = step + torch.stack([_shifted(v, dr, dc, UNREACHED) for dr, dc in MOVES], 1)
        v_new = torch.where(goal, 0.0, torch.logsumexp(q, 1).clamp(min=UNREACHED))
        if torch.equal(v_new, v):
            break
        v = v_new
    return v, q


def expected_visitation(v: Tensor, q: Tensor, start_rc: Tensor, goal_rc: Tensor, steps: int = 2 * RASTER_CELLS
                        ) -> Tensor:
    """E[mu] ``[B, H, W]``: expected length-weighted entries of each cell by paths from ``start_rc`` drawn from
    pi(a|s) = exp(Q - V), until the goal absorbs them (or ``steps`` steps)."""
    b, h, w = v.shape
    policy = torch.exp(q - v[:, None]).nan_to_num(0.0)
    d = torch.zeros(b, h, w)
    d[torch.arange(b), start_rc[:, 0], start_rc[:, 1]] = 1.0
    goal = torch.zeros(b, h, w, dtype=torch.bool)
    goal[torch.arange(b), goal_rc[:, 0], goal_rc[:, 1]] = True
    mu = torch.zeros(b, h, w)
    for _ in range(steps):
        # The mass at s that takes move k lands at s + move k.
        landed = [_shifted(d * policy[:, k], -dr, -dc, 0.0) for k, (dr, dc) in enumerate(MOVES)]
        mu = mu + sum(m * length for m, length in zip(landed, MOVE_LENGTHS))
        d = torch.where(goal, 0.0, sum(landed))  # what the goal absorbs walks no further
        if float(d.sum()) < 1e-6 * b:
            break
    return mu


def medirl_surrogate(cost: Tensor, mu_demo: Tensor, mu_expected: Tensor) -> Tensor:
    """A scalar whose gradient with respect to ``cost`` is (mu_demo - E[mu]) / B: the gradient of the
    demonstrations' mean negative log-likelihood (E[mu] held fixed, as it is the derivative of log Z)."""
    return ((mu_demo - mu_expected).detach() * cost).sum() / cost.shape[0]


def path_nll(cost: Tensor, v: Tensor, mu_demo: Tensor, start_rc: Tensor) -> Tensor:
    """Per state, -log P(demonstrated path) = its cost + V(start) (V(start) = -log Z)."""
    b = cost.shape[0]
    return (mu_demo * cost).sum((1, 2)) + v[torch.arange(b), start_rc[:, 0], start_rc[:, 1]]


def proximity(hits: Tensor, scale_m: float = 1.0) -> Tensor:
    """exp(-d / scale_m) ``[B, H, W]``, d the distance (m) from each cell to the nearest hit of ``[B, H, W]``
    rasters (0 where there is none): how near a person or a wall is, which a cost round people depends on and
    which a few 3 x 3 layers took long to work out from the hits alone."""
    out = np.zeros(hits.shape, np.float32)
    for k, raster in enumerate(hits.detach().cpu().numpy() > 0):
        if raster.any():
            d = cv2.distanceTransform((~raster).astype(np.uint8), cv2.DIST_L2, 5) * CELL_M
            out[k] = np.exp(-d / scale_m)
    return torch.from_numpy(out)


class CostNet(nn.Module):
    """Fully convolutional: rasters ``[B, CHANNELS, H, W]`` and the base cost ``[B, H, W]`` -> the residual
    ``[B, H, W]`` >= -RESIDUAL_FLOOR (0 at the start: an output of 0 before the softplus)."""

    def __init__(self, width: int = 16):
        super().__init__()
        layers: list[nn.Module] = []
        c_in = CHANNELS + 2
        for dilation in (1, 2, 4, 8, 1):
            layers += [nn.Conv2d(c_in, width, 3, padding=dilation, dilation=dilation), nn.ReLU()]
            c_in = width
        self.body = nn.Sequential(*layers, nn.Conv2d(width, 1, 1))

    def forward(self, rasters: Tensor, base: Tensor) -> Tensor:
        x = torch.cat([rasters, (base[:, None] - STEP_COST) / LETHAL_STEP_COST, proximity(rasters[:, 0])[:, None]], 1)
        shift = float(np.log(np.expm1(RESIDUAL_FLOOR)))  # softplus(shift) = RESIDUAL_FLOOR
        return nn.functional.softplus(self.body(x)[:, 0] + shift) - RESIDUAL_FLOOR


def goal_cell(goal_xy: np.ndarray) -> np.ndarray:
    """The goal's cell (a goal off the grid brought onto it along the line to it)."""
    g = np.asarray(goal_xy, dtype=np.float64).reshape(2)
    limit = RASTER_HALF_M - CELL_M
    if np.abs(g).max() > limit:
        g = g * limit / np.abs(g).max()
    return cell_of(g[None])[0]


def train_medirl(rasters: np.ndarray, base: np.ndarray, goals_rc: np.ndarray, demo_mu: np.ndarray,
                 config: NetTraining = MEDIRL_TRAINING,
                 on_epoch: Callable[[int, int, float], None] | None = None) -> tuple[CostNet, list[float]]:
    """f_theta on states: rasters ``[N, CHANNELS, H, W]``, base costs ``[N, H, W]``, goal cells ``[N, 2]`` and
    demonstrated visitations ``[N, H, W]`` (``demo_visitation``). The history is the mean path NLL per epoch."""
    n = len(rasters)
    if n == 0:
        raise ValueError("no training states: nothing to learn from")
    if base.shape != (n, RASTER_CELLS, RASTER_CELLS) or demo_mu.shape != base.shape or goals_rc.shape != (n, 2):
        raise ValueError(f"base and demo_mu must be [{n}, {RASTER_CELLS}, {RASTER_CELLS}] and goals_rc [{n}, 2]")
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    net = CostNet(config.width)
    opt = torch.optim.AdamW(net.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    start = torch.tensor(cell_of(np.zeros((1, 2)))[0]).repeat(config.batch_size, 1)
    history = []
    for epoch in range(config.epochs):
        total, count = 0.0, 0
        order = rng.permutation(n)
        for at in range(0, n, config.batch_size):
            b = order[at:at + config.batch_size]
            r = torch.from_numpy(np.ascontiguousarray(rasters[b])).float()
            c0 = torch.from_numpy(np.ascontiguousarray(base[b]))
            g = torch.from_numpy(np.ascontiguousarray(goals_rc[b]))
            mu_d = torch.from_numpy(np.ascontiguousarray(demo_mu[b]))
            cost = c0 + net(r, c0)
            with torch.no_grad():
                v, q = soft_value_iteration(cost, g)
                mu_e = expected_visitation(v, q, start[:len(b)], g)
                total += float(path_nll(cost, v, mu_d, start[:len(b)]).sum())
                count += len(b)
            loss = medirl_surrogate(cost, mu_d, mu_e)
            opt.zero_grad()
            loss.backward()
            opt.step()
        history.append(total / max(count, 1))
        if on_epoch is not None:
            on_epoch(epoch + 1, config.epochs, history[-1])
    net.eval()
    return net, history


def astar(cost: np.ndarray, start_rc: np.ndarray, goal_rc: np.ndarray) -> np.ndarray:
    """The cheapest 8-connected cell path ``[K, 2]`` from start to goal, a step into s' costing its length x
    cost[s'] (every cost >= MIN_STEP_COST, so MIN_STEP_COST x the straight-line distance is an admissible heuristic)."""
    h, w = cost.shape
    start, goal = (int(start_rc[0]), int(start_rc[1])), (int(goal_rc[0]), int(goal_rc[1]))
    best = {start: 0.0}
    came: dict[tuple[int, int], tuple[int, int]] = {}
    frontier = [(MIN_STEP_COST * float(np.hypot(goal[0] - start[0], goal[1] - start[1])), 0.0, start)]
    while frontier:
        _, g, cell = heapq.heappop(frontier)
        if cell == goal:
            break
        if g > best.get(cell, np.inf):
            continue
        for (dr, dc), length in zip(MOVES, MOVE_LENGTHS.tolist()):
            nxt = (cell[0] + dr, cell[1] + dc)
            if not (0 <= nxt[0] < h and 0 <= nxt[1] < w):
                continue
            ng = g + length * float(cost[nxt])
            if ng < best.get(nxt, np.inf):
                best[nxt], came[nxt] = ng, cell
                heapq.heappush(frontier, (ng + MIN_STEP_COST * float(np.hypot(goal[0] - nxt[0], goal[1] - nxt[1])), ng,
                                          nxt))
    path = [goal]
    while path[-1] != start:
        path.append(came[path[-1]])
    return np.array(path[::-1])


@torch.no_grad()
def medirl_costs(net: CostNet, rasters: np.ndarray, base: np.ndarray) -> np.ndarray:
    """base + residual ``[N, H, W]`` for states."""
    c0 = torch.from_numpy(np.ascontiguousarray(base, dtype=np.float32))
    return (c0 + net(torch.from_numpy(np.ascontiguousarray(rasters)).float(), c0)).numpy()


def medirl_plan(cost: np.ndarray, goal_xy: np.ndarray) -> np.ndarray:
    """The A* path ``[K, 2]`` (m, ego frame) from the robot to the goal on one state's cost ``[H, W]``; its
    first and last points the robot and the goal themselves."""
    cells = astar(cost, cell_of(np.zeros((1, 2)))[0], goal_cell(goal_xy))
    return np.vstack([np.zeros((1, 2)), point_of(cells)[1:-1], np.asarray(goal_xy, dtype=np.float64)[None]])
