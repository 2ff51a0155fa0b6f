"""The hybrid social planner from demonstrations to trained networks (dissertation chapter 5): what the benchmark,
the service's training job and the simulator's loop share.

- ``classical_in_place``: C in a demonstrator's place (its scan, velocity and goal): its plan and command, and
  the Hausdorff distance of the plan from the path the demonstrator took: the gate's label is d <= epsilon.
- ``validation_people``: the seeded share of demonstrators held back, whole tracks, to choose epochs and the
  gate's threshold.
- ``gate_threshold``: ``choose_threshold`` fed with the gate's probabilities and bc_dn's plans on held-out states.
- ``train_hybrid``: L on D^N (bc_dn), the gate M and its threshold, from one set of demonstrations.
- ``planners_checkpoint`` / ``planners_from_checkpoint``: the trained hybrid as weights only.

One planning cycle on a live robot with the trained planners is ``models.social_step``'s.

Arrays in, networks and dicts out: nothing here reads files or knows of the queue.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from .classical import (
    ClassicalSettings,
    classical_step,
)
from .drive import hausdorff_m
from .social import SocialDemos, densify, scan_points
from .social_bc import (
    BC_OUTPUTS,
    COMPLIANT_EPSILON_M,
    SocialNet,
    SocialPlanners,
    choose_threshold,
    compliant_labels,
    compliant_probability,
    hybrid_choice,
    predict,
    split_bc_output,
    train_bc,
    train_gate,
)
from .social_config import BC_TRAINING, NetTraining
from .social_features import PLAN_POINTS, StateSet, path_from_output, resample_path, state_set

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
