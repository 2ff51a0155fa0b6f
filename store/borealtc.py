"""Reading proprioceptive recordings in the BorealTC layout.

``<TERRAIN>/imu_XX.csv`` (``time,wx,wy,wz,ax,ay,az``, 100 Hz) and ``<TERRAIN>/pro_XX.csv``
(``time,curL,curR,velL,velR``, about 6.5 Hz), one pair per run, ``time`` in seconds from the run's start.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from alignav.models.errors import DatasetError

IMU_COLUMNS = ("wx", "wy", "wz", "ax", "ay", "az")
PRO_COLUMNS = ("curL", "curR", "velL", "velR")


@dataclass
class Run:
    terrain: str
    run_id: str
    imu_t: np.ndarray
    imu: np.ndarray  # [T, 6]
    pro_t: np.ndarray
    pro: np.ndarray  # [T', 4]


def _read_csv(path: Path, columns: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    try:
        with open(path) as f:
            header = f.readline().strip().split(",")
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as err:
        raise DatasetError(f"{path}: not a readable CSV ({err})") from None
    missing = [c for c in ("time", *columns) if c not in header]
    if missing:
        raise DatasetError(f"{path}: missing column(s) {missing}; has {header}")
    t = data[:, header.index("time")]
    values = data[:, [header.index(c) for c in columns]]
    ok = np.isfinite(t) & np.all(np.isfinite(values), axis=1)
    order = np.argsort(t[ok], kind="stable")
    return t[ok][order], values[ok][order]


def read_runs(root: str | Path) -> list[Run]:
    """Every run under ``root`` (a folder of terrain folders), sorted by terrain and run id."""
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(f"{root}: not a folder of terrain folders")
    runs = []
    for terrain_dir in sorted(p for p in root.iterdir() if p.is_dir()):
        for imu_path in sorted(terrain_dir.glob("imu_*.csv")):
            run_id = imu_path.stem.split("_", 1)[1]
            pro_path = terrain_dir / f"pro_{run_id}.csv"
            if not pro_path.exists():
                raise DatasetError(f"{imu_path}: no matching {pro_path.name}")
            imu_t, imu = _read_csv(imu_path, IMU_COLUMNS)
            pro_t, pro = _read_csv(pro_path, PRO_COLUMNS)
            runs.append(Run(terrain_dir.name, run_id, imu_t, imu, pro_t, pro))
    if not runs:
        raise DatasetError(f"{root}: no <TERRAIN>/imu_XX.csv files found")
    return runs
