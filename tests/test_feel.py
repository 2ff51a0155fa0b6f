"""The feel comes through the physics: the IPT spectra alone tell cement from marble rocks on a held-out run.

Scored on the samples whose whole 2 s window lies on one terrain (see ``single_terrain_windows``)."""

import json
from pathlib import Path

import numpy as np
import pytest
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from alignav.bench.foundation import single_terrain_windows
from alignav.store.datasets import open_dataset

from .conftest import cli_process, run_cli

WORLD = {"name": "two_feels", "size_m": [14, 6], "ground": "cement",
         "regions": [{"terrain": "marble_rocks", "rect": [3.5, 0, 7, 6]}, {"terrain": "marble_rocks", "rect": [10.5, 0, 14, 6]}],
         "start": {"center": [1.5, 3], "yaw_deg": 0}}


@pytest.mark.slow  # two recordings and a dataset: about 30 s
def test_ipt_tells_cement_from_marble_rocks_on_a_held_out_run(tmp_path):
    world = tmp_path / "two_feels.json"
    world.write_text(json.dumps(WORLD))
    bags = [str(tmp_path / f"run{seed}.mcap") for seed in (11, 12)]
    # The two runs record side by side (a recorder keeps one core busy).
    runs = [cli_process("sim", "record", "--world", str(world), "--duration", "18", "--seed", str(seed), "--out", bag,
                        "--renderer", "tiny", "--quiet") for seed, bag in zip((11, 12), bags)]
    for run in runs:
        _, err = run.communicate(timeout=600)
        assert run.returncode == 0, err
    r = run_cli("dataset", "build", *bags, "--profile", "husky-sim", "--out", str(tmp_path / "ds"), "--quiet")
    assert r.returncode == 0, r.stderr
    ds = open_dataset(tmp_path / "ds")
    pure = single_terrain_windows(ds, {Path(b).name: Path(b) for b in bags})
    tags = np.array(ds.tags)
    bag = np.array([s["bag"] for s in ds.samples])
    x = ds.ipt.reshape(len(ds), -1)
    train, test = pure & (bag == "run11.mcap"), pure & (bag == "run12.mcap")
    assert train.sum() >= 25 and test.sum() >= 25
    assert set(tags[train]) == set(tags[test]) == {"cement", "marble_rocks"}
    clf = make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000, C=0.1)).fit(x[train], tags[train])
    accuracy = (clf.predict(x[test]) == tags[test]).mean()
    assert accuracy >= 0.9, accuracy
