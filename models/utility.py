"""The operator's ranking of terrain clusters turned into a utility u >= 0 and a cost C = exp(-u).

The planner's cost in [0, 1] is C calibrated to the ranking (``rank_calibrated_cost``): each ranked group's
mean C lands on rank / (groups - 1), linear in C in between. The margin ranking loss fixes the order of
utilities and a minimum gap, not the size of the gaps, so ``exp(-u)`` alone can make a middle rank nearly
free (utilities 3.5 / 2.1 / 0.5 give the middle one 0.16 of the worst's cost); the calibration gives each
rank the weight its place says, and with two groups it is the plain rescaling of C.

A ranking lists clusters best first; a group is a tie: ``[[2], [0, 3], [1]]``. The utility is a
2-layer MLP on the 64-d visual representation, trained over pairs of representations from clusters
of different ranks with the margin ranking loss (Zucker et al.; the thesis's formulation), or with a
Bradley-Terry (logistic) loss as a setting. Ties are pulled together.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor, nn
from torch.nn import functional as F

from .config import UtilityConfig
from .errors import AlignavError


class RankingError(AlignavError):
    """A ranking that does not name every cluster exactly once."""


def validate_ranking(ranking, cluster_ids: list[int]) -> list[list[int]]:
    """The ranking as lists of ints, or RankingError naming unknown, missing or repeated clusters."""
    if not isinstance(ranking, (list, tuple)) or not ranking:
        raise RankingError("a ranking is a non-empty list of groups, best first, e.g. [[2], [0, 3], [1]]")
    groups, seen, repeated, unknown = [], set(), [], []
    known = set(int(c) for c in cluster_ids)
    for g in ranking:
        g = g if isinstance(g, (list, tuple)) else [g]
        if not g:
            raise RankingError("a ranking group may not be empty")
        out = []
        for c in g:
            if isinstance(c, bool) or not isinstance(c, (int, np.integer)):
                raise RankingError(f"cluster ids are integers, got {c!r}")
            c = int(c)
            if c not in known:
                unknown.append(c)
            elif c in seen:
                repeated.append(c)
            seen.add(c)
            out.append(c)
        groups.append(out)
    missing = sorted(known - seen)
    problems = []
    if unknown:
        problems.append(f"unknown cluster(s) {sorted(set(unknown))}")
    if repeated:
        problems.append(f"repeated cluster(s) {sorted(set(repeated))}")
    if missing:
        problems.append(f"missing cluster(s) {missing}")
    if problems:
        raise RankingError("; ".join(problems) + f" (the model's clusters are {sorted(known)})")
    return groups


def rank_of(groups: list[list[int]]) -> dict[int, int]:
    """Cluster -> rank (0 best)."""
    return {c: r for r, g in enumerate(groups) for c in g}


def groups_of(ranks: dict[int, float]) -> list[list[int]]:
    """The inverse of ``rank_of``: ranked groups, best first (any sortable ranks; equal ranks are one group)."""
    return [[c for c in ranks if ranks[c] == r] for r in sorted(set(ranks.values()))]


class UtilityMLP(nn.Module):
    """u(z) >= 0 from a 64-d representation: Linear - ReLU - Linear - softplus."""

    def __init__(self, dim: int = 64, hidden: int = 32):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(dim, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, 1))

    def forward(self, z: Tensor) -> Tensor:
        return F.softplus(self.net(z)).squeeze(-1)


def cost_from_utility(u: Tensor | np.ndarray):
    """C = exp(-u): 1 for the least preferred terrain (u = 0), towards 0 for the most preferred."""
    return torch.exp(-u) if isinstance(u, Tensor) else np.exp(-u)


def calibrated_cost(u: np.ndarray, best_cost: float, worst_cost: float) -> np.ndarray:
    """The planner's terrain cost in [0, 1]: (C - C_best) / (C_worst - C_best) with C = exp(-u), computed as
    (exp(u_best - u) - 1) / (exp(u_best - u_worst) - 1) with u_best = -ln C_best: the same function, but
    without cancellation when the utilities are large (C_best = 6e-11 and C_worst = 1.5e-10 are a real fit).
    A ranking with everything tied (C_worst = C_best) costs 0 everywhere."""
    if not (best_cost > 0 and worst_cost > 0):
        raise ValueError(f"calibration costs must be positive, got best {best_cost}, worst {worst_cost}")
    u_best, u_worst = -np.log(best_cost), -np.log(worst_cost)
    span = np.expm1(u_best - u_worst)
    u = np.asarray(u, dtype=np.float64)
    if not span > 1e-6:
        return np.zeros(u.shape, np.float32)
    with np.errstate(over="ignore"):
        return np.clip(np.expm1(u_best - u) / span, 0.0, 1.0).astype(np.float32)


def rank_calibrated_cost(u: np.ndarray, rank_costs) -> np.ndarray:
    """The planner's terrain cost in [0, 1] from utilities and ``rank_costs``, the mean C of each ranked group,
    best first: group k's mean maps to k / (G - 1), and between two groups' means the cost is linear in C
    (``calibrated_cost`` per segment). Means out of order (a fit that ranks two groups the wrong way round on
    average) are made non-decreasing first; two groups tied on average make a step; a ranking whose groups
    all tie costs 0 everywhere."""
    c = np.maximum.accumulate(np.asarray(rank_costs, dtype=np.float64))
    if len(c) < 1 or not np.all(c > 0):
        raise ValueError(f"rank costs must be positive, got {list(rank_costs)}")
    u = np.asarray(u, dtype=np.float64)
    if len(c) < 2 or not np.log(c[-1] / c[0]) > 1e-6:
        return np.zeros(u.shape, np.float32)
    total = np.zeros(u.shape, np.float64)
    for lo, hi in zip(c[:-1], c[1:]):
        if np.log(hi / lo) > 1e-6:
            total += calibrated_cost(u, lo, hi)
        else:  # two groups tied on average: a step at their shared utility
            total += u < -np.log(lo)
    return (total / (len(c) - 1)).astype(np.float32)


def rank_costs_of(calibration: dict) -> list[float]:
    """The per-group mean costs of a stored calibration; one fitted before they were stored has its two ends."""
    return list(calibration.get("rank_costs", [calibration["best_cost"], calibration["worst_cost"]]))


def cluster_planner_cost(mean_cost: float, calibration: dict) -> float:
    """The planner's cost in [0, 1] of a cluster whose samples' mean C = exp(-u) is ``mean_cost``, under a stored
    calibration: 0 for the best-ranked terrain, 1 for the worst (what the operator sees per cluster)."""
    return float(rank_calibrated_cost(-np.log(max(float(mean_cost), 1e-300)), rank_costs_of(calibration)))


def group_costs(u: np.ndarray, labels: np.ndarray, groups: list[list[int]]) -> list[float]:
    """Mean C = exp(-u) of each ranked group's samples, best first (groups without samples are skipped)."""
    c = cost_from_utility(np.asarray(u, dtype=np.float64))
    return [float(c[np.isin(labels, g)].mean()) for g in groups if np.isin(labels, g).any()]


def pair_loss(u_better: Tensor, u_worse: Tensor, config: UtilityConfig) -> Tensor:
    """Loss on pairs where the first should have the higher utility."""
    if config.loss == "margin":
        return F.margin_ranking_loss(u_better, u_worse, torch.ones_like(u_better), margin=config.margin)
    return F.softplus(-(u_better - u_worse)).mean()  # -log sigmoid(u_b - u_w)


def fit_utility(z: np.ndarray, labels: np.ndarray, groups: list[list[int]], config: UtilityConfig = UtilityConfig()
                ) -> tuple[UtilityMLP, list[float]]:
    """Train u on representations ``z`` whose clusters are ranked by ``groups``; returns u and the loss curve."""
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    ranks = rank_of(groups)
    r = np.array([ranks[int(c)] for c in labels])
    zt = torch.as_tensor(z, dtype=torch.float32)
    model = UtilityMLP(z.shape[1])
    opt = torch.optim.Adam(model.parameters(), lr=config.lr)
    history = []
    members = [np.flatnonzero(r == k) for k in range(len(groups))]
    present = [k for k, m in enumerate(members) if len(m)]
    # The present ranks' samples, flat: rank p's are flat[start[p]:start[p] + size[p]].
    flat = np.concatenate([members[k] for k in present])
    size = np.array([len(members[k]) for k in present])
    start = np.concatenate([[0], np.cumsum(size)[:-1]])
    for _ in range(config.steps):
        # Rank pairs drawn evenly, half of them adjacent ranks, so the least-represented orderings
        # (often the worst terrains) get as many pairs as the rest. (Drawn at once, in the order one draw
        # per pair would take them: the same pairs as one rng.choice per pair, the fit about 2x faster.)
        n = config.pairs_per_step
        pa = rng.integers(0, len(present) - 1, n) if len(present) > 1 else np.zeros(n, int)
        far = rng.random(n) < 0.5
        pb = np.where(far, rng.integers(pa + 1, len(present)), pa + 1) if len(present) > 1 else pa
        pb = np.minimum(pb, len(present) - 1)
        better = flat[start[pa] + rng.integers(0, size[pa])]
        worse = flat[start[pb] + rng.integers(0, size[pb])]
        strict = r[better] < r[worse]
        u = model(zt)
        loss = pair_loss(u[better[strict]], u[worse[strict]], config) if strict.any() else u.sum() * 0
        i = rng.integers(0, len(z), n)
        j = rng.integers(0, len(z), n)
        tie = (r[i] == r[j]) & (labels[i] != labels[j])
        if tie.any() and config.tie_weight > 0:
            loss = loss + config.tie_weight * (u[i[tie]] - u[j[tie]]).pow(2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        history.append(float(loss.detach()))
    return model, history


@torch.no_grad()
def utility_of(model: UtilityMLP, z: np.ndarray) -> np.ndarray:
    return model(torch.as_tensor(z, dtype=torch.float32)).numpy()
