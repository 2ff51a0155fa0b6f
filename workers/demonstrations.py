"""Demonstrations filmed in the simulator: ``film_demonstration`` (what ``alignav sim demonstrate``, the VOILA
benchmark and the service's ``record_demonstration`` job all call, so a demonstration made any of these ways is
the same video) and that job. The simulator is imported inside them: a worker that never films never loads it.
"""

from __future__ import annotations

import hashlib
import shutil
from collections.abc import Callable
from pathlib import Path

from alignav.store.db import Job
from alignav.store.service import Service


def film_demonstration(spec, agent: str, out: str | Path, seed: int = 0, renderer: str = "tiny",
                       progress: bool = False) -> dict:
    """Walk (``walker``, a person filming with a phone) or drive (``robot``) ``spec``'s route and write the
    demonstration: the MP4 at ``out``, its true path beside it (``<stem>.path.json``, evaluation only).
    Returns what was made: video, path, frames, width, height, length_m."""
    import numpy as np
    from tqdm import tqdm

    from alignav.sim.demonstrate import demo_poses, render_demo
    from alignav.sim.scene import Scene
    from alignav.store.demos import write_demo_path, write_demo_video
    poses = demo_poses(spec, agent, seed)
    with Scene(spec, seed=seed, renderer=renderer) as scene:
        frames = list(tqdm(render_demo(scene, agent, poses), total=len(poses), unit="frame",
                           desc=f"{agent} in {spec.name}", disable=not progress))
    video = write_demo_video(out, frames)
    path = write_demo_path(video, poses, {"world": spec.name, "agent": agent, "seed": seed})
    length = float(np.linalg.norm(np.diff(poses[:, 1:3], axis=0), axis=1).sum())
    return {"video": video, "path": path, "frames": len(frames), "width": frames[0].shape[1],
            "height": frames[0].shape[0], "length_m": length}


def record_demonstration_job(service: Service, job: Job, report: Callable[[float, str], None]) -> str:
    from alignav.sim.worlds import load_world
    world, agent = job.params["world"], job.params["agent"]
    spec = load_world(world)
    report(0.1, f"the {agent} goes along {world}'s route")
    folder = service.artifacts.work_dir("demonstrations", job.target_id)
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    try:
        made = film_demonstration(spec, agent, folder / f"{world}-{agent}.mp4")
        report(0.9, "storing the demonstration")
        digest = hashlib.sha256(made["video"].read_bytes()).hexdigest()
        if service.artifacts.path("demonstrations", job.target_id).exists():  # an earlier attempt stored it
            row = service.policies.get_demonstration(job.target_id)
        else:
            row, _ = service.policies.add_demonstration(made["video"], f"{world} ({agent}, simulated)", digest,
                                                        made["video"].name, world=world, true_path=made["path"],
                                                        demo_id=job.target_id)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return f"demonstration {row.id}: {row.frames} frames, {made['length_m']:.1f} m"
