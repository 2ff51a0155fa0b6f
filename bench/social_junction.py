"""``bench social``'s T-junction part (dissertation chapter 6): scripted demonstrations that yield or pass,
``simple_bc``, ``gmm_bc`` and ``diffusion`` trained on them, and how often each, driving the simulated
robot, yields, passes, gets nowhere or touches the person. Demonstrations, policies and trials are cached
under ``--cache`` keyed by the code they came from."""

from __future__ import annotations

import hashlib
import json
import logging
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from alignav.models.path_policies import POLICY_KINDS, PathPolicy, train_path_policy
from alignav.models.social_config import PATH_POLICY_TRAINING, NetTraining

log = logging.getLogger(__name__)

DEMO_TRIALS = 40
JUNCTION_SOURCES = ("sim", "models/social_force.py", "models/costmap.py")
POLICY_SOURCES = ("models/path_policies.py", "models/social_config.py")


def junction_demos(cache: Path, trials: int = DEMO_TRIALS) -> tuple[np.ndarray, np.ndarray, list[str], str]:
    from alignav.bench.representation import source_digest
    from alignav.sim.t_junction import demonstrations
    key = f"{source_digest(*JUNCTION_SOURCES)}-{trials}"
    path = cache / "social" / f"junction-demos-{key}.npz"
    if path.exists():
        with np.load(path) as f:
            return f["obs"], f["paths"], [str(m) for m in f["modes"]], key
    with tqdm(total=trials, desc="T-junction demonstrations", unit="run") as bar:
        obs, paths, modes = demonstrations(trials, on_run=lambda mode: bar.update(1))
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path.with_suffix(".partial.npz"), obs=obs, paths=paths, modes=np.array(modes))
    path.with_suffix(".partial.npz").rename(path)
    return obs, paths, modes, key


def junction_policy(kind: str, obs: np.ndarray, paths: np.ndarray, cache: Path, demo_key: str,
                    config: NetTraining) -> tuple[PathPolicy, dict, str]:
    from alignav.bench.representation import source_digest
    cfg = hashlib.sha1(json.dumps(config.to_dict(), sort_keys=True).encode()).hexdigest()[:6]
    key = f"{demo_key}-{source_digest(*POLICY_SOURCES)}{cfg}"
    path = cache / "social" / f"junction-policy-{key}-{kind}.pt"
    if path.exists():
        saved = torch.load(path, weights_only=True)
        policy = PathPolicy(kind, obs.shape[1], config.width)
        policy.load_state_dict(saved["state"])
        policy.eval()
        return policy, saved["info"], key
    bar = tqdm(total=config.epochs, desc=f"training {kind}", unit="epoch", leave=False)
    t0 = time.perf_counter()
    policy, history = train_path_policy(kind, obs, paths, config, on_epoch=lambda e, n, loss: bar.update(1))
    bar.close()
    info = {"states": int(len(obs)), "train_seconds": time.perf_counter() - t0, "first_loss": history[0],
            "final_loss": history[-1], "config": config.to_dict()}
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"state": policy.state_dict(), "info": info}, path.with_suffix(".partial"))
    path.with_suffix(".partial").rename(path)
    return policy, info, key


def junction_trial(kind: str, policy: PathPolicy, trial: int, cache: Path, key: str) -> dict:
    from alignav.sim.t_junction import drive_junction, policy_driver
    path = cache / "social" / f"junction-trial-{key}-{kind}-{trial}.json"
    if path.exists():
        return json.loads(path.read_text())
    run = drive_junction(1000 + trial, policy_driver(policy, draw_seed=trial))
    out = {"mode": run.mode, "collisions": run.collisions, "reached": run.reached,
           "min_person_distance_m": run.min_person_distance_m, "robot_path": run.robot[:, :2].round(3).tolist(),
           "person_path": run.person.round(3).tolist()}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out))
    return out


def t_junction(cache: Path, trials: int, methods: tuple[str, ...] = POLICY_KINDS,
               config: NetTraining = PATH_POLICY_TRAINING) -> tuple[dict, dict]:
    """``{METHOD: {yield, pass, none, collide, reached, trials}}`` and the demonstrations' and trainings' figures;
    the second holds each method's first trial's paths for the plot."""
    obs, paths, modes, demo_key = junction_demos(cache)
    out: dict = {"demonstrations": {"runs": len(modes), "states": int(len(obs)),
                                    "modes": {m: modes.count(m) for m in ("yield", "pass", "none")}}}
    firsts = {}
    for kind in methods:
        policy, info, key = junction_policy(kind, obs, paths, cache, demo_key, config)
        runs = [junction_trial(kind, policy, t, cache, key) for t in tqdm(range(trials), desc=f"t_junction {kind}",
                                                                         unit="trial")]
        out[kind] = {"yield": sum(r["mode"] == "yield" for r in runs), "pass": sum(r["mode"] == "pass" for r in runs),
                     "none": sum(r["mode"] == "none" for r in runs), "collide": sum(r["collisions"] > 0 for r in runs),
                     "reached": sum(bool(r["reached"]) for r in runs), "trials": len(runs),
                     "min_person_distance_m": float(min(r["min_person_distance_m"] for r in runs)), "training": info}
        firsts[kind] = runs
    return out, firsts
