"""The hybrid social planner from demonstrations to a live step (dissertation chapter 5): what the benchmark, the
service's training job and the simulator's loop share.

- ``classical_in_place``: C in a demonstrator's place (its scan, velocity and goal): its plan and command, and
  the Hausdorff distance of the plan from the path the demonstrator took: the gate's label is d <= epsilon.
- ``validation_people``: the seeded share of demonstrators held back, whole tracks, to choose epochs and the
  gate's threshold.
- ``gate_threshold``: ``choose_threshold`` fed with the gate's probabilities and bc_dn's plans on held-out states.
- ``train_hybrid``: L on D^N (bc_dn), the gate M and its threshold, from one set of demonstrations.
- ``ScanHistory``: a robot's recent scans and poses, for the rasters of HISTORY_S before now;
- ``hybrid_step``: one planning cycle on a robot: C's plan on the scan, the gate's probability, L's path where it
  says so, vetted by ``path_is_safe``; where C's branch is followed among tracked people, C plans with their
  social layer (the backbone of item 5); the answer says which branch planned.

Arrays in, networks and dicts out: nothing here reads files or knows of the queue.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from .classical import (
    ClassicalSettings,
    classical_step,
    global_plan,
    grid_shape,
    inflated_costs,
    obstacle_grid,
    social_costs,
)
from .costmap import to_base
from .drive import hausdorff_m
from .social import HISTORY_S, SocialDemos, densify, scan_points
from .social_bc import (
    BC_OUTPUTS,
    COMPLIANT_EPSILON_M,
    SocialNet,
    SocialPlanners,
    choose_plan,
    choose_threshold,
    compliant_labels,
    compliant_probability,
    hybrid_choice,
    path_is_safe,
    predict,
    split_bc_output,
    train_bc,
    train_gate,
)
from .social_config import BC_TRAINING, NetTraining
from .social_features import PLAN_POINTS, StateSet, path_from_output, point_rasters, resample_path, state_set, state_vector

# How near a tracked person the robot following a learned planner may come (centre to centre): the Husky's
# circumscribed radius (0.6 m) and a body (0.25 m) and 5 cm. C's 0.5 m planning radius lets a chassis corner
# brush someone standing still beside its way (a replayed walker at 0.73 m).
PERSON_CLEARANCE_M = 0.9
VALIDATION_SHARE = 0.15  # of the demonstrators, held back to choose epochs and the gate's threshold
# C in a walking person's place: a person's size (a body 0.25 m round) and a walker's top speed.
PERSON_PLANNING = ClassicalSettings(robot_radius_m=0.25, inflation_m=0.55, max_speed_mps=1.6)


def classical_in_place(demos: SocialDemos, i: int, settings: ClassicalSettings = PERSON_PLANNING,
                       with_people: bool = False) -> tuple[float, np.ndarray, np.ndarray]:
    """(d, plan, command) of C at demonstration state ``i``: the Hausdorff distance (m, inf where C found no
    plan) of its global plan from the demonstrated path to the goal, the plan resampled to PLAN_POINTS (NaN
    where none) and its (v, omega); ``with_people``: C's social layer of the others there (classical_social)."""
    people = demos.people_of(i) if with_people else None
    plan, command, _ = classical_step(scan_points(demos.scan[i]), demos.goal[i],
                                      tuple(np.clip(demos.velocity[i], [0.0, -1.5], [1.6, 1.5])), settings, people)
    d = hausdorff_m(densify(plan), densify(demos.path_of(i))) if len(plan) else float("inf")
    resampled = resample_path(plan, PLAN_POINTS) if len(plan) >= 2 else np.full((PLAN_POINTS, 2), np.nan)
    return d, resampled, np.asarray(command)


def validation_people(people: np.ndarray, share: float = VALIDATION_SHARE, seed: int = 0) -> np.ndarray:
    """bool per state: True where its demonstrator (any hashable name per state) is among a seeded ``share``
    of them (one at least, where there are two to part)."""
    names = np.unique(np.asarray(people))
    count = max(1, int(round(share * len(names)))) if len(names) >= 2 else 0
    held = np.random.default_rng(seed).permutation(len(names))[:count]
    return np.isin(people, names[held])


def gate_threshold(gate: SocialNet, bc_dn: SocialNet, validation: StateSet | None,
                   epsilon_m: float = COMPLIANT_EPSILON_M) -> dict:
    """The threshold at which F (C where the gate says so, bc_dn elsewhere) is compliant on the most held-out
    states, with F's, C's and bc_dn's alpha(epsilon) there; 0.5 without held-out states."""
    if validation is None or len(validation) == 0:
        return {"threshold": 0.5, "validation_states": 0}
    offsets, _ = split_bc_output(torch.from_numpy(predict(bc_dn, validation.rasters, validation.vectors)))
    l_d = np.array([hausdorff_m(densify(path_from_output(o.numpy(), g)), densify(path_from_output(t, g)))
                    for o, t, g in zip(offsets, validation.paths, validation.goals)])
    c_ok = compliant_labels(validation.classical_d, epsilon_m).astype(bool)
    l_ok = l_d <= epsilon_m
    p = compliant_probability(gate, validation.rasters, validation.vectors)
    threshold = choose_threshold(p, c_ok, l_ok)
    return {"threshold": threshold, "validation_states": len(validation),
            "validation_alpha": {"hybrid": float(np.where(hybrid_choice(p, threshold), c_ok, l_ok).mean()),
                                 "hybrid_at_0.5": float(np.where(hybrid_choice(p), c_ok, l_ok).mean()),
                                 "classical": float(c_ok.mean()), "bc_dn": float(l_ok.mean())}}


def social_net_rows(name: str, states: StateSet, epsilon_m: float = COMPLIANT_EPSILON_M) -> np.ndarray:
    """The states a network learns from: D^N (C not within epsilon) for bc_dn, all of them for bc and the gate."""
    if name == "bc_dn":
        return np.flatnonzero(compliant_labels(states.classical_d, epsilon_m) == 0)
    return np.arange(len(states))


def train_social_net(name: str, train: StateSet, validation: StateSet | None, config: NetTraining = BC_TRAINING,
                     on_epoch: Callable[[int, int, float], None] | None = None,
                     epsilon_m: float = COMPLIANT_EPSILON_M):
    """bc, bc_dn or the gate on ``train`` (``social_net_rows``), keeping its best epoch on the same kind of
    held-out states; returns (network, ``TrainingRecord``, states learnt from)."""
    part = train.select(social_net_rows(name, train, epsilon_m))
    held = None
    if validation is not None and len(validation):
        held = validation.select(social_net_rows(name, validation, epsilon_m))
        held = held if len(held) else None
    if name == "gate":
        val = None if held is None else (held.rasters, held.vectors, compliant_labels(held.classical_d, epsilon_m))
        net, record = train_gate(part.rasters, part.vectors, compliant_labels(part.classical_d, epsilon_m), config,
                                 on_epoch=on_epoch, validation=val)
    elif name in ("bc", "bc_dn"):
        bc_val = None if held is None else (held.rasters, held.vectors, held.paths, held.commands)
        net, record = train_bc(part.rasters, part.vectors, part.paths, part.commands, config, on_epoch=on_epoch,
                               validation=bc_val)
    else:
        raise ValueError(f"{name!r} is not bc, bc_dn or gate")
    return net, record, len(part)


def demo_states(demos: SocialDemos, settings: ClassicalSettings = PERSON_PLANNING,
                on_state: Callable[[int, int], None] | None = None) -> StateSet:
    """The networks' inputs and targets at every state of ``demos``, with C's plans and distances there."""
    if len(demos) == 0:
        raise ValueError("no demonstration states: nothing to learn from")
    d, plans = np.zeros(len(demos)), np.zeros((len(demos), PLAN_POINTS, 2))
    for i in range(len(demos)):
        d[i], plans[i], _ = classical_in_place(demos, i, settings)
        if on_state is not None:
            on_state(i + 1, len(demos))
    return state_set(demos, plans, d)


def train_hybrid(demos: SocialDemos, epsilon_m: float = COMPLIANT_EPSILON_M, config: NetTraining = BC_TRAINING,
                 settings: ClassicalSettings = PERSON_PLANNING,
                 on_progress: Callable[[str, int, int], None] | None = None) -> tuple[SocialPlanners, dict]:
    """The hybrid F from demonstrations: C in each demonstrator's place labels the states (d <= ``epsilon_m``),
    a VALIDATION_SHARE of the demonstrators is held back, bc_dn learns D^N and the gate the labels (each keeping
    its best epoch on the held-back ones), and the gate's threshold is chosen on them. Returns the planners and
    what training measured (states, D^N share, losses, kept epochs, threshold, held-out alpha)."""
    def report(stage: str, done: int, total: int) -> None:
        if on_progress is not None:
            on_progress(stage, done, total)
    bad = ~np.isfinite(demos.velocity).all(1) | ~np.isfinite(demos.goal).all(1)
    if bad.any():
        raise ValueError(f"{int(bad.sum())} demonstration states have a NaN or inf velocity or goal (the first: "
                         f"state {int(np.flatnonzero(bad)[0])})")
    states = demo_states(demos, settings, lambda k, n: report("classical", k, n))
    people = np.array([f"{s}/{p}" for s, p in zip(demos.scene, demos.person)])
    held = validation_people(people)
    train, validation = states.select(np.flatnonzero(~held)), states.select(np.flatnonzero(held))
    labels = compliant_labels(train.classical_d, epsilon_m)
    if labels.min() == 1.0:
        raise ValueError(f"C was within {epsilon_m} m of every demonstration: no non-compliant state for L to learn")
    nets: dict[str, SocialNet] = {}
    info: dict[str, dict] = {}
    for name in ("bc_dn", "gate"):
        def epoch_done(done: int, total: int, loss: float, name: str = name) -> None:
            report(name, done, total)
        net, record, count = train_social_net(name, train, validation, config, epoch_done, epsilon_m)
        nets[name] = net
        info[name] = {"states": count, "first_loss": record.loss[0], "final_loss": record.loss[-1],
                      "kept_epoch": record.kept_epoch, "validation_loss": record.validation_loss}
    chosen = gate_threshold(nets["gate"], nets["bc_dn"], validation, epsilon_m)
    metrics = {"states": len(states), "training_states": len(train), "validation_states": len(validation),
               "non_compliant_share": float(1.0 - labels.mean()), "epsilon_m": epsilon_m, "networks": info, **chosen}
    return SocialPlanners(bc_dn=nets["bc_dn"], gate=nets["gate"], gate_threshold=float(chosen["threshold"])), metrics


class ScanHistory:
    """The scans a learned planner looks back on: each plan's hits (base frame) and odometry pose, and the
    ones HISTORY_S before now (the earliest kept where the run is younger)."""

    def __init__(self, keep_s: float = max(HISTORY_S) + 0.5):
        self.keep_s = keep_s
        self.frames: list[tuple[float, np.ndarray, tuple[float, float, float]]] = []

    def add(self, t_s: float, points: np.ndarray, pose: tuple[float, float, float]) -> None:
        self.frames.append((t_s, points, pose))
        while self.frames and self.frames[0][0] < t_s - self.keep_s:
            self.frames.pop(0)

    def before(self, t_s: float, pose: tuple[float, float, float]) -> tuple[list[np.ndarray], np.ndarray]:
        times = np.array([f[0] for f in self.frames])
        points, poses = [], []
        for back in HISTORY_S:
            _, pts, past = self.frames[int(np.argmin(np.abs(times - max(t_s - back, times[0]))))]
            points.append(pts)
            poses.append([*to_base(np.array([past[:2]]), pose)[0], past[2] - pose[2]])
        return points, np.array(poses)


def near_people(people_base: np.ndarray, s: ClassicalSettings, radius_m: float) -> np.ndarray:
    """bool ``[n, n]``: the grid's cells whose centres lie within ``radius_m`` of a person (x, y first, base frame)."""
    n = grid_shape(s)
    axis = (np.arange(n) + 0.5) * s.resolution_m - s.half_size_m
    gx, gy = np.meshgrid(axis, axis)  # [row = y, col = x]
    out = np.zeros((n, n), bool)
    for x, y in np.asarray(people_base, dtype=np.float64).reshape(-1, 4)[:, :2]:
        out |= (gx - x) ** 2 + (gy - y) ** 2 < radius_m ** 2
    return out


@dataclass(frozen=True)
class HybridStep:
    """One planning cycle's answer: the path followed (``[K, 2]`` base frame, m), which branch planned it
    (``classical`` or ``learned``), the gate's probability that C is compliant, C's own plan, and whether L's
    path was vetoed as unsafe (then C's is followed)."""
    plan: np.ndarray
    branch: str
    p_compliant: float
    classical_plan: np.ndarray
    vetoed: bool
    cost: np.ndarray  # C's costmap (inflated laser hits, and the tracked people's social layer) the local controller runs on


def hybrid_step(planners: SocialPlanners, points_base: np.ndarray, history_points: list[np.ndarray],
                history_pose: np.ndarray, velocity: tuple[float, float], goal_base: np.ndarray,
                settings: ClassicalSettings, people_base: np.ndarray | None = None,
                method: str = "hybrid", person_clearance_m: float = PERSON_CLEARANCE_M) -> HybridStep:
    """The hybrid's plan for one robot now: ``points_base`` the laser's hits (m, base frame), ``history_points``
    / ``history_pose`` those of HISTORY_S before (``models.social_features.point_rasters``), the robot's (v,
    omega), the goal (base frame) and the tracked people (x, y, vx, vy; for the safety veto). The costmap the
    robot then follows has the people's social layer and, lethal, the cells within ``person_clearance_m`` of
    them. ``method``: another learned planner (``bc``, ``bc_dn``, ``medirl``) in L's place with the same
    backbone and veto."""
    missing = planners.needed_for(method)
    if missing:
        raise ValueError(f"{method} needs the trained {', '.join(missing)}")
    cost = inflated_costs(obstacle_grid(points_base, settings), settings)
    c_plan = global_plan(cost, np.asarray(goal_base, dtype=np.float64), settings)
    rasters = point_rasters(points_base, history_points, history_pose)
    plan, used_c, p = choose_plan(method, planners, rasters, state_vector(np.asarray(velocity), goal_base, c_plan),
                                  goal_base, c_plan)
    people = np.zeros((0, 4)) if people_base is None else np.asarray(people_base, dtype=np.float64).reshape(-1, 4)
    vetoed = not used_c and len(c_plan) >= 2 and not path_is_safe(plan, cost, people, settings)
    if len(people):  # C among tracked people is the backbone with their social layer (C's plan without it is the
        cost = np.maximum(cost, social_costs(people, settings))  # gate's input: what the gate learnt to judge)
        cost[near_people(people, settings, person_clearance_m)] = np.inf
    if vetoed or used_c:
        followed = global_plan(cost, np.asarray(goal_base, dtype=np.float64), settings) if len(people) else c_plan
        plan, used_c = (followed if len(followed) >= 2 else c_plan), True
    return HybridStep(plan, "classical" if used_c else "learned", p, c_plan, vetoed, cost)


def planners_checkpoint(planners: SocialPlanners, width: int) -> dict:
    """The hybrid's networks and threshold as a weights-only checkpoint (``planners_from_checkpoint``)."""
    if planners.gate is None or planners.bc_dn is None:
        raise ValueError("the hybrid needs the trained bc_dn and gate")
    return {"width": int(width), "threshold": float(planners.gate_threshold),
            "bc_dn": planners.bc_dn.state_dict(), "gate": planners.gate.state_dict()}


def planners_from_checkpoint(checkpoint: dict) -> SocialPlanners:
    """``SocialPlanners`` (bc_dn, gate, threshold) from ``planners_checkpoint``'s dict."""
    try:
        bc_dn, gate = SocialNet(BC_OUTPUTS, int(checkpoint["width"])), SocialNet(1, int(checkpoint["width"]))
        bc_dn.load_state_dict(checkpoint["bc_dn"])
        gate.load_state_dict(checkpoint["gate"])
        threshold = float(checkpoint["threshold"])
    except (KeyError, RuntimeError, TypeError, ValueError) as err:
        raise ValueError(f"not a hybrid planner checkpoint: {err}") from None
    bc_dn.eval()
    gate.eval()
    return SocialPlanners(bc_dn=bc_dn, gate=gate, gate_threshold=threshold)
