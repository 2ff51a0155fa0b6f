"""Demonstration videos on disk: read one whatever a user has (a video file, a folder of images, a bag's
image topic), write one the simulator made (an MP4 and, beside it, the true path for evaluation).

Every reader gives RGB uint8 frames, resized so the longer side is at most ``max_side`` pixels (the
reward matches keypoints; a 4K phone video holds nothing the matcher needs at 4K), and raises
``BadInput`` with the file's name when the media cannot be read or holds no frames.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import cv2
import numpy as np

from .bags import _image_from_msg, _messages, open_bag, sniff_format
from .errors import BadInput

VIDEO_SUFFIXES = (".mp4", ".mov", ".avi", ".mkv", ".m4v")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
MAX_FRAMES = 20_000  # about half an hour at 10 Hz: longer than any route a person walks for one demo


def path_file(video: str | Path) -> Path:
    """Where the true path of a simulated demonstration lies: beside the video, ``<stem>.path.json``."""
    video = Path(video)
    return video.with_name(video.stem + ".path.json")


def _fit(img: np.ndarray, max_side: int) -> np.ndarray:
    h, w = img.shape[:2]
    scale = max_side / max(h, w)
    return img if scale >= 1.0 else cv2.resize(img, (round(w * scale), round(h * scale)), interpolation=cv2.INTER_AREA)


def read_demo_frames(source: str | Path, topic: str | None = None, max_side: int = 320, every: int = 1) -> list[np.ndarray]:
    """The frames of a demonstration: a video (MP4/MOV/AVI/MKV), a folder of PNG/JPEG images (name order), or a
    ROS bag (``topic``: its image topic; the only image topic when None). ``every``: keep every n-th frame."""
    source = Path(source)
    if not source.exists():
        raise BadInput(f"{source}: no such demonstration")
    if every < 1:
        raise ValueError("every must be at least 1")
    if source.is_dir() and not (source / "metadata.yaml").exists():
        frames = _read_folder(source, max_side, every)
    elif sniff_format(source) is not None or (source / "metadata.yaml").exists():
        frames = _read_bag(source, topic, max_side, every)
    elif source.suffix.lower() in VIDEO_SUFFIXES:
        frames = _read_video(source, max_side, every)
    else:
        raise BadInput(f"{source}: a demonstration is a video ({', '.join(VIDEO_SUFFIXES)}), a folder of images or a bag")
    if not frames:
        raise BadInput(f"{source}: the demonstration has no frames")
    return frames


def _read_video(path: Path, max_side: int, every: int) -> list[np.ndarray]:
    # FFmpeg prints its own complaint about a broken file ("moov atom not found") to stderr; the BadInput
    # below says it once, naming the file. Read when OpenCV's FFmpeg backend opens its first file.
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise BadInput(f"{path}: not a video OpenCV can open (corrupt, or a codec it lacks)")
        frames: list[np.ndarray] = []
        i = 0
        while len(frames) < MAX_FRAMES:
            ok, bgr = cap.read()
            if not ok:
                break
            if i % every == 0:
                frames.append(_fit(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), max_side))
            i += 1
        if not frames:
            raise BadInput(f"{path}: the video has no frames that decode (corrupt or truncated)")
        return frames
    finally:
        cap.release()


def _read_folder(folder: Path, max_side: int, every: int) -> list[np.ndarray]:
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise BadInput(f"{folder}: the folder holds no PNG or JPEG images")
    frames = []
    for p in files[::every][:MAX_FRAMES]:
        bgr = cv2.imread(str(p), cv2.IMREAD_COLOR)
        if bgr is None:
            raise BadInput(f"{p}: not an image that decodes (corrupt or truncated)")
        frames.append(_fit(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), max_side))
    return frames


def _read_bag(path: Path, topic: str | None, max_side: int, every: int) -> list[np.ndarray]:
    with open_bag(path) as reader:
        image_topics = sorted({c.topic for c in reader.connections if c.msgtype.endswith(("/Image", "/CompressedImage"))})
        if topic is None:
            if len(image_topics) != 1:
                raise BadInput(f"{path}: name the image topic (--topic); the bag has {image_topics or 'none'}")
            topic = image_topics[0]
        elif topic not in image_topics:
            raise BadInput(f"{path}: no image topic {topic!r}; image topics: {image_topics or 'none'}")
        conns = [c for c in reader.connections if c.topic == topic]
        frames: list[np.ndarray] = []
        for i, (conn, _, msg) in enumerate(_messages(reader, conns, path)):
            if i % every or len(frames) >= MAX_FRAMES:
                continue
            img = _image_from_msg(msg, conn.msgtype)
            if img is not None:
                frames.append(_fit(img, max_side))
        return frames


def write_demo_video(path: str | Path, frames: list[np.ndarray], fps: float = 10.0) -> Path:
    """An MP4 (MPEG-4 part 2, which every OpenCV build writes) of RGB frames."""
    path = Path(path)
    if not frames:
        raise ValueError("no frames to write")
    path.parent.mkdir(parents=True, exist_ok=True)
    h, w = frames[0].shape[:2]
    out = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), fps, (w, h))
    if not out.isOpened():
        raise OSError(f"{path}: OpenCV cannot write an MP4 here")
    try:
        for f in frames:
            out.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    finally:
        out.release()
    return path


def write_demo_path(video: str | Path, poses: np.ndarray, meta: dict) -> Path:
    """The true path of a simulated demonstration (evaluation only; training never reads it)."""
    p = path_file(video)
    rows = [[round(float(v), 4) for v in row[:3]] + [round(float(row[4]), 4)] for row in poses]
    p.write_text(json.dumps(meta | {"columns": ["t_s", "x_m", "y_m", "yaw_rad"], "path": rows}) + "\n")
    return p


def read_demo_path(video: str | Path) -> np.ndarray:
    """``[T, 2]`` x, y of a simulated demonstration's true path; BadInput when it has none beside it."""
    p = path_file(video)
    try:
        rows = json.loads(p.read_text())["path"]
        return np.array([[r[1], r[2]] for r in rows], dtype=float)
    except (OSError, ValueError, KeyError, IndexError, TypeError) as err:
        raise BadInput(f"{p}: no readable true path beside the demonstration ({err.__class__.__name__})") from None
