"""Training is seeded, checkpointed, and resumes after a kill to the same result as an uninterrupted run."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from alignav.models.encoders import VisualEncoder, calibration_sample, count_parameters, prepare_patches
from alignav.models.serving import int8_encoder
from alignav.models.sterling import TrainConfig
from alignav.store.datasets import open_dataset
from alignav.store.registry import load_model, load_teacher_visual
from alignav.workers.clustering import cluster, fit_ranking_utility
from alignav.workers.training import train_model

from .conftest import REPO, run_cli

SMALL = ["--epochs", "4", "--batch-size", "32", "--checkpoint-every", "1", "--quiet"]


@pytest.fixture(scope="module")
def two_epoch_model(short_dataset, tmp_path_factory) -> Path:
    """A 2-epoch model of ``short_dataset``, trained once for this module (read it, or copy it to change it)."""
    return train_model(short_dataset, tmp_path_factory.mktemp("train") / "two-epochs",
                       TrainConfig(epochs=2, batch_size=32), progress=False)


def test_visual_encoder_shape_and_size():
    enc = VisualEncoder().eval()
    z = enc(prepare_patches(np.zeros((3, 64, 64, 3), np.uint8)))
    assert z.shape == (3, 64) and torch.allclose(z.norm(dim=1), torch.ones(3), atol=1e-5)
    assert 150_000 < count_parameters(enc) < 300_000


def _wait_for_checkpoint(proc: subprocess.Popen, ckpt: Path, epoch: int, timeout_s: float = 240) -> None:
    """Wait until ``ckpt`` holds at least ``epoch`` epochs, then SIGKILL ``proc``."""
    deadline = time.time() + timeout_s
    while time.time() < deadline and proc.poll() is None:
        if ckpt.exists() and torch.load(ckpt, weights_only=True)["epoch"] >= epoch:
            break
        time.sleep(0.1)
    assert proc.poll() is None, "training finished before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()


@pytest.mark.slow  # an uninterrupted training beside one killed twice: about 30 s
def test_training_resumes_after_sigkill_to_the_same_weights(tmp_path, short_dataset):
    killed, straight = tmp_path / "killed", tmp_path / "straight"
    # Three epochs and three of distillation: a kill after the second of each leaves one to resume.
    args = [*SMALL, "--epochs", "3", "--distill-epochs", "3", "--distill-min-cosine", "-1"]  # the student is kept
    # The uninterrupted run trains beside the killed one (the test waits on the killed one's checkpoints).
    uninterrupted = subprocess.Popen([sys.executable, "-m", "alignav", "train", "sterling", str(short_dataset), "--out",
                                      str(straight), *args], cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                     text=True)
    cmd = [sys.executable, "-m", "alignav", "train", "sterling", str(short_dataset), "--out", str(killed), *args]
    partial = tmp_path / "killed.partial"
    # Killed while training, then again while distilling into the serving encoder.
    _wait_for_checkpoint(subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
                         partial / "checkpoint.pt", 2)
    assert not killed.exists() and not (partial / "distill_checkpoint.pt").exists()
    _wait_for_checkpoint(subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
                         partial / "distill_checkpoint.pt", 2)
    assert not killed.exists() and (partial / "checkpoint.pt").exists()  # no artifact, only the partial folder
    r = run_cli("train", "sterling", str(short_dataset), "--out", str(killed), *args)
    assert r.returncode == 0, r.stderr
    assert "distilled into strided-4stage" in r.stdout
    assert not partial.exists()
    assert {p.name for p in killed.iterdir()} == {"weights.pt", "teacher.pt", "config.json", "metrics.json",
                                                 "lineage.json", "loss.png", "calibration_views.npy"}
    metrics = json.loads((killed / "metrics.json").read_text())
    assert len(metrics["history"]) == 3 and len(metrics["distillation"]["history"]) == 3

    _, err = uninterrupted.communicate(timeout=300)
    assert uninterrupted.returncode == 0, err
    for load in (lambda m: load_model(m), load_teacher_visual):
        a, b = load(killed).state_dict(), load(straight).state_dict()
        for k in a:
            torch.testing.assert_close(a[k], b[k], rtol=1e-5, atol=1e-6, msg=k)
    # An artifact is never overwritten.
    r = run_cli("train", "sterling", str(short_dataset), "--out", str(straight), *SMALL)
    assert r.returncode == 2 and "never overwritten" in r.stderr


def test_a_student_that_falls_short_of_its_teacher_is_dropped_for_it(two_epoch_model):
    # Two epochs of training and one of distillation (a step or two): the student cannot match the teacher.
    d = json.loads((two_epoch_model / "metrics.json").read_text())["distillation"]
    assert d["arch"] == "strided-4stage" and d["teacher_arch"] == "stride2-4stage" and d["epochs"] == 1
    assert -1.0 <= d["p10_cosine_to_teacher"] <= d["median_cosine_to_teacher"] < d["min_cosine"] == 0.98
    assert not d["kept"]
    assert load_model(two_epoch_model).visual.arch == "stride2-4stage" and load_teacher_visual(two_epoch_model) is None


def test_a_kept_student_serves_and_the_trained_encoder_stays_beside_it(tmp_path, short_dataset):
    out = train_model(short_dataset, tmp_path / "kept", TrainConfig(epochs=1, batch_size=32, distill_epochs=2,
                                                                    distill_min_cosine=-1.0), progress=False)
    model, teacher = load_model(out), load_teacher_visual(out)
    assert model.visual.arch == "strided-4stage" and teacher is not None and teacher.arch == "stride2-4stage"
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["distillation"]["kept"] and metrics["visual_parameters"] == count_parameters(model.visual)
    views = prepare_patches(open_dataset(short_dataset).views[:16])
    with torch.no_grad():
        assert model.visual(views).shape == teacher(views).shape == (16, 64)


def test_a_config_without_a_serving_encoder_trains_none(tmp_path, short_dataset):
    out = train_model(short_dataset, tmp_path / "plain", TrainConfig(epochs=1, batch_size=32, serve_arch=None),
                      progress=False)
    assert not (out / "teacher.pt").exists() and load_teacher_visual(out) is None
    assert load_model(out).visual.arch == "stride2-4stage"
    assert "distillation" not in json.loads((out / "metrics.json").read_text())


@pytest.mark.slow  # a training, clustering and two utility fits
def test_cluster_and_utility_write_their_outputs(tmp_path, short_dataset, two_epoch_model):
    model = shutil.copytree(two_epoch_model, tmp_path / "m")
    summary = cluster(model, short_dataset, k_max=4)
    files = {p.name for p in (model / "clusters").iterdir()}
    assert {"clusters.json", "clustering.npz", "embedding.png"} <= files
    assert all(c["samples_png"] in files for c in summary["clusters"])
    assert sum(c["size"] for c in summary["clusters"]) == len(open_dataset(short_dataset))
    ids = [c["id"] for c in summary["clusters"]]
    r = run_cli("utility", str(model), "--ranking", json.dumps([[ids[0]], ids[1:]]))
    assert r.returncode == 0, r.stderr
    report = json.loads((model / "utility" / "utility.json").read_text())
    assert report["ranking"] == [[ids[0]], ids[1:]]
    r = run_cli("utility", str(model), "--ranking", json.dumps([[ids[0]], [99]]), "--overwrite")
    assert r.returncode == 2 and "unknown cluster(s) [99]" in r.stderr and "missing" in r.stderr
    # The refused ranking changed nothing.
    assert json.loads((model / "utility" / "utility.json").read_text()) == report
    fit_ranking_utility(model, [ids], overwrite=True)  # all tied is a valid ranking


def test_the_served_int8_encoder_matches_float32_on_patches_it_was_not_calibrated_on(short_dataset, two_epoch_model):
    model_dir = two_epoch_model
    calibration = np.load(model_dir / "calibration_views.npy")
    assert calibration.dtype == np.uint8 and calibration.shape[1:] == (64, 64, 3) and len(calibration) >= 50
    ds = open_dataset(short_dataset)
    visual = load_model(model_dir).visual
    half = len(ds) // 2
    int8 = int8_encoder(visual, ds.views[ds.offsets[:half]])
    held_out = ds.views[ds.offsets[half:len(ds)]]
    with torch.no_grad():
        zf, zq = visual(prepare_patches(held_out)).numpy(), int8(prepare_patches(held_out)).numpy()
    cosine = (zf * zq).sum(1)
    assert np.median(cosine) > 0.99 and cosine.min() > 0.95, (np.median(cosine), cosine.min())


def test_the_calibration_sample_is_a_seeded_subset_in_order():
    patches = np.stack([np.full((8, 8, 3), i, dtype=np.uint8) for i in range(10)])  # patch i is all i
    picked = calibration_sample(patches, n=4, seed=3)
    rows = [int(p[0, 0, 0]) for p in picked]
    assert len(picked) == 4 and rows == sorted(set(rows))  # four distinct patches, in their order
    assert np.array_equal(picked, calibration_sample(patches, n=4, seed=3))  # seeded: repeats
    assert len(calibration_sample(patches, n=256)) == 10  # fewer than asked: all of them


def test_view_pairs_are_two_different_views_of_the_sample_within_the_gap():
    from alignav.models.sterling import view_pairs
    offsets = np.array([0, 2, 9, 14])  # samples of 2, 7 and 5 views
    samples = np.tile([0, 1, 2], 3000)
    for gap in (0, 1, 3):
        a, b = view_pairs(offsets, samples, np.random.default_rng(0), max_gap=gap)
        start, end = offsets[samples], offsets[samples + 1]
        assert (a != b).all() and ((a >= start) & (a < end) & (b >= start) & (b < end)).all()
        if gap:
            assert np.abs(a - b).max() == gap  # within the gap, and the gap is reached
        else:
            assert np.abs(a - b).max() == 6  # any two views of the 7-view sample
    # The default draws exactly what it drew before the option existed (cached models stay comparable).
    rng_a, rng_b = np.random.default_rng(1), np.random.default_rng(1)
    a, b = view_pairs(offsets, samples, rng_a)
    count = offsets[samples + 1] - offsets[samples]
    first = rng_b.integers(0, count)
    assert np.array_equal(a - offsets[samples], first)


def test_a_wider_projector_trains_and_its_model_loads(tmp_path, short_dataset):
    out = train_model(short_dataset, tmp_path / "wide", TrainConfig(epochs=1, batch_size=32, projector_dim=128),
                      progress=False, samples=np.arange(64))  # two steps: what is tested is the shape
    model = load_model(out)
    assert model.projector.net[-1].out_features == 128 and model.visual(prepare_patches(
        np.zeros((2, 64, 64, 3), np.uint8))).shape == (2, 64)  # the deployed representation stays 64-d
    with pytest.raises(ValueError, match="projector_dim"):
        TrainConfig(projector_dim=4)


def test_an_ablation_variant_names_training_settings():
    from alignav.bench.ablations import parse_variant
    assert parse_variant("baseline", 50) == TrainConfig(epochs=50)
    v = parse_variant("method=mm_only,augment.blur_p=0.25,epochs=80,projector_dim=256", 50)
    assert (v.method, v.augment.blur_p, v.epochs, v.projector_dim) == ("mm_only", 0.25, 80, 256)
    assert v.augment.max_rotate_deg == TrainConfig().augment.max_rotate_deg
    plain = parse_variant("serve_arch=none,distill_epochs=3", 50)  # optional settings: 'none' is None
    assert plain.serve_arch is None and plain.distill_epochs == 3 and not plain.distills
    with pytest.raises(ValueError, match="not a training setting"):
        parse_variant("learning_rate=1", 50)
    with pytest.raises(ValueError, match="not field=value"):
        parse_variant("blur", 50)
    with pytest.raises(ValueError, match="method must be one of"):
        parse_variant("method=sterling2", 50)
