"""The learned social planners in ``bench social``'s offline part: data, training and scores (chapter 5).

Training states: every state (stride TRAIN_STRIDE) of the people of the training scenes whose tracks start
before the scene's last fifth: the in-distribution test split is those who come later, and the
out-of-distribution scenes are never seen. Each state's label is whether C (``classical``) was within
COMPLIANT_EPSILON_M of the person; D^N is the states where it was not.

- ``bc``: L_theta trained on all training states; ``bc_dn``: on D^N only (the thesis's L);
- ``hybrid``: F = C where the gate M_phi (trained on all states and their labels) says compliant, else bc_dn.

A seeded ``models.social_training.VALIDATION_SHARE`` of the training people (whole tracks) is held back from all three: each keeps the
epoch best on them, and the gate's threshold is the one at which F is compliant on the most of them
(``models.social_bc.choose_threshold``, from the gate's probabilities and bc_dn's plans there).

Trained networks are cached under ``--cache`` keyed by the training data, the code and the settings.
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from alignav.models.medirl import CostNet, base_costs, demo_visitation, goal_cell, medirl_costs, medirl_plan, train_medirl
from alignav.models.social import SocialDemos
from alignav.models.social_bc import (
    COMPLIANT_EPSILON_M,
    SocialNet,
    SocialPlanners,
    compliant_labels,
    compliant_probability,
    hybrid_choice,
    predict,
    split_bc_output,
)
from alignav.models.social_config import MEDIRL_TRAINING, NetTraining
from alignav.models.social_features import StateSet, commands_from_output, path_from_output, state_set
from alignav.models.social_training import gate_threshold, train_social_net, validation_people

log = logging.getLogger(__name__)

LEARNED_METHODS = ("bc", "bc_dn", "hybrid", "medirl")
MEDIRL_STATES = 3000  # MEDIRL trains on this many of the training states (drawn, seeded): its value iteration is dear
TRAIN_STRIDE = 1
# The code each trained network depends on (its cache key): a change to MEDIRL does not retrain the others.
LEARN_SOURCES = {"bc": ("models/social_bc.py", "models/social_features.py", "models/social_config.py",
                        "models/social_training.py"),
                 "medirl": ("models/medirl.py", "models/social_features.py", "models/classical.py",
                            "models/social_config.py")}
NETWORKS = ("bc", "bc_dn", "gate", "medirl")


def train_learned(train: StateSet | None, cache: Path, key: str, config: NetTraining,
                  validation: StateSet | None = None) -> tuple[dict[str, torch.nn.Module], dict]:
    """bc, bc_dn, the gate and MEDIRL trained on ``train`` (each keeping its best epoch on ``validation``), or
    loaded from the cache (``train`` None), with their training figures and the gate's threshold."""
    nets: dict[str, torch.nn.Module] = {}
    info: dict = {}
    for name in NETWORKS:
        path = cache / "social" / f"learned-{network_key(key, name, config)}-{name}.pt"
        if path.exists():
            saved = torch.load(path, weights_only=True)
            net = CostNet(saved["width"]) if name == "medirl" else SocialNet(saved["outputs"], config.width)
            net.load_state_dict(saved["state"])
            net.eval()
            nets[name], info[name] = net, saved["info"]
            continue
        if train is None:
            raise FileNotFoundError(f"{path} is not in the cache and no training states were given")
        bar = tqdm(total=config.epochs, desc=f"training {name}", unit="epoch", leave=False)
        step = lambda e, n, loss, bar=bar: (bar.update(1), bar.set_postfix(loss=f"{loss:.4f}"))  # noqa: E731
        t0 = time.perf_counter()
        extra: dict = {}
        if name == "medirl":
            bar.total = MEDIRL_TRAINING.epochs
            net, history, states = _train_medirl(train, step)
            extra = {"final_loss": history[-1], "first_loss": history[0]}
        else:
            net, record, states = train_social_net(name, train, validation, config, step)
            extra = {"final_loss": record.loss[-1], "first_loss": record.loss[0], "kept_epoch": record.kept_epoch,
                     "validation_loss": record.validation_loss}
            if name == "gate":
                extra |= gate_threshold(net, nets["bc_dn"], validation)
        bar.close()
        info[name] = {"states": int(states), "train_seconds": time.perf_counter() - t0, **extra,
                      "config": MEDIRL_TRAINING.to_dict() if name == "medirl" else config.to_dict()}
        path.parent.mkdir(parents=True, exist_ok=True)
        shape = {"width": MEDIRL_TRAINING.width} if name == "medirl" else {"outputs": net.head[-1].out_features}
        torch.save(shape | {"state": net.state_dict(), "info": info[name]}, path.with_suffix(".partial"))
        path.with_suffix(".partial").rename(path)
        nets[name] = net
        log.info("trained %s on %d states in %.0f s", name, states, info[name]["train_seconds"])
    info["training_states"] = info["bc"]["states"]
    info["validation_states"] = info["gate"].get("validation_states", 0)
    info["medirl_states"] = info["medirl"]["states"]
    info["non_compliant_states"] = info["bc_dn"]["states"]
    info["epsilon_m"] = COMPLIANT_EPSILON_M
    return nets, info


def _train_medirl(train: StateSet, step) -> tuple[CostNet, list[float], int]:
    """MEDIRL on MEDIRL_STATES of the training states (all where fewer)."""
    rows = np.sort(np.random.default_rng(0).permutation(len(train))[:MEDIRL_STATES])
    part = train.select(rows)
    base = np.stack([base_costs(r[0] > 0) for r in part.rasters])
    goals = np.stack([goal_cell(g) for g in part.goals])
    mu = np.stack([demo_visitation(path_from_output(p, g)) for p, g in zip(part.paths, part.goals)])
    net, history = train_medirl(part.rasters, base, goals, mu, MEDIRL_TRAINING, on_epoch=step)
    return net, history, len(part)


def learned_scores(demos: SocialDemos, rows: np.ndarray, states: StateSet, classical: dict[str, np.ndarray],
                   nets: SocialPlanners) -> dict[str, dict[str, np.ndarray]]:
    """Per method, ``d`` and ``l2`` of ``demos``' states ``rows`` (NaN elsewhere: training states are not
    scored), and for ``hybrid`` which branch ran (``classical``: True where C) and the gate's label."""
    from alignav.bench.social import command_l2
    from alignav.models.drive import hausdorff_m
    from alignav.models.social import densify
    out: dict[str, dict[str, np.ndarray]] = {}
    if len(rows) == 0:
        nan = np.full(len(demos), np.nan)
        return {m: {"d": nan.copy(), "l2": nan.copy()} for m in LEARNED_METHODS}
    for name in ("bc", "bc_dn"):
        net = getattr(nets, name)
        assert net is not None
        raw = predict(net, states.rasters, states.vectors)
        path_off, cmds = split_bc_output(torch.from_numpy(raw))
        d, l2 = np.full(len(demos), np.nan), np.full(len(demos), np.nan)
        for k, i in enumerate(rows):
            plan = path_from_output(path_off[k].numpy(), demos.goal[i])
            d[i] = hausdorff_m(densify(plan), densify(demos.path_of(i)))
            l2[i] = command_l2(demos, i, commands_from_output(cmds[k].numpy(), demos.velocity[i]))
        out[name] = {"d": d, "l2": l2}
    if nets.medirl is not None:
        assert isinstance(nets.medirl, CostNet)
        d = np.full(len(demos), np.nan)
        for at in range(0, len(rows), 256):
            chunk = slice(at, at + 256)
            base = np.stack([base_costs(r[0] > 0) for r in states.rasters[chunk]])
            costs = medirl_costs(nets.medirl, states.rasters[chunk], base)
            for cost, i in zip(costs, rows[chunk]):
                d[i] = hausdorff_m(densify(medirl_plan(cost, demos.goal[i])), densify(demos.path_of(i)))
        out["medirl"] = {"d": d, "l2": np.full(len(demos), np.nan)}  # a global planner: no commands of its own
    assert nets.gate is not None
    use_c = hybrid_choice(compliant_probability(nets.gate, states.rasters, states.vectors), nets.gate_threshold)
    branch = np.zeros(len(demos), bool)
    branch[rows] = use_c
    label = np.zeros(len(demos), bool)
    label[rows] = compliant_labels(classical["d"][rows]).astype(bool)
    pick = lambda a, b: np.where(branch, a, b)  # noqa: E731
    out["hybrid"] = {"d": np.where(np.isnan(out["bc_dn"]["d"]), np.nan, pick(classical["d"], out["bc_dn"]["d"])),
                     "l2": np.where(np.isnan(out["bc_dn"]["d"]), np.nan, pick(classical["l2"], out["bc_dn"]["l2"])),
                     "classical": branch, "label": label}
    return out


def gate_summary(scored: list[tuple[np.ndarray, dict]]) -> dict:
    """M's accuracy against the labels and how often each branch ran, over (rows, hybrid scores) pairs."""
    branch = np.concatenate([h["classical"][rows] for rows, h in scored]) if scored else np.zeros(0, bool)
    label = np.concatenate([h["label"][rows] for rows, h in scored]) if scored else np.zeros(0, bool)
    n = len(branch)
    return {"n": int(n), "accuracy": float((branch == label).mean()) if n else float("nan"),
            "classical_share": float(branch.mean()) if n else float("nan"),
            "learned_share": float(1 - branch.mean()) if n else float("nan"),
            "compliant_share": float(label.mean()) if n else float("nan")}


def trained_planners(data: Path, cache: Path, config: NetTraining) -> tuple[SocialPlanners, dict]:
    """bc, bc_dn and the gate trained on the training scenes of ``data`` (``TRAIN_SCENES``' early tracks, every
    TRAIN_STRIDE-th state), or loaded from the cache, and their training figures."""
    from alignav.bench.representation import source_digest
    from alignav.bench.social import OFFLINE_SOURCES, TRAIN_SCENES, _split, classical_outputs, scene_demos
    from alignav.store.pedestrians import scene_files
    files = {n: p for n, p in scene_files(data).items() if n in TRAIN_SCENES}
    if not files:
        raise ValueError(f"no training scene ({', '.join(TRAIN_SCENES)}) in {data}: the learned methods need one")
    digest = hashlib.sha1(b"".join(p.read_bytes() for p in scene_files(data).values())).hexdigest()[:8] + \
        source_digest(*OFFLINE_SOURCES)
    key = hashlib.sha1(json.dumps(config.to_dict(), sort_keys=True).encode() + digest.encode()).hexdigest()[:8]
    parts, people = [], []
    if not all((cache / "social" / f"learned-{network_key(key, n, config)}-{n}.pt").exists() for n in NETWORKS):
        for name, path in files.items():
            every, duration = scene_demos(path, TRAIN_STRIDE)
            early = every.select(_split(every, duration)[0])
            c_out = classical_outputs(early, "classical", cache, f"{name}-{digest}-s{TRAIN_STRIDE}-early")
            parts.append(state_set(early, c_out["plan"], c_out["d"]))
            people += [f"{name}/{p}" for p in early.person]
    train = validation = None
    if parts:
        every_state = StateSet(*(np.concatenate([getattr(p, f) for p in parts]) for f in StateSet.__dataclass_fields__))
        held = validation_people(np.array(people))
        train, validation = every_state.select(np.flatnonzero(~held)), every_state.select(np.flatnonzero(held))
    nets, info = train_learned(train, cache, key, config, validation)
    # The closed-loop trials' key: the training data and the networks' code (a retrained network drives anew).
    drove = hashlib.sha1("".join(network_key(key, n, config) for n in NETWORKS).encode()).hexdigest()[:8]
    planners = SocialPlanners(nets["bc"], nets["bc_dn"], nets["gate"], nets["medirl"],
                              gate_threshold=float(info["gate"].get("threshold", 0.5)))
    return planners, info | {"key": f"{key}{drove}"}


def network_key(data_key: str, name: str, config: NetTraining) -> str:
    """A trained network's cache key: its training data (and settings) and the code it depends on."""
    from alignav.bench.representation import source_digest
    if name == "medirl":
        settings = hashlib.sha1(json.dumps(MEDIRL_TRAINING.to_dict(), sort_keys=True).encode()).hexdigest()[:4]
        return f"{data_key}{source_digest(*LEARN_SOURCES['medirl'])}{settings}"
    return f"{data_key}{source_digest(*LEARN_SOURCES['bc'])}"
