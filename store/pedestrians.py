"""Reading recorded pedestrian trajectories in the ETH/UCY text layout.

One observation a line, whitespace-separated ``frame pedestrian_id x y`` (x, y in metres on the scene's
ground plane), sorted by frame; one person's observations are 10 frames (0.4 s, 2.5 Hz) apart. A file
that breaks the layout is refused with the line that breaks it, never half read.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from alignav.models.errors import DatasetError

FRAME_STEP = 10  # frames between one person's observations
OBSERVATION_DT_S = 0.4


@dataclass(frozen=True)
class Track:
    person: int
    t_s: np.ndarray  # [T] seconds from the scene's first frame, OBSERVATION_DT_S apart
    xy: np.ndarray  # [T, 2] metres

    def at(self, t_s: float) -> np.ndarray:
        """Position (m) at time ``t_s``, linear between observations (clamped to the track's ends)."""
        return np.array([np.interp(t_s, self.t_s, self.xy[:, 0]), np.interp(t_s, self.t_s, self.xy[:, 1])])


@dataclass(frozen=True)
class PedestrianScene:
    name: str
    tracks: tuple[Track, ...]

    @property
    def duration_s(self) -> float:
        return max((float(t.t_s[-1]) for t in self.tracks), default=0.0)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        xy = np.concatenate([t.xy for t in self.tracks])
        return xy.min(0), xy.max(0)


def read_scene(path: str | Path, min_observations: int = 2) -> PedestrianScene:
    """The tracks of one ETH/UCY file; tracks with gaps are split at them, those shorter than
    ``min_observations`` dropped. DatasetError names the file and the line for anything malformed."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise DatasetError(f"{path}: not a readable trajectory file ({err.__class__.__name__})") from None
    rows = []
    for n, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        parts = line.split()
        try:
            if len(parts) != 4:
                raise ValueError
            frame, person, x, y = (float(p) for p in parts)
        except ValueError:
            raise DatasetError(f"{path}:{n}: expected 'frame pedestrian_id x y' (4 numbers), got {line.strip()[:80]!r}") from None
        if not all(np.isfinite((frame, person, x, y))) or frame != int(frame) or person != int(person):
            raise DatasetError(f"{path}:{n}: frame and pedestrian_id must be integers and x, y finite, got {line.strip()[:80]!r}")
        rows.append((frame, person, x, y))
    if not rows:
        raise DatasetError(f"{path}: no observations")
    data = np.array(rows)
    first = data[:, 0].min()
    tracks = []
    for person in np.unique(data[:, 1]):
        mine = data[data[:, 1] == person]
        mine = mine[np.argsort(mine[:, 0], kind="stable")]
        if np.any(np.diff(mine[:, 0]) == 0):
            raise DatasetError(f"{path}: pedestrian {int(person)} is observed twice in one frame")
        # A gap (a person lost and found again) splits the track: interpolating across it would invent a path.
        breaks = np.flatnonzero(np.diff(mine[:, 0]) != FRAME_STEP) + 1
        for piece in np.split(mine, breaks):
            if len(piece) >= min_observations:
                t = (piece[:, 0] - first) / FRAME_STEP * OBSERVATION_DT_S
                tracks.append(Track(int(person), t, piece[:, 2:4].copy()))
    return PedestrianScene(path.stem, tuple(tracks))


def scene_files(folder: str | Path) -> dict[str, Path]:
    """Scene name -> file for every ``*.txt`` in a folder of ETH/UCY files."""
    folder = Path(folder)
    if not folder.is_dir():
        raise DatasetError(f"{folder}: not a folder of pedestrian trajectory files")
    files = {p.stem: p for p in sorted(folder.glob("*.txt"))}
    if not files:
        raise DatasetError(f"{folder}: holds no *.txt trajectory files")
    return files
