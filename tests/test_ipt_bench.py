"""The proprioception-only path: BorealTC-layout folders, self-supervised IPT features, runs held out whole."""

import json

import numpy as np
import pytest

from alignav.models.errors import DatasetError
from alignav.store.borealtc import read_runs

from .conftest import SHARED, run_cli


def _write_run(folder, run_id, freq_hz, current, seed, seconds=30.0):
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    t = np.arange(0, seconds, 0.01)
    vib = np.sin(2 * np.pi * freq_hz * t) * 0.5
    imu = np.column_stack([t, vib + rng.normal(0, 0.1, len(t)), rng.normal(0, 0.1, len(t)), rng.normal(0, 0.05, len(t)),
                           rng.normal(0, 0.2, len(t)), rng.normal(0, 0.2, len(t)), 9.81 + 2 * vib + rng.normal(0, 0.2, len(t))])
    np.savetxt(folder / f"imu_{run_id}.csv", imu, delimiter=",", header="time,wx,wy,wz,ax,ay,az", comments="")
    tp = np.arange(0, seconds, 1 / 6.5)
    pro = np.column_stack([tp, current + rng.normal(0, 0.3, len(tp)), current + rng.normal(0, 0.3, len(tp)),
                           np.full(len(tp), 5.0), np.full(len(tp), 5.0)])
    np.savetxt(folder / f"pro_{run_id}.csv", pro, delimiter=",", header="time,curL,curR,velL,velR", comments="")


@pytest.mark.slow  # the benchmark's whole run: about 10 s
def test_bench_ipt_separates_two_synthetic_feels_on_another_folder(tmp_path):
    for root, seeds in (("train", (0, 1, 2)), ("test", (10, 11))):
        for s in seeds:
            _write_run(tmp_path / root / "SMOOTH", f"{s:02d}", 3.0, 2.0, s)
            _write_run(tmp_path / root / "BUMPY", f"{s:02d}", 17.0, 6.0, s + 100)
    out = tmp_path / "ipt.json"
    r = run_cli("bench", "ipt", "--data", str(tmp_path / "train"), "--test-data", str(tmp_path / "test"),
                "--out", str(out), "--epochs", "5", "--seeds", "0", "1")
    assert r.returncode == 0, r.stderr
    res = json.loads(out.read_text())
    assert set(res) >= {"kmeans_accuracy", "linear_probe_accuracy", "classes", "confusion", "baselines"}
    assert res["classes"] == ["BUMPY", "SMOOTH"] and np.array(res["confusion"]).shape == (2, 2)
    assert set(res["split"]["test"]) == {f"{t}/{s:02d}" for t in ("SMOOTH", "BUMPY") for s in (10, 11)}
    assert res["linear_probe_accuracy"] >= 0.95 and res["kmeans_accuracy"] >= 0.9
    # One encoder per seed; the headline figure is their mean, with the spread beside it.
    assert set(res["per_seed"]) == {"0", "1"}
    per = [e["kmeans_accuracy"] for e in res["per_seed"].values()]
    assert res["kmeans_accuracy"] == pytest.approx(np.mean(per)) and res["kmeans_accuracy_std"] == pytest.approx(np.std(per))
    assert (out.with_suffix(".md")).exists()


def test_bad_borealtc_folder(tmp_path):
    (tmp_path / "EMPTY").mkdir()
    with pytest.raises(DatasetError, match="no <TERRAIN>/imu_XX.csv"):
        read_runs(tmp_path)
    _write_run(tmp_path / "X", "00", 3.0, 2.0, 0, seconds=5)
    (tmp_path / "X" / "pro_00.csv").unlink()
    r = run_cli("bench", "ipt", "--data", str(tmp_path), "--out", str(tmp_path / "o.json"))
    assert r.returncode == 2 and "no matching pro_00.csv" in r.stderr


@pytest.mark.skipif(not (SHARED / "data" / "borealtc").exists(), reason="shared BorealTC subset missing")
def test_reads_the_real_borealtc_subset():
    runs = read_runs(SHARED / "data" / "borealtc")
    assert {r.terrain for r in runs} == {"ASPHALT", "FLOORING", "ICE", "SANDY_LOAM", "SNOW"}
    r = runs[0]
    assert r.imu.shape[1] == 6 and r.pro.shape[1] == 4
    assert 95 < 1 / np.median(np.diff(r.imu_t)) < 105 and 5 < 1 / np.median(np.diff(r.pro_t)) < 8
