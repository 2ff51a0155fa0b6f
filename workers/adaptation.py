"""The adapt job (PATERN in the service): a ranked base model plus recordings of new ground -> a new model.

Steps: build the adaptation dataset; train PATERN- on the base model's dataset, its clusters as the
known terrains and the operator's ranking of them; encode the adaptation set's feel (its IPT spectra on
the base dataset's scale), cluster it and match each cluster to the nearest known terrain within the
threshold; retrain f_vis on the aggregated samples (PATERN+); write the model artifact. The new model's
clusters are the base model's (ids kept) followed by one per adaptation cluster, each with its report:
nearest known terrain, distance, inherited preference, or ``needs_operator``. Where nobody must be asked,
its ranking is the base ranking with each new cluster tied to the terrain it inherited from and its
utility is fitted at once; deploying it is the operator's approval (or the policy's).
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from alignav.models.encoders import calibration_sample
from alignav.models.errors import AlignavError
from alignav.models.patern import (
    PATERN_VISUAL_ARCH,
    PaternConfig,
    PaternNetworks,
    aggregate_labels,
    drop_small_labels,
    encode_proprio,
    encode_visual,
    extrapolate,
    fit_proprio_utility,
    train_patern_minus,
    train_visual_encoder,
)
from alignav.models.spectra import renormalise
from alignav.models.utility import rank_of, utility_of
from alignav.store.datasets import Dataset as OpenDataset
from alignav.store.datasets import build_dataset, open_dataset
from alignav.store.db import Job
from alignav.store.service import Service

from .clustering import _draw_patch_grid, fit_ranking_utility, representative_views


class AdaptationError(AlignavError):
    """The adaptation set cannot be compared with the base model's data."""


def _ipt_on_base_scale(new: OpenDataset, base: OpenDataset) -> np.ndarray:
    m, b = new.manifest["ipt"], base.manifest["ipt"]
    if m["channels"] != b["channels"]:
        raise AdaptationError(f"the adaptation recordings carry IPT channels {m['channels']}, the base model's data "
                              f"{b['channels']}: record them with the same robot profile")
    return renormalise(new.ipt, np.array(m["min"]), np.array(m["max"]), np.array(b["min"]), np.array(b["max"]))


def _stack(a: OpenDataset, b: OpenDataset) -> tuple[np.ndarray, np.ndarray]:
    return (np.concatenate([np.asarray(a.views), np.asarray(b.views)]),
            np.concatenate([a.offsets[:-1], b.offsets + a.offsets[-1]]))


def adapt_model_job(service: Service, job: Job, report: Callable[[float, str], None]) -> str:
    """Each step's output is committed once; a re-queued run (its worker killed) starts after the last one."""
    model = service.get_model(job.target_id)
    ds_row = service.get_dataset(job.params["dataset_id"])
    work = service.artifacts.work_dir("models", model.id)
    work.mkdir(parents=True, exist_ok=True)
    dataset_dir = service.artifacts.path("datasets", ds_row.id)
    if not dataset_dir.exists():
        report(0.02, "building the adaptation dataset")
        shutil.rmtree(work / "dataset", ignore_errors=True)
        build_dataset(service.recording_paths(ds_row), service.profile(ds_row.profile), work / "dataset",
                      progress=False, on_progress=lambda f: report(0.02 + 0.13 * f, "cutting views"))
        service.artifacts.commit_dir(work / "dataset", "datasets", ds_row.id)
    if ds_row.state != "ready":
        service.dataset_built(ds_row.id, json.loads((dataset_dir / "manifest.json").read_text())["counts"])
    model_dir = service.model_dir(model.id)
    if not (model_dir / "adaptation.json").exists():
        _adapt(service, model, open_dataset(dataset_dir), work, report)
    summary = json.loads((model_dir / "adaptation.json").read_text())
    clusters = json.loads((model_dir / "clusters" / "clusters.json").read_text())["clusters"]
    ranking = summary.pop("ranking")
    novel, needs = summary["clusters"], summary["needs_operator"]
    service.model_adapted(model.id, clusters, {"adaptation": summary}, ranking)
    shutil.rmtree(work, ignore_errors=True)
    if ranking is None:
        return f"{len(novel)} feel clusters; {len(needs)} need the operator: rank them in the Review tab"
    utility_dir = service.utility_dir(model.id, 1)
    if utility_dir.exists():
        fitted = json.loads((utility_dir / "utility.json").read_text())
    else:
        work.mkdir(parents=True, exist_ok=True)
        fitted = fit_ranking_utility(model_dir, ranking, out=work / "utility")
        service.artifacts.commit_dir(work / "utility", "utilities", f"{model.id}/r1")
    shutil.rmtree(work, ignore_errors=True)
    service.utility_fitted(model.id, 1, fitted)
    if service.adaptation.auto_deploy:
        service.deploy(model.id)
        return f"{len(novel)} feel clusters, all inherited a known preference; deployed (auto-deploy is on)"
    return f"{len(novel)} feel clusters, all inherited a known preference; awaiting the operator's approval"


def _adapt(service: Service, model, new_ds: OpenDataset, work: Path, report: Callable[[float, str], None]) -> None:
    """PATERN- on the base model's data, the extrapolation, PATERN+; the artifact committed as the model."""
    cfg = model.config
    base = service.get_model(cfg["base_model_id"])
    base_ds = open_dataset(service.artifacts.path("datasets", base.dataset_id))
    new_ipt = _ipt_on_base_scale(new_ds, base_ds)
    base_dir = service.model_dir(base.id)
    known_all = np.load(base_dir / "clusters" / "clustering.npz")["labels"].astype(np.int64)
    known = drop_small_labels(known_all)  # a cluster of a few odd patches is not a terrain to match against
    config = PaternConfig(threshold=float(cfg["threshold"]), visual_steps=int(cfg["visual_steps"]),
                          proprio_steps=int(cfg.get("proprio_steps", PaternConfig.proprio_steps)),
                          ambiguity_ratio=float(cfg.get("ambiguity_ratio", PaternConfig.ambiguity_ratio)))
    base_patches = representative_views(base_ds)

    report(0.15, "PATERN-: training the encoders on the ranked clusters")
    minus = train_patern_minus(base_ds.views, base_ds.offsets, base_patches, base_ds.ipt, known, base.ranking, config,
                               on_step=lambda i, n: i % 50 == 0 and report(0.15 + 0.4 * i / n, f"PATERN-: step {i}/{n}"))
    report(0.56, "extrapolating preferences by feel")
    new_patches = representative_views(new_ds)
    extrapolations = extrapolate(encode_proprio(minus.proprio, base_ds.ipt), known, encode_proprio(minus.proprio, new_ipt),
                                 encode_visual(minus.visual, base_patches), encode_visual(minus.visual, new_patches),
                                 config, ranks=rank_of(base.ranking))
    k_known = max(c["id"] for c in base.clusters) + 1
    labels = aggregate_labels(known, len(new_ds), extrapolations)
    cluster_of_new = np.full(len(new_ds), -1, dtype=np.int64)
    for e in extrapolations:
        cluster_of_new[e.members] = k_known + e.cluster
        if e.needs_operator:  # its own terrain for the visual encoder; its preference waits for the operator
            labels[len(known) + e.members] = k_known + e.cluster

    report(0.6, "PATERN+: retraining the visual encoder on the aggregated samples")
    views, offsets = _stack(base_ds, new_ds)
    plus_visual, _ = train_visual_encoder(views, offsets, labels, config, init=minus.visual,
                                          on_step=lambda i, n: i % 50 == 0 and report(0.6 + 0.3 * i / n,
                                                                                     f"PATERN+: step {i}/{n}"))
    patches = np.concatenate([base_patches, new_patches])
    z_vis = encode_visual(plus_visual, patches)
    ipt_all = np.concatenate([np.asarray(base_ds.ipt), new_ipt])
    # u_pro follows the visual utility of the base ranking (what the operator said), on the paired samples.
    u_vis_minus = utility_of(minus.u_vis, encode_visual(minus.visual, base_patches))
    u_pro = fit_proprio_utility(encode_proprio(minus.proprio, base_ds.ipt), u_vis_minus)
    felt_utility = utility_of(u_pro, encode_proprio(minus.proprio, new_ipt))

    report(0.92, "writing the model")
    out = work / "model"
    shutil.rmtree(out, ignore_errors=True)
    (out / "clusters").mkdir(parents=True)
    nets = PaternNetworks(ipt_all[0].size)
    nets.visual.load_state_dict(plus_visual.state_dict())
    nets.proprio.load_state_dict(minus.proprio.state_dict())
    nets.u_pro.load_state_dict(u_pro.state_dict())
    torch.save({"method": "patern", "proprio_in": int(ipt_all[0].size), "state": nets.state_dict(),
                "visual_arch": PATERN_VISUAL_ARCH, "config": config.to_dict()}, out / "weights.pt")
    rng = np.random.default_rng(0)
    # int8 ranges from the ground this model serves: the new recordings (a night set calibrated mostly on
    # the base model's daytime patches loses most of its contrast, see models.encoders.calibration_sample).
    np.save(out / "calibration_views.npy", calibration_sample(new_patches))
    clusters = []
    for c in base.clusters:
        shutil.copy(base_dir / "clusters" / c["samples_png"], out / "clusters" / c["samples_png"])
        clusters.append({**c, "origin": "known"})
    tags = np.array(new_ds.tags)
    for e in extrapolations:
        cid = k_known + e.cluster
        png = f"cluster_{cid:02d}.png"
        _draw_patch_grid(new_patches[rng.choice(e.members, min(36, len(e.members)), replace=False)], out / "clusters" / png)
        entry = {"id": cid, "size": len(e.members), "samples_png": png, "origin": "adaptation",
                 "adaptation": {"nearest_known": e.nearest_known, "distance": round(e.distance, 4),
                                "runner_up": e.runner_up,
                                "runner_up_distance": None if e.runner_up is None else round(e.runner_up_distance, 4),
                                "ambiguous": e.ambiguous, "inherited": e.inherited, "needs_operator": e.needs_operator,
                                "visual_nearest": e.visual_nearest, "visual_agreement": round(e.visual_agreement, 4),
                                "visually_novel": e.visually_novel,
                                "felt_utility": round(float(felt_utility[e.members].mean()), 4)}}
        if tags.any():
            t, n = np.unique(tags[e.members], return_counts=True)
            entry["tags"] = {str(a): int(b) for a, b in zip(t, n)}
        clusters.append(entry)
    all_labels = np.concatenate([known_all, cluster_of_new])
    np.savez(out / "clusters" / "clustering.npz", labels=all_labels, representations=z_vis)
    (out / "clusters" / "clusters.json").write_text(json.dumps({"k": len(clusters), "clusters": clusters}, indent=1))
    novel = [c for c in clusters if c["origin"] == "adaptation"]
    needs = [c["id"] for c in novel if c["adaptation"]["needs_operator"]]
    ranking = None
    if not needs:
        ranking = [list(g) for g in base.ranking]
        for c in novel:
            group = next(g for g in ranking if c["adaptation"]["inherited"] in g)
            group.append(c["id"])
    summary = {"base_model_id": base.id, "base_ranking": base.ranking, "threshold": config.threshold,
               "ambiguity_ratio": config.ambiguity_ratio,
               "adaptation_samples": len(new_ds), "needs_operator": needs, "ranking": ranking,
               "train_samples": int((labels >= 0).sum()),
               "clusters": [{"id": c["id"], "size": c["size"], **c["adaptation"]} for c in novel]}
    (out / "adaptation.json").write_text(json.dumps(summary, indent=1))
    service.artifacts.commit_dir(out, "models", model.id)
