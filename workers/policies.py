"""VOILA's policy job: learn a driving policy from a demonstration in a world (workers/voila.py's training).

The simulator is imported inside the job: a worker that never runs one never loads it.
"""

from __future__ import annotations

import json
import logging
import shutil
from collections.abc import Callable

from alignav.models.voila_config import VoilaConfig
from alignav.store.db import Job
from alignav.store.demos import read_demo_frames
from alignav.store.service import Service

from .voila import train_voila

log = logging.getLogger(__name__)


def train_policy_job(service: Service, job: Job, report: Callable[[float, str], None]) -> str:
    """Learn the policy named by the job from its demonstration in its world; a re-queued run resumes from the
    last checkpoint (the work folder is kept across attempts)."""
    from alignav.sim.worlds import load_world
    store = service.policies
    policy = store.get_policy(job.target_id)
    config = VoilaConfig.from_dict(policy.config)
    spec = load_world(policy.world)
    demo = store.get_demonstration(policy.demonstration_id)
    frames = read_demo_frames(store.demonstration_file(demo.id), demo.topic)
    final, work = store.policy_dir(policy.id), store.policy_work(policy.id)
    if not final.exists():  # else an earlier attempt committed it and died before recording it
        work.mkdir(parents=True, exist_ok=True)
        trained = work / "policy"
        if not trained.exists():
            report(0.02, "random rollouts and the autoencoder" if config.method == "voila" else "starting SAC")
            train_voila([(spec, frames)], trained, config, progress=False, live_episodes=True,
                        on_progress=lambda done, total: report(0.05 + 0.9 * done / total, f"SAC: step {done} of {total}"),
                        lineage={"demonstration_id": demo.id, "policy_id": policy.id})
        service.artifacts.commit_dir(trained, "policies", policy.id)
        shutil.rmtree(work, ignore_errors=True)
    metrics = json.loads((final / "metrics.json").read_text())
    rewards = [e["reward"] for e in metrics["episodes"]]
    tail = rewards[-max(1, len(rewards) // 10):] if rewards else [0.0]
    store.policy_trained(policy.id, {"env_steps": metrics["env_steps"], "episodes": len(rewards),
                                     "train_minutes": metrics["train_minutes"],
                                     "last_tenth_mean_reward": float(sum(tail) / len(tail))})
    return f"trained {metrics['env_steps']} steps in {metrics['train_minutes']:.1f} min; {len(rewards)} episodes"
