"""One function per job kind, and ``run_job`` that claims a job by ID, runs it and records how it ended.

A run holds its job through a claim token and a heartbeat (a thread beats every few seconds, and every
progress report beats too). When the worker dies the heartbeat stops and the service's reaper
re-queues or fails the job; a run whose claim was taken stops at its next report. Outputs are built
under the artifact store's ``work/`` and moved into place in one rename at the very end, so a killed
run leaves no artifact and changes no row; a re-queued training run resumes from its last checkpoint.
"""

from __future__ import annotations

import json
import logging
import shutil
import threading
from collections.abc import Callable

from alignav.models.errors import AlignavError
from alignav.models.sterling import TrainConfig
from alignav.store.background import record_background_error
from alignav.store.datasets import build_dataset
from alignav.store.db import Job
from alignav.store.errors import JobCancelled, JobLost
from alignav.store.service import Service

from .adaptation import adapt_model_job
from .clustering import cluster, fit_ranking_utility
from .demonstrations import record_demonstration_job
from .policies import train_policy_job
from .social_planners import train_social_planner_job
from .training import train_model

log = logging.getLogger(__name__)

HEARTBEAT_S = 3.0


class UnknownJobKind(AlignavError):
    """A job this worker has no function for: queued by a newer release than the worker's, most likely."""


def build_dataset_job(service: Service, job: Job, report: Callable[[float, str], None]) -> str:
    ds = service.get_dataset(job.target_id)
    work = service.artifacts.work_dir("datasets", ds.id)
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    report(0.05, "reading recordings")
    manifest = build_dataset(service.recording_paths(ds), service.profile(ds.profile), work / "dataset",
                             progress=False, on_progress=lambda f: report(f, "cutting views"))
    service.artifacts.commit_dir(work / "dataset", "datasets", ds.id)
    shutil.rmtree(work, ignore_errors=True)
    service.dataset_built(ds.id, manifest["counts"])
    c = manifest["counts"]
    return f"{c['samples']} samples, {c['views']} views"


def train_model_job(service: Service, job: Job, report: Callable[[float, str], None]) -> str:
    model = service.get_model(job.target_id)
    config = TrainConfig.from_dict(model.config)
    dataset_dir = service.artifacts.path("datasets", model.dataset_id)
    work = service.artifacts.work_dir("models", model.id)  # kept across attempts: checkpoints resume
    trained = work / "model"
    if not (trained / "weights.pt").exists():
        work.mkdir(parents=True, exist_ok=True)
        train_model(dataset_dir, trained, config, progress=False,
                    on_epoch=lambda e, n, loss: report(0.9 * e / n, f"training: epoch {e}/{n}, loss {loss:.3f}"))
    report(0.92, "clustering")
    shutil.rmtree(trained / "clusters", ignore_errors=True)
    summary = cluster(trained, dataset_dir)
    metrics = json.loads((trained / "metrics.json").read_text())
    service.artifacts.commit_dir(trained, "models", model.id)
    shutil.rmtree(work, ignore_errors=True)
    # Ground-truth tags ride along where the recordings had them (simulator runs): evaluation and the
    # benchmarks' scripted operator use them; the UI does not show them to the operator.
    clusters = [{k: c[k] for k in ("id", "size", "samples_png", "tags") if k in c} for c in summary["clusters"]]
    service.model_trained(model.id, clusters, {k: metrics[k] for k in ("final_loss", "train_seconds",
                                                                         "visual_parameters", "train_samples")})
    return f"trained {config.epochs} epochs; {summary['k']} clusters"


def fit_utility_job(service: Service, job: Job, report: Callable[[float, str], None]) -> str:
    revision, ranking = int(job.params["revision"]), job.params["ranking"]
    out = service.utility_dir(job.target_id, revision)
    if out.exists():  # fitted by an earlier attempt that died before it was recorded
        fitted = json.loads((out / "utility.json").read_text())
    else:
        work = service.artifacts.work_dir("utilities", f"{job.target_id}-r{revision}")
        shutil.rmtree(work, ignore_errors=True)
        work.mkdir(parents=True)
        report(0.1, "fitting the utility")
        fitted = fit_ranking_utility(service.model_dir(job.target_id), ranking, out=work / "utility")
        service.artifacts.commit_dir(work / "utility", "utilities", f"{job.target_id}/r{revision}")
        shutil.rmtree(work, ignore_errors=True)
    service.utility_fitted(job.target_id, revision, fitted)
    return f"utility fitted for ranking revision {revision}"


JOB_KINDS: dict[str, Callable[[Service, Job, Callable[[float, str], None]], str]] = {
    "build_dataset": build_dataset_job,
    "train_model": train_model_job,
    "fit_utility": fit_utility_job,
    "adapt_model": adapt_model_job,
    "record_demonstration": record_demonstration_job,
    "train_policy": train_policy_job,
    "train_social_planner": train_social_planner_job,
}


class _Heartbeat:
    """Beats for a run in a thread; progress reports go through ``report`` (which also checks cancel)."""

    def __init__(self, service: Service, job: Job):
        self.service, self.job = service, job
        self.stop = threading.Event()
        self.lost = threading.Event()
        self.thread = threading.Thread(target=self._beat, daemon=True, name=f"heartbeat-{job.id}")

    def _beat(self) -> None:
        while not self.stop.wait(HEARTBEAT_S):
            try:
                self.service.jobs.heartbeat(self.job)
            except JobCancelled:
                pass  # seen by the next report
            except JobLost:
                self.lost.set()
                return
            except Exception:  # a locked DB for a moment: try again at the next beat
                record_background_error("heartbeat", log)

    def report(self, progress: float, message: str) -> None:
        if self.lost.is_set():
            raise JobLost(f"job {self.job.id} is no longer held by this run")
        self.service.jobs.heartbeat(self.job, progress, self.service.public_message(message))


def run_job(service: Service, job_id: str, worker: str | None = None) -> str | None:
    """Run one job to its end; returns its final state, or None if it was not there to claim."""
    job = service.jobs.claim(job_id, worker)
    if job is None:
        return None
    runner = JOB_KINDS.get(job.kind)
    beat = _Heartbeat(service, job)
    beat.thread.start()
    try:
        if runner is None:
            raise UnknownJobKind(f"unknown job kind {job.kind!r}: this worker runs {', '.join(JOB_KINDS)} "
                                 "(is it older than the API that queued the job?)")
        message = runner(service, job, beat.report)
        state = "succeeded"
    except JobLost:
        return None  # another run owns it now; record nothing
    except JobCancelled:
        state, message = "cancelled", "cancelled"
        _discard_work(service, job)
    except UnknownJobKind as err:  # not the job's fault but the deployment's: counted where it is watched
        record_background_error("unknown job kind", log)
        state, message = "failed", str(err)
    except AlignavError as err:
        state, message = "failed", str(err)
        _discard_work(service, job)
    except Exception as err:  # a bug: the trace goes to the worker's log (readers of the job see no code paths)
        record_background_error(f"job {job.kind} {job.id}", log)
        state, message = "failed", f"internal error: {err.__class__.__name__}: {err} (the worker's log has the traceback)"
        _discard_work(service, job)
    finally:
        beat.stop.set()
    service.jobs.finish(job, state, service.public_message(message))
    return state


def _discard_work(service: Service, job: Job) -> None:
    kind = {"build_dataset": "datasets", "train_model": "models", "adapt_model": "models", "train_policy": "policies",
            "record_demonstration": "demonstrations", "train_social_planner": "social_planners"}.get(job.kind)
    if kind is not None:
        shutil.rmtree(service.artifacts.work_dir(kind, job.target_id), ignore_errors=True)
