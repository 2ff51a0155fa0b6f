"""The social planner's job: the hybrid (bc_dn, the gate and its threshold) learned from social datasets
(``models.social_training.train_hybrid``), written as one artifact: ``planner.pt`` (weights only) and
``metrics.json`` (its lineage and what training measured).

Training runs in memory and the artifact is written whole or not at all, so a killed worker's retry simply
trains again; one that died after writing it and before recording it finds it and records it.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable

import torch

from alignav.models.errors import DatasetError
from alignav.models.social import concatenate_demos
from alignav.models.social_config import NetTraining
from alignav.models.social_training import planners_checkpoint, train_hybrid
from alignav.store.db import Job
from alignav.store.service import Service
from alignav.store.social_demos import load_demos
from alignav.store.social_planners import METRICS_FILE, PLANNER_FILE

log = logging.getLogger(__name__)

# The share of the job's progress each stage of train_hybrid ends at (C labels every state, then two networks).
STAGES = {"classical": (0.0, 0.3), "bc_dn": (0.3, 0.65), "gate": (0.65, 0.95)}


def train_social_planner_job(service: Service, job: Job, report: Callable[[float, str], None]) -> str:
    store = service.social
    planner = store.get_planner(job.target_id)
    final = store.planner_dir(planner.id)
    if not final.exists():  # else an earlier attempt wrote it and died before recording it
        report(0.01, f"reading {len(planner.dataset_ids)} dataset(s)")
        demos = concatenate_demos([load_demos(store.dataset_file(d))[0] for d in planner.dataset_ids])
        config = NetTraining(**planner.config)

        def progress(stage: str, done: int, total: int) -> None:
            lo, hi = STAGES.get(stage, (0.0, 0.95))
            what = "C in each demonstrator's place" if stage == "classical" else f"{stage}: epoch"
            report(lo + (hi - lo) * done / max(total, 1), f"{what} {done} of {total}")
        t0 = time.perf_counter()
        try:
            planners, metrics = train_hybrid(demos, planner.epsilon_m, config, on_progress=progress)
        except ValueError as err:  # data it cannot learn from: the planner fails with why
            store.planner_failed(planner.id, str(err))
            raise DatasetError(f"social planner {planner.id}: {err}") from None
        metrics["train_seconds"] = time.perf_counter() - t0
        lineage = store.lineage(planner)
        with service.artifacts.writing("social_planners", planner.id) as tmp:
            torch.save(planners_checkpoint(planners, config.width), tmp / PLANNER_FILE)
            (tmp / METRICS_FILE).write_text(json.dumps({"planner_id": planner.id, "version": planner.version,
                                                        "lineage": lineage, "training": metrics}, indent=1))
    training = json.loads((final / METRICS_FILE).read_text())["training"]
    store.planner_trained(planner.id, training)
    return (f"trained on {training['states']} states ({training['non_compliant_share']:.0%} where C strays more than "
            f"{planner.epsilon_m:g} m); gate threshold {training['threshold']:.2f}")
