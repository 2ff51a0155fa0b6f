"""Real-data IPT benchmark on proprioceptive recordings in the BorealTC layout.

    alignav bench ipt --data ../shared/data/borealtc --out bench/results/ipt.json

Windows every run into 2 s spectra (IMU at 100 Hz: 6 axes; motor currents and wheel speeds at about
6.5 Hz: 4 channels), normalised per bin with the training runs' minimum and maximum. The IPT encoder
is trained self-supervised (VICReg on temporally adjacent windows; no label read). Runs are held out
whole: for each terrain every third run (or, with ``--test-data``, all of that folder) is tested.
Each figure of the encoder is the mean and standard deviation over training seeds (``--seeds``, each
seed's figures under ``per_seed``). Reported: k-means accuracy of the learned features (the encoder's 64-d output before its L2
normalisation) on the test runs (k = number of terrains, Hungarian matching), a linear probe
(logistic regression trained on the training runs' features and labels, C chosen by cross-validation
over training runs),
its confusion matrix, and two references on the raw normalised spectra of the same split: a
supervised linear classifier (``psd_linear``) and k-means (``psd_kmeans``).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import confusion_matrix
from sklearn.model_selection import GroupKFold
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from alignav.bench.report import save
from alignav.models.clustering import kmeans, matched_accuracy
from alignav.models.encoders import ipt_modalities
from alignav.models.ipt_ssl import IptSslConfig, encode_ipt, run_windows, train_ipt_ssl
from alignav.models.spectra import minmax_normalise, minmax_statistics
from alignav.store.borealtc import read_runs

IMU_RATE_HZ = 100.0
PRO_RATE_HZ = 6.5


def windows_of(root: str | Path, window_s: float, hop_s: float) -> dict:
    runs = read_runs(root)
    feats, terrains, run_ids, ends = [], [], [], []
    for r in runs:
        e, f = run_windows([(r.imu_t, r.imu, IMU_RATE_HZ), (r.pro_t, r.pro, PRO_RATE_HZ)], window_s, hop_s, detrend=False)
        feats.append(f)
        ends.append(e)
        terrains += [r.terrain] * len(e)
        run_ids += [f"{r.terrain}/{r.run_id}"] * len(e)
    return {"x": np.concatenate(feats), "terrain": np.array(terrains), "run": np.array(run_ids),
            "end": np.concatenate(ends), "runs": [f"{r.terrain}/{r.run_id}" for r in runs]}


def held_out_runs(runs: list[str]) -> set[str]:
    """Every third run of each terrain (by sorted run id), starting with the second."""
    out = set()
    by_terrain: dict[str, list[str]] = {}
    for r in runs:
        by_terrain.setdefault(r.split("/")[0], []).append(r)
    for rs in by_terrain.values():
        out.update(r for i, r in enumerate(sorted(rs)) if i % 3 == 1)
    return out


C_GRID = (0.01, 0.1, 1.0, 10.0)


def _linear(train_x, train_y, train_runs, test_x, test_y, classes):
    """Logistic regression whose C is chosen by cross-validation over training runs (3 folds, runs kept whole),
    then fit on all training runs and scored on the test runs. The same for every feature set."""
    folds = GroupKFold(n_splits=3)
    scores = {}
    for c in C_GRID:
        accs = []
        for tr, va in folds.split(train_x, train_y, train_runs):
            clf = make_pipeline(StandardScaler(), LogisticRegression(max_iter=5000, C=c)).fit(train_x[tr], train_y[tr])
            accs.append((clf.predict(train_x[va]) == train_y[va]).mean())
        scores[c] = float(np.mean(accs))
    best = max(scores, key=scores.get)
    clf = make_pipeline(StandardScaler(), LogisticRegression(max_iter=5000, C=best)).fit(train_x, train_y)
    pred = clf.predict(test_x)
    return float((pred == test_y).mean()), confusion_matrix(test_y, pred, labels=classes), best


def main(data: str, out: str, test_data: str | None = None, window_s: float = 2.0, hop_s: float = 0.5,
         epochs: int = 60, seeds: tuple[int, ...] = (0, 1, 2)) -> int:
    t0 = time.perf_counter()
    w = windows_of(data, window_s, hop_s)
    if test_data:
        t = windows_of(test_data, window_s, hop_s)
        train = {k: w[k] for k in ("x", "terrain", "run", "end")}
        test = {k: t[k] for k in ("x", "terrain", "run", "end")}
        split = {"train": sorted(set(w["run"])), "test": sorted(set(t["run"]))}
    else:
        held = held_out_runs(w["runs"])
        m = np.isin(w["run"], sorted(held))
        train = {k: w[k][~m] for k in ("x", "terrain", "run", "end")}
        test = {k: w[k][m] for k in ("x", "terrain", "run", "end")}
        split = {"train": sorted(set(train["run"])), "test": sorted(held)}
    n_imu_bins = int(window_s * IMU_RATE_HZ) // 2 + 1
    n_pro_bins = int(round(window_s * PRO_RATE_HZ)) // 2 + 1
    mask = np.zeros(train["x"].shape[1:], dtype=bool)
    mask[:6, :n_imu_bins] = True
    mask[6:, :n_pro_bins] = True
    lo, hi = minmax_statistics(train["x"], mask)  # training runs' statistics only
    xtr, xte = (minmax_normalise(d["x"], lo, hi, mask) for d in (train, test))
    classes = sorted(set(train["terrain"]))
    modalities = ipt_modalities(["imu"] * 6 + ["pro"] * 4, [n_imu_bins] * 6 + [n_pro_bins] * 4)
    run_codes = np.unique(train["run"], return_inverse=True)[1]
    k = len(classes)
    per_seed = {}
    for s in seeds:  # the encoder is trained once per seed: the claims rest on the mean and the spread
        t_train = time.perf_counter()
        encoder, history = train_ipt_ssl(xtr, run_codes, train["end"], modalities, IptSslConfig(epochs=epochs, seed=s))
        train_seconds = time.perf_counter() - t_train
        ftr, fte = encode_ipt(encoder, xtr, normalise=False), encode_ipt(encoder, xte, normalise=False)
        km = kmeans(fte, k, s).labels_
        probe, confusion, probe_c = _linear(ftr, train["terrain"], train["run"], fte, test["terrain"], classes)
        per_seed[str(s)] = {"kmeans_accuracy": matched_accuracy(km, test["terrain"]), "linear_probe_accuracy": probe,
                            "confusion": confusion.tolist(), "chosen_C": probe_c, "train_seconds": train_seconds,
                            "loss_history": history}
    flat_tr, flat_te = xtr[:, mask], xte[:, mask]
    psd_linear, _, psd_c = _linear(flat_tr, train["terrain"], train["run"], flat_te, test["terrain"], classes)
    psd_km = kmeans(StandardScaler().fit(flat_tr).transform(flat_te), k, seeds[0]).labels_
    first = per_seed[str(seeds[0])]
    result = {"classes": classes, "confusion": first["confusion"], "seeds": list(seeds), "per_seed": per_seed,
              "baselines": {"psd_linear": psd_linear, "psd_kmeans": matched_accuracy(psd_km, test["terrain"])},
              "windows": {"train": int(len(xtr)), "test": int(len(xte)), "window_s": window_s, "hop_s": hop_s},
              "chosen_C": {"probe": first["chosen_C"], "psd_linear": psd_c}, "split": split, "epochs": epochs,
              "seconds": time.perf_counter() - t0}
    for key in ("kmeans_accuracy", "linear_probe_accuracy", "train_seconds"):
        values = np.array([e[key] for e in per_seed.values()])
        result[key], result[f"{key}_std"] = float(values.mean()), float(values.std())
    return save(out, result, markdown)


def markdown(r: dict) -> str:
    def seeds(key: str) -> str:
        return " / ".join(f"{e[key]:.3f}" for e in r["per_seed"].values())

    lines = [f"IPT on runs held out whole: {r['windows']['train']} training and {r['windows']['test']} test windows "
             f"of {r['windows']['window_s']:g} s; {len(r['split']['test'])} test runs.", "",
             f"Self-supervised encoder: mean +- standard deviation over training seeds "
             f"{', '.join(map(str, r['seeds']))} (per seed in brackets); the raw spectra need no training.", "",
             "| features | k-means accuracy | linear accuracy |", "| --- | --- | --- |",
             f"| self-supervised IPT encoder | {r['kmeans_accuracy']:.3f} +- {r['kmeans_accuracy_std']:.3f} "
             f"({seeds('kmeans_accuracy')}) | {r['linear_probe_accuracy']:.3f} +- {r['linear_probe_accuracy_std']:.3f} "
             f"({seeds('linear_probe_accuracy')}) (probe) |",
             f"| raw normalised spectra | {r['baselines']['psd_kmeans']:.3f} | {r['baselines']['psd_linear']:.3f} (supervised) |",
             "", f"Linear probe confusion at seed {r['seeds'][0]} (rows: true, columns: predicted): "
             + ", ".join(r["classes"]), ""]
    lines.append("| | " + " | ".join(r["classes"]) + " |")
    lines.append("| --- " * (len(r["classes"]) + 1) + "|")
    for name, row in zip(r["classes"], r["confusion"]):
        lines.append(f"| {name} | " + " | ".join(str(v) for v in row) + " |")
    return "\n".join(lines) + "\n"
