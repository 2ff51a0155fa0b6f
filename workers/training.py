"""The train-encoder job: train a terrain model on a dataset into a model artifact directory.

Artifact (immutable once complete): ``weights.pt`` (state dicts), ``config.json``, ``metrics.json``
(loss curve, seconds, parameter count), ``lineage.json`` (dataset path, its manifest's source bags and
counts), ``loss.png``, ``calibration_views.npy`` (256 training views that calibrate the int8 encoder
the server runs). Training runs in ``MODEL.partial/`` with a checkpoint every few epochs (model,
optimiser and random-generator state); a run killed part-way resumes from its last checkpoint when
started again with the same arguments, and the folder is renamed to ``MODEL`` only when complete.

Where the config distills (``TrainConfig.serve_arch``, the default), the trained visual encoder is then
taught to a lighter one (``models/distill.py``) with checkpoints of its own (``distill_checkpoint.pt``);
``weights.pt`` holds the distilled encoder, the one the model serves and clusters with, and
``teacher.pt`` the encoder STERLING trained (the representation benchmark scores both), unless the
student falls short of ``TrainConfig.distill_min_cosine`` (a short training's): then the trained
encoder serves and ``metrics.json`` says why.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from alignav.models.distill import agreement, distillation_step_loss
from alignav.models.encoders import VisualEncoder, count_parameters, ipt_modalities, prepare_patches
from alignav.models.errors import DatasetError, ModelError
from alignav.models.sterling import TerrainModel, TrainConfig, training_loss, view_pairs
from alignav.store.datasets import Dataset, open_dataset
from alignav.store.registry import load_checkpoint

log = logging.getLogger(__name__)

CHECKPOINT = "checkpoint.pt"
DISTILL_CHECKPOINT = "distill_checkpoint.pt"
TEACHER = "teacher.pt"
CALIBRATION_VIEWS = 256


def dataset_modalities(ds: Dataset) -> list[tuple[list[int], int]]:
    sources = [c["source"] for c in ds.manifest["profile"]["ipt"]["channels"]]
    return ipt_modalities(sources, ds.manifest["ipt"]["valid_bins"])


def _atomic_save(obj, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def _view_pair_batches(ds: Dataset, idx: np.ndarray, rng: np.random.Generator, config: TrainConfig,
                       steps_per_epoch: int):
    """One epoch's batches of ``idx`` in a fresh random order, each with the two views paired per sample
    (``view_pairs``): (batch, first views' rows, second views' rows)."""
    order = rng.permutation(idx)
    for s in range(steps_per_epoch):
        batch = order[s * config.batch_size:(s + 1) * config.batch_size]
        yield batch, *view_pairs(ds.offsets, batch, rng, config.view_gap)


def train_model(dataset_dir: str | Path, out: str | Path, config: TrainConfig, progress: bool = True,
                samples: np.ndarray | None = None, stop_after_epochs: int | None = None,
                on_epoch: Callable[[int, int, float], None] | None = None) -> Path:
    """Train ``config.method`` on the dataset (optionally only on ``samples``); returns the artifact path.

    ``on_epoch(done, total, loss)`` is called after each epoch (a job reports it; it may raise to stop).

    ``stop_after_epochs`` ends the run early (leaving the checkpoint), as a kill would: for tests.
    """
    out = Path(out)
    if out.exists():
        raise ModelError(f"{out} exists already: a model artifact is never overwritten")
    ds = open_dataset(dataset_dir)
    idx = np.arange(len(ds)) if samples is None else np.asarray(samples)
    if len(idx) < config.batch_size // 4 or len(idx) < 4:
        raise DatasetError(f"{ds.root}: {len(idx)} samples are too few to train with batch {config.batch_size}")
    work = out.with_name(out.name + ".partial")
    torch.set_num_threads(max(1, os.cpu_count() or 1))
    torch.manual_seed(config.seed)
    model = TerrainModel(config.method, dataset_modalities(ds), config.visual_arch, config.projector_dim)
    model.visual.to(memory_format=torch.channels_last)
    opt = torch.optim.AdamW(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    rng = np.random.default_rng(config.seed)
    gen = torch.Generator().manual_seed(config.seed)
    history: list[dict] = []
    start_epoch, elapsed = 0, 0.0
    ckpt_path = work / CHECKPOINT
    if ckpt_path.exists():
        ckpt = load_checkpoint(ckpt_path)  # tensors and plain values only (weights_only)
        if ckpt["config"] != config.to_dict() or ckpt["dataset"] != str(ds.root.resolve()):
            raise ModelError(f"{work} holds a run with another config or dataset; remove it or use another --out")
        model.load_state_dict(ckpt["model"])
        opt.load_state_dict(ckpt["optimizer"])
        rng.bit_generator.state = ckpt["numpy_rng"]
        gen.set_state(ckpt["torch_rng"])
        torch.set_rng_state(ckpt["torch_global_rng"])
        history, start_epoch, elapsed = ckpt["history"], ckpt["epoch"], ckpt["seconds"]
    else:
        shutil.rmtree(work, ignore_errors=True)
        work.mkdir(parents=True)
        (work / "config.json").write_text(json.dumps(config.to_dict(), indent=1))

    ipt_all = torch.as_tensor(ds.ipt)
    total_epochs = config.epochs + (config.distillation_epochs if config.distills else 0)
    steps_per_epoch = max(1, len(idx) // config.batch_size)
    bar = tqdm(total=config.epochs, initial=start_epoch, desc=f"training {config.method}", unit="epoch",
               disable=not progress)
    model.train()
    for epoch in range(start_epoch, config.epochs):
        t0 = time.perf_counter()
        losses = []
        for batch, r1, r2 in _view_pair_batches(ds, idx, rng, config, steps_per_epoch):
            v1, v2 = prepare_patches(ds.views[r1]), prepare_patches(ds.views[r2])
            terms = training_loss(model, v1, v2, ipt_all[batch], config, gen)
            opt.zero_grad()
            terms["loss"].backward()
            opt.step()
            losses.append({k: float(v.detach()) for k, v in terms.items()})
        elapsed += time.perf_counter() - t0
        history.append({k: float(np.mean([d[k] for d in losses])) for k in losses[0]} | {"epoch": epoch + 1})
        bar.update(1)
        bar.set_postfix(loss=f"{history[-1]['loss']:.3f}")
        done = epoch + 1 == config.epochs
        if (epoch + 1) % config.checkpoint_every == 0 or done or stop_after_epochs == epoch + 1:
            _atomic_save({"config": config.to_dict(), "dataset": str(ds.root.resolve()), "model": model.state_dict(),
                          "optimizer": opt.state_dict(), "numpy_rng": rng.bit_generator.state,
                          "torch_rng": gen.get_state(), "torch_global_rng": torch.get_rng_state(),
                          "history": history, "epoch": epoch + 1, "seconds": elapsed}, ckpt_path)
        if stop_after_epochs is not None and epoch + 1 >= stop_after_epochs and not done:
            bar.close()
            return work
        if on_epoch is not None:
            on_epoch(epoch + 1, total_epochs, history[-1]["loss"])
    bar.close()
    distilled = None
    if config.distills:
        distilled = distill_visual(model.visual, ds, idx, config, work, progress, stop_after_epochs, on_epoch)
        if distilled is None:  # stopped part-way (stop_after_epochs)
            return work
    _finish(model, ds, config, history, elapsed, len(idx), work, distilled)
    os.replace(work, out)
    return out


def distill_visual(teacher: torch.nn.Module, ds: Dataset, idx: np.ndarray, config: TrainConfig, work: Path,
                   progress: bool = True, stop_after_epochs: int | None = None,
                   on_epoch: Callable[[int, int, float], None] | None = None) -> dict | None:
    """Teach ``teacher`` (trained, left unchanged) to a ``config.serve_arch`` encoder on the samples' views;
    returns the student and its record, or None when stopped part-way. Resumes from its own checkpoint in
    ``work``. Epochs count on from the training's in ``on_epoch`` and ``stop_after_epochs``."""
    assert config.serve_arch is not None
    teacher.eval()
    n_epochs, first = config.distillation_epochs, config.epochs
    steps_per_epoch = max(1, len(idx) // config.batch_size)
    torch.manual_seed(config.seed + 1)  # the student's initial weights
    student = VisualEncoder(arch=config.serve_arch).to(memory_format=torch.channels_last)
    opt = torch.optim.AdamW(student.parameters(), lr=config.distill_lr, weight_decay=config.weight_decay)
    # One cycle: a student from scratch reaches a median cosine of 0.997 to its teacher in 25 epochs.
    schedule = torch.optim.lr_scheduler.OneCycleLR(opt, config.distill_lr, total_steps=n_epochs * steps_per_epoch)
    rng = np.random.default_rng(config.seed + 1)
    gen = torch.Generator().manual_seed(config.seed + 1)
    history: list[dict] = []
    start, elapsed = 0, 0.0
    ckpt_path = work / DISTILL_CHECKPOINT
    if ckpt_path.exists():
        ckpt = load_checkpoint(ckpt_path)
        student.load_state_dict(ckpt["student"])
        opt.load_state_dict(ckpt["optimizer"])
        schedule.load_state_dict(ckpt["schedule"])
        rng.bit_generator.state = ckpt["numpy_rng"]
        gen.set_state(ckpt["torch_rng"])
        history, start, elapsed = ckpt["history"], ckpt["epoch"], ckpt["seconds"]
    bar = tqdm(total=n_epochs, initial=start, desc=f"distilling into {config.serve_arch}", unit="epoch",
               disable=not progress)
    student.train()
    for epoch in range(start, n_epochs):
        t0 = time.perf_counter()
        losses = []
        for _, r1, r2 in _view_pair_batches(ds, idx, rng, config, steps_per_epoch):
            loss = distillation_step_loss(student, teacher, prepare_patches(ds.views[np.concatenate([r1, r2])]),
                                          config.augment, gen)
            opt.zero_grad()
            loss.backward()
            opt.step()
            schedule.step()
            losses.append(float(loss.detach()))
        elapsed += time.perf_counter() - t0
        history.append({"distillation_loss": float(np.mean(losses)), "epoch": first + epoch + 1})
        bar.update(1)
        bar.set_postfix(loss=f"{history[-1]['distillation_loss']:.4f}")
        done = epoch + 1 == n_epochs
        stop = stop_after_epochs is not None and first + epoch + 1 >= stop_after_epochs and not done
        if (epoch + 1) % config.checkpoint_every == 0 or done or stop:
            _atomic_save({"student": student.state_dict(), "optimizer": opt.state_dict(),
                          "schedule": schedule.state_dict(), "numpy_rng": rng.bit_generator.state,
                          "torch_rng": gen.get_state(), "history": history, "epoch": epoch + 1,
                          "seconds": elapsed}, ckpt_path)
        if stop:
            bar.close()
            return None
        if on_epoch is not None:
            on_epoch(first + epoch + 1, first + n_epochs, history[-1]["distillation_loss"])
    bar.close()
    mid = ds.offsets[idx] + (ds.offsets[idx + 1] - ds.offsets[idx]) // 2  # one view a sample, un-augmented
    cosines = torch.cat([agreement(student, teacher, prepare_patches(ds.views[mid[i:i + 512]]))
                         for i in range(0, len(mid), 512)]).numpy()
    return {"student": student.eval(), "history": history, "seconds": elapsed,
            "median_cosine": float(np.median(cosines)), "p10_cosine": float(np.percentile(cosines, 10))}


def _finish(model: TerrainModel, ds: Dataset, config: TrainConfig, history: list[dict], seconds: float,
            n_train: int, work: Path, distilled: dict | None = None) -> None:
    metrics: dict = {"history": history, "final_loss": history[-1]["loss"], "train_samples": n_train}
    served_arch = config.visual_arch
    if distilled is not None:
        teacher = model.visual
        kept = distilled["median_cosine"] >= config.distill_min_cosine
        metrics["distillation"] = {
            "teacher_arch": config.visual_arch, "arch": config.deployed_arch, "epochs": config.distillation_epochs,
            "seconds": distilled["seconds"], "teacher_seconds": seconds, "history": distilled["history"],
            "final_loss": distilled["history"][-1]["distillation_loss"],
            "teacher_parameters": count_parameters(teacher),
            # On the training samples' un-augmented views (a fit, not a held-out figure)
            "median_cosine_to_teacher": distilled["median_cosine"], "p10_cosine_to_teacher": distilled["p10_cosine"],
            "kept": kept, "min_cosine": config.distill_min_cosine}
        if kept:
            torch.save({"visual_arch": config.visual_arch, "state": teacher.state_dict()}, work / TEACHER)
            model.visual = distilled["student"]  # what the model serves and clusters with
            served_arch = config.deployed_arch
        else:
            log.warning("the %s encoder distilled from the trained one reached a median cosine of %.3f to it, "
                        "below %.3f: the model serves the trained %s encoder", config.deployed_arch,
                        distilled["median_cosine"], config.distill_min_cosine, config.visual_arch)
        seconds += distilled["seconds"]
    torch.save({"method": config.method, "modalities": dataset_modalities(ds), "visual_arch": served_arch,
                "projector_dim": config.projector_dim, "state": model.state_dict()},
               work / "weights.pt")
    metrics |= {"train_seconds": seconds, "visual_parameters": count_parameters(model.visual)}
    (work / "metrics.json").write_text(json.dumps(metrics, indent=1))
    lineage = {"dataset": str(ds.root.resolve()), "dataset_bags": [b["path"] for b in ds.manifest["bags"]],
               "dataset_counts": ds.manifest["counts"], "method": config.method}
    (work / "lineage.json").write_text(json.dumps(lineage, indent=1))
    draw_loss_curve(history, work / "loss.png", config.method, distilled["history"] if distilled else None)
    # A few hundred of its own training views, to calibrate the int8 encoder the server runs.
    pick = np.random.default_rng(config.seed).choice(len(ds), min(CALIBRATION_VIEWS, len(ds)), replace=False)
    np.save(work / "calibration_views.npy", ds.views[ds.offsets[np.sort(pick)]])
    (work / CHECKPOINT).unlink(missing_ok=True)
    (work / DISTILL_CHECKPOINT).unlink(missing_ok=True)


def draw_loss_curve(history: list[dict], out: Path, title: str, distillation: list[dict] | None = None) -> None:
    """The training loss terms per epoch; beside them, where there was one, the distillation's loss."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2 if distillation else 1, figsize=(9 if distillation else 5, 3), squeeze=False)
    ax = axes[0, 0]
    epochs = [h["epoch"] for h in history]
    for key in [k for k in history[0] if k != "epoch"]:
        ax.plot(epochs, [h[key] for h in history], label=key)
    ax.set_xlabel("epoch")
    ax.set_ylabel("loss")
    ax.set_title(f"{title} training loss")
    ax.legend()
    if distillation:
        right = axes[0, 1]
        right.semilogy([h["epoch"] for h in distillation], [h["distillation_loss"] for h in distillation])
        right.set_xlabel("epoch")
        right.set_ylabel("1 - cosine to the trained encoder")
        right.set_title("distilled into the serving encoder")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
