"""The hybrid social planner's learned parts (dissertation chapter 5): the BC planner L_theta, the gate M_phi
and the hybrid F that chooses between L and the classical planner C.

- ``SocialNet``: a four-layer convolutional encoder over the scan rasters (``models.social_features``)
  beside a fully connected one over the state vector, joined by a fully connected head.
- L_theta = ``SocialNet(BC_OUTPUTS)``: the path to the goal (PATH_POINTS offsets) and the next COMMAND_STEPS
  (v, omega); ``bc_loss`` = MSE of the path + MSE of the commands (the thesis sums the two).
- M_phi = ``SocialNet(1)``: the logit of "C's plan is within epsilon of what the person did";
  ``gate_loss`` = binary cross-entropy against ``compliant_labels``.
- F: ``hybrid_choice`` runs C where M's probability that C is compliant reaches a threshold, L elsewhere.
  ``choose_threshold`` picks it on held-out (validation) states: where L is compliant more often than C a
  coin-flip threshold of 0.5 hands L's better plans to C, so the threshold is where F's own compliance on
  the validation states is highest (ties go to C, the safe backbone).

Training (``train_bc``, ``train_gate``) is seeded and takes arrays; nothing here reads files. Given
validation states, training keeps the epoch whose validation loss is lowest (the gate memorises its
training states within a few epochs: its training loss reaches 0.000).
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import Tensor, nn

from .classical import ClassicalSettings, to_cell
from .social_config import BC_TRAINING, NetTraining
from .social_features import CHANNELS, COMMAND_STEPS, PATH_POINTS, RASTER_CELLS, VECTOR_SIZE

BC_OUTPUTS = 2 * PATH_POINTS + 2 * COMMAND_STEPS
COMPLIANT_EPSILON_M = 1.0  # the thesis's epsilon: C is compliant where its plan is within 1 m (Hausdorff)


class SocialNet(nn.Module):
    """Rasters ``[B, CHANNELS, RASTER_CELLS, RASTER_CELLS]`` (0/1) and vectors ``[B, VECTOR_SIZE]`` -> ``[B, outputs]``."""

    def __init__(self, outputs: int, width: int = 16):
        super().__init__()
        w = width
        layers: list[nn.Module] = []
        for c_in, c_out in ((CHANNELS, w), (w, 2 * w), (2 * w, 4 * w), (4 * w, 4 * w)):  # 64 -> 32 -> 16 -> 8 -> 4
            layers += [nn.Conv2d(c_in, c_out, 3, stride=2, padding=1), nn.ReLU()]
        self.rasters = nn.Sequential(*layers, nn.Flatten(), nn.Linear(4 * w * (RASTER_CELLS // 16) ** 2, 256), nn.ReLU())
        self.vector = nn.Sequential(nn.Linear(VECTOR_SIZE, 128), nn.ReLU(), nn.Linear(128, 128), nn.ReLU())
        self.head = nn.Sequential(nn.Linear(384, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(), nn.Linear(256, outputs))

    def forward(self, rasters: Tensor, vectors: Tensor) -> Tensor:
        return self.head(torch.cat([self.rasters(rasters), self.vector(vectors)], dim=1))


def split_bc_output(out: Tensor) -> tuple[Tensor, Tensor]:
    """L's output as (path offsets ``[B, PATH_POINTS, 2]``, commands ``[B, COMMAND_STEPS, 2]``)."""
    return out[:, :2 * PATH_POINTS].reshape(-1, PATH_POINTS, 2), out[:, 2 * PATH_POINTS:].reshape(-1, COMMAND_STEPS, 2)


def bc_loss(out: Tensor, path: Tensor, commands: Tensor) -> Tensor:
    """MSE of the path offsets plus MSE of the commands; commands that are NaN (past a track's end) are left out."""
    if out.shape[1] != BC_OUTPUTS or path.shape[1:] != (PATH_POINTS, 2) or commands.shape[1:] != (COMMAND_STEPS, 2):
        raise ValueError(f"bc_loss wants [B, {BC_OUTPUTS}], [B, {PATH_POINTS}, 2], [B, {COMMAND_STEPS}, 2]; got "
                         f"{tuple(out.shape)}, {tuple(path.shape)}, {tuple(commands.shape)}")
    pred_path, pred_cmd = split_bc_output(out)
    known = torch.isfinite(commands)
    cmd_term = ((pred_cmd - torch.nan_to_num(commands)) ** 2)[known].mean() if known.any() else out.sum() * 0.0
    return nn.functional.mse_loss(pred_path, path) + cmd_term


def gate_loss(logits: Tensor, compliant: Tensor) -> Tensor:
    """Binary cross-entropy of M's logits ``[B]`` or ``[B, 1]`` against labels (1 = C compliant)."""
    return nn.functional.binary_cross_entropy_with_logits(logits.reshape(-1), compliant.reshape(-1).float())


def compliant_labels(classical_d_m: np.ndarray, epsilon_m: float = COMPLIANT_EPSILON_M) -> np.ndarray:
    """1 where C's plan was within ``epsilon_m`` (Hausdorff) of the demonstration: D^C; 0 is D^N."""
    d = np.asarray(classical_d_m, dtype=np.float64)
    return (d <= epsilon_m).astype(np.float32)


def _check_inputs(rasters: np.ndarray, vectors: np.ndarray) -> None:
    if rasters.ndim != 4 or rasters.shape[1:] != (CHANNELS, RASTER_CELLS, RASTER_CELLS):
        raise ValueError(f"rasters must be [N, {CHANNELS}, {RASTER_CELLS}, {RASTER_CELLS}], got {rasters.shape}")
    if vectors.shape != (len(rasters), VECTOR_SIZE):
        raise ValueError(f"vectors must be [{len(rasters)}, {VECTOR_SIZE}], got {vectors.shape}")
    if len(rasters) == 0:
        raise ValueError("no training states: nothing to learn from")
    if not np.all(np.isfinite(vectors)):
        raise ValueError("state vectors hold NaN or inf: a state without a velocity, goal or plan")


@dataclass
class TrainingRecord:
    """Per epoch the training loss and (with validation states) the validation loss; the epoch kept (1-based)."""
    loss: list[float] = field(default_factory=list)
    validation_loss: list[float] = field(default_factory=list)
    kept_epoch: int = 0


def _batches(net: nn.Module, rasters: np.ndarray, vectors: np.ndarray, batch_size: int):
    """(start, the network's outputs) per batch of states (``predict`` and the validation loss)."""
    for i in range(0, len(rasters), batch_size):
        yield i, net(torch.from_numpy(np.ascontiguousarray(rasters[i:i + batch_size])).float(),
                     torch.from_numpy(np.ascontiguousarray(vectors[i:i + batch_size], dtype=np.float32)))


@torch.no_grad()
def _validation_loss(net: nn.Module, rasters: np.ndarray, vectors: np.ndarray, targets: tuple[np.ndarray, ...],
                     loss: Callable[..., Tensor], batch_size: int) -> float:
    """``loss`` over the validation states, weighted by batch size."""
    net.eval()
    total = 0.0
    for i, out in _batches(net, rasters, vectors, batch_size):
        ys = [torch.from_numpy(np.ascontiguousarray(t[i:i + batch_size], dtype=np.float32)) for t in targets]
        total += float(loss(out, *ys)) * len(out)
    net.train()
    return total / len(rasters)


def _train(net: nn.Module, rasters: np.ndarray, vectors: np.ndarray, targets: tuple[np.ndarray, ...],
           loss: Callable[..., Tensor], config: NetTraining,
           on_epoch: Callable[[int, int, float], None] | None,
           validation: tuple[np.ndarray, ...] | None = None) -> TrainingRecord:
    _check_inputs(rasters, vectors)
    if validation is not None:
        _check_inputs(validation[0], validation[1])
        if len(validation) != 2 + len(targets) or any(len(v) != len(validation[0]) for v in validation):
            raise ValueError(f"validation must be (rasters, vectors, {len(targets)} target arrays) of one length")
    rng = np.random.default_rng(config.seed)
    opt = torch.optim.AdamW(net.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(config.epochs, 1))
    x_r = torch.from_numpy(np.ascontiguousarray(rasters))
    x_v = torch.from_numpy(np.ascontiguousarray(vectors, dtype=np.float32))
    ys = [torch.from_numpy(np.ascontiguousarray(t, dtype=np.float32)) for t in targets]
    record, best = TrainingRecord(), None
    net.train()
    for epoch in range(config.epochs):
        order = torch.from_numpy(rng.permutation(len(rasters)))
        total, batches = 0.0, 0
        for start in range(0, len(order), config.batch_size):
            b = order[start:start + config.batch_size]
            if len(b) < 2:
                continue
            value = loss(net(x_r[b].float(), x_v[b]), *(y[b] for y in ys))
            opt.zero_grad()
            value.backward()
            opt.step()
            total, batches = total + float(value.detach()), batches + 1
        sched.step()
        record.loss.append(total / max(batches, 1))
        if validation is not None:
            record.validation_loss.append(_validation_loss(net, validation[0], validation[1], validation[2:], loss,
                                                           512))
            if record.validation_loss[-1] <= min(record.validation_loss):
                best, record.kept_epoch = copy.deepcopy(net.state_dict()), epoch + 1
        if on_epoch is not None:
            on_epoch(epoch + 1, config.epochs, record.validation_loss[-1] if validation is not None else record.loss[-1])
    if best is not None:
        net.load_state_dict(best)
    else:
        record.kept_epoch = config.epochs
    net.eval()
    return record


def train_bc(rasters: np.ndarray, vectors: np.ndarray, paths: np.ndarray, commands: np.ndarray,
             config: NetTraining = BC_TRAINING,
             on_epoch: Callable[[int, int, float], None] | None = None,
             validation: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
             ) -> tuple[SocialNet, TrainingRecord]:
    """L_theta on states (``path_target`` paths ``[N, PATH_POINTS, 2]``, commands ``[N, COMMAND_STEPS, 2]``);
    ``validation`` = (rasters, vectors, paths, commands) of held-out states: the best epoch on them is kept."""
    if paths.shape != (len(rasters), PATH_POINTS, 2) or commands.shape != (len(rasters), COMMAND_STEPS, 2):
        raise ValueError(f"paths must be [N, {PATH_POINTS}, 2] and commands [N, {COMMAND_STEPS}, 2], got {paths.shape} "
                         f"and {commands.shape}")
    torch.manual_seed(config.seed)
    net = SocialNet(BC_OUTPUTS, config.width)
    return net, _train(net, rasters, vectors, (paths, commands), bc_loss, config, on_epoch, validation)


def train_gate(rasters: np.ndarray, vectors: np.ndarray, compliant: np.ndarray, config: NetTraining = BC_TRAINING,
               on_epoch: Callable[[int, int, float], None] | None = None,
               validation: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
               ) -> tuple[SocialNet, TrainingRecord]:
    """M_phi on states and their ``compliant_labels``; ``validation`` = (rasters, vectors, labels) of held-out
    states: the best epoch on them is kept."""
    for labels in (compliant, *(() if validation is None else (validation[2],))):
        if labels.ndim != 1 or not np.isin(labels, (0.0, 1.0)).all():
            raise ValueError("compliant must hold one 0/1 label per state")
    if len(compliant) != len(rasters):
        raise ValueError("compliant must hold one 0/1 label per state")
    torch.manual_seed(config.seed)
    net = SocialNet(1, config.width)
    return net, _train(net, rasters, vectors, (compliant,), gate_loss, config, on_epoch, validation)


@torch.no_grad()
def predict(net: SocialNet, rasters: np.ndarray, vectors: np.ndarray, batch_size: int = 512) -> np.ndarray:
    """The network's outputs ``[N, outputs]`` (float32) for states."""
    net.eval()
    out = [o.numpy() for _, o in _batches(net, rasters, vectors, batch_size)]
    return np.concatenate(out) if out else np.zeros((0, 0), np.float32)


def compliant_probability(gate: SocialNet, rasters: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """M's probability ``[N]`` that C's plan is compliant."""
    return 1.0 / (1.0 + np.exp(-predict(gate, rasters, vectors)[:, 0].astype(np.float64)))


def hybrid_choice(p_compliant: np.ndarray, threshold: float = 0.5) -> np.ndarray:
    """F's branch per state: True = the classical planner C, False = the learned planner L."""
    return np.asarray(p_compliant) >= threshold


def choose_threshold(p_compliant: np.ndarray, c_compliant: np.ndarray, l_compliant: np.ndarray) -> float:
    """The gate threshold at which F is compliant on the most of these (held-out) states: F takes C's plan where
    ``p_compliant`` reaches it and L's elsewhere; ``c_compliant`` and ``l_compliant`` say per state whose plan
    was within epsilon. Of equally good thresholds the lowest (C the most often) is taken."""
    p = np.asarray(p_compliant, dtype=np.float64)
    c, lo = np.asarray(c_compliant, dtype=bool), np.asarray(l_compliant, dtype=bool)
    if p.ndim != 1 or c.shape != p.shape or lo.shape != p.shape:
        raise ValueError(f"p_compliant, c_compliant and l_compliant must be [N] alike, got {p.shape}, {c.shape}, {lo.shape}")
    if len(p) == 0 or not np.isfinite(p).all():
        raise ValueError("choose_threshold needs held-out states with finite probabilities")
    candidates = np.concatenate([[0.0], np.unique(p), [np.nextafter(1.0, 2.0)]])
    scores = [float(np.where(p >= t, c, lo).mean()) for t in candidates]
    return float(candidates[int(np.argmax(scores))])


@dataclass
class SocialPlanners:
    """The trained networks a learned method needs: ``bc`` (L on all states), ``bc_dn`` (L on D^N), ``gate`` (M),
    ``medirl`` (the residual costmap, ``models.medirl.CostNet``), and the gate's threshold (``choose_threshold``)."""
    bc: SocialNet | None = None
    bc_dn: SocialNet | None = None
    gate: SocialNet | None = None
    medirl: nn.Module | None = None
    gate_threshold: float = 0.5

    def needed_for(self, method: str) -> list[str]:
        need = {"bc": ["bc"], "bc_dn": ["bc_dn"], "hybrid": ["bc_dn", "gate"], "medirl": ["medirl"]}.get(method)
        if need is None:
            raise ValueError(f"{method!r} is not a learned method (bc, bc_dn, hybrid, medirl)")
        return [n for n in need if getattr(self, n) is None]


def path_is_safe(path: np.ndarray, cost: np.ndarray, people_base: np.ndarray, s: ClassicalSettings,
                 ahead_m: float = 3.0, person_gap_m: float = 1.2, person_ahead_s: float = 2.0) -> bool:
    """Whether a learned path's first ``ahead_m`` (m, base frame ``[K, 2]``) keeps off C's lethal cells (``cost``
    inf: a laser hit within the robot's radius) and at least ``person_gap_m`` from every tracked person
    (``(x, y, vx, vy)`` base frame), where they are and where they walk to within ``person_ahead_s`` (the 2 s L
    plans for). The hybrid follows C where L's path fails this: L learnt where people walk, not that a robot
    must never touch one. (1 m and 1 s let people walking against the robot brush it: 2 contacts in 3 runs.)"""
    path = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    if len(path) < 2 or not np.isfinite(path).all():
        return False
    along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    near = path[along <= ahead_m]
    rc = to_cell(near, s)
    n = cost.shape[0]
    inside = (rc >= 0).all(1) & (rc < n).all(1)
    if not np.isfinite(cost[rc[inside, 0], rc[inside, 1]]).all():
        return False
    people = np.asarray(people_base, dtype=np.float64).reshape(-1, 4)
    if len(people) == 0:
        return True
    where = np.concatenate([people[:, :2] + people[:, 2:] * t for t in np.linspace(0.0, person_ahead_s, 5)])
    gap = np.linalg.norm(near[:, None] - where[None], axis=2).min()
    return bool(gap >= person_gap_m)


def choose_plan(method: str, planners: SocialPlanners, rasters: np.ndarray, vector: np.ndarray, goal: np.ndarray,
                classical_plan: np.ndarray) -> tuple[np.ndarray, bool, float]:
    """One state's plan under a learned method: (path ``[K, 2]`` ego frame, True where it is C's, the gate's
    probability that C is compliant (NaN without a gate)). ``hybrid`` follows C where the gate says so
    (and C has a plan), else bc_dn; ``bc`` and ``bc_dn`` always their own path."""
    from .social_features import path_from_output
    missing = planners.needed_for(method)
    if missing:
        raise ValueError(f"{method} needs the trained {', '.join(missing)}")
    r, v = rasters[None], vector[None]
    p = float("nan")
    if method == "medirl":
        from .medirl import CostNet, base_costs, medirl_costs, medirl_plan
        assert isinstance(planners.medirl, CostNet)
        base = base_costs(rasters[0] > 0)[None]
        return medirl_plan(medirl_costs(planners.medirl, r, base)[0], goal), False, p
    if method == "hybrid":
        assert planners.gate is not None
        p = float(compliant_probability(planners.gate, r, v)[0])
        if hybrid_choice(np.array([p]), planners.gate_threshold)[0] and len(classical_plan) >= 2:
            return classical_plan, True, p
    net = planners.bc if method == "bc" else planners.bc_dn
    assert net is not None
    offsets, _ = split_bc_output(torch.from_numpy(predict(net, r, v)))
    return path_from_output(offsets[0].numpy(), goal), False, p
