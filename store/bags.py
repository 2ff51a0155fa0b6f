"""Reading recordings (ROS 1 ``.bag`` files, ROS 2 ``.mcap`` files, ROS 2 bag directories with sqlite3 or
MCAP storage) via rosbags.

``read_streams`` makes one pass over the non-image topics a profile names and returns them as
arrays; ``iter_images`` decodes camera frames one at a time, so a long recording never sits in
memory decoded. Every rosbags failure (truncated file, corrupt chunk) becomes a one-line BagError.
"""

from __future__ import annotations

import logging
import tempfile
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from alignav.models.errors import AlignavError, BagError
from alignav.models.profile import RobotProfile

from .images import MAX_DECODE_PIXELS, decode_image, read_header

log = logging.getLogger(__name__)

IMAGE_TYPES = ("sensor_msgs/msg/CompressedImage", "sensor_msgs/msg/Image")
_DEFAULT_TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)


ROS1_MAGIC = b"#ROSBAG V2.0\n"
MCAP_MAGIC = b"\x89MCAP0\r\n"
_SUFFIX = {"ros1": ".bag", "mcap": ".mcap"}


def sniff_format(path: str | Path) -> str | None:
    """``ros1`` or ``mcap`` for a file that starts like one, else None (a directory, another file)."""
    path = Path(path)
    if not path.is_file():
        return None
    with open(path, "rb") as f:
        head = f.read(len(ROS1_MAGIC))
    return "ros1" if head.startswith(ROS1_MAGIC) else "mcap" if head.startswith(MCAP_MAGIC) else None


@contextmanager
def open_bag(path: str | Path):
    """An open AnyReader on one recording (a ``.bag`` or ``.mcap`` file, or a rosbag2 directory); errors become
    BagError naming the file. rosbags picks its reader by the name's suffix, so a ROS 1 bag or an MCAP file under
    another name (``run.MCAP``, an upload) is read through a link named as rosbags expects."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such recording")
    fmt = sniff_format(path)
    with ExitStack() as stack:
        source = path
        if fmt is not None and path.suffix != _SUFFIX[fmt]:
            source = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="alignav-bag-"))) / f"bag{_SUFFIX[fmt]}"
            source.symlink_to(path.resolve())
        try:
            reader = AnyReader([source], default_typestore=_DEFAULT_TYPESTORE)
            reader.open()
        except Exception as err:  # rosbags raises many types for bad files
            if fmt == "mcap" and not _ends_with(path, MCAP_MAGIC):
                raise BagError(f"{path}: the MCAP file is truncated: it does not end with the MCAP footer "
                               f"(was the recording stopped before it was closed?)") from None
            why = _why(err).replace(str(source), str(path))
            raise BagError(f"{path}: not a readable ROS 1 or ROS 2 bag ({why})") from None
        try:
            yield reader
        finally:
            try:
                reader.close()
            except Exception:  # the data was read; a failing close leaks a handle, not a result
                log.warning("%s: could not close the reader", path, exc_info=True)


def _ends_with(path: Path, tail: bytes) -> bool:
    with open(path, "rb") as f:
        f.seek(0, 2)
        if f.tell() < len(tail):
            return False
        f.seek(-len(tail), 2)
        return f.read() == tail


def _why(err: Exception) -> str:
    text = str(err).strip().splitlines()[0] if str(err).strip() else err.__class__.__name__
    return text[:200]


def stamp_ns(msg, fallback_ns: int) -> int:
    """The message's header stamp in ns (bag time where there is no header or it is zero)."""
    header = getattr(msg, "header", None)
    if header is None:
        return int(fallback_ns)
    t = int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
    return t if t > 0 else int(fallback_ns)


def _connections(reader, topic: str):
    return [c for c in reader.connections if c.topic == topic]


def _messages(reader, conns, path: Path):
    try:
        for conn, t, raw in reader.messages(connections=conns):
            yield conn, t, reader.deserialize(raw, conn.msgtype)
    except BagError:
        raise
    except Exception as err:
        raise BagError(f"{path}: the recording is truncated or corrupt ({_why(err)})") from None


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


@dataclass
class Streams:
    """A recording's non-image data as arrays (stamps in seconds, sorted)."""

    path: Path
    odom_t: np.ndarray
    odom_pose: np.ndarray  # [N, 3] x, y, yaw
    channels: dict[str, tuple[np.ndarray, np.ndarray]]  # IPT channel name -> (stamps, values)
    image_t: np.ndarray
    image_ok: np.ndarray  # bool per frame: decodable at the profile's size
    K: np.ndarray | None
    tags: tuple[np.ndarray, list[str]] | None
    dropped: dict[str, int] = field(default_factory=dict)


def _image_from_msg(msg, msgtype: str) -> np.ndarray | None:
    """RGB uint8 image from a CompressedImage or Image message (None when it does not decode)."""
    data = np.asarray(msg.data, dtype=np.uint8)
    if msgtype.endswith("CompressedImage"):  # JPEG or PNG (sensor_msgs' formats), size checked before decoding
        try:
            return decode_image(data.tobytes())
        except AlignavError:
            return None
    enc = msg.encoding.lower()
    channels = {"rgb8": 3, "bgr8": 3, "mono8": 1, "rgba8": 4, "bgra8": 4}.get(enc)
    if channels is None or data.size < msg.height * msg.step:
        return None
    rows = data[: msg.height * msg.step].reshape(msg.height, msg.step)[:, : msg.width * channels]
    img = rows.reshape(msg.height, msg.width, channels)
    conv = {"rgb8": None, "bgr8": cv2.COLOR_BGR2RGB, "mono8": cv2.COLOR_GRAY2RGB, "rgba8": cv2.COLOR_RGBA2RGB,
            "bgra8": cv2.COLOR_BGRA2RGB}[enc]
    return np.ascontiguousarray(img if conv is None else cv2.cvtColor(img, conv))


def _quick_size(msg, msgtype: str) -> tuple[int, int] | None:
    """(width, height) of a frame without a full decode (a compressed one: its header, then a 1/8 decode if it is
    of a camera's size), None when unreadable."""
    if msgtype.endswith("CompressedImage"):
        data = np.asarray(msg.data, dtype=np.uint8)
        try:
            header = read_header(data.tobytes())
        except AlignavError:
            return None
        if header.width * header.height > MAX_DECODE_PIXELS:
            return header.width, header.height  # of another size than any camera's: not decoded
        small = cv2.imdecode(data, cv2.IMREAD_REDUCED_GRAYSCALE_8)  # a 1/8 decode: does the body decode?
        return None if small is None else (header.width, header.height)
    img = _image_from_msg(msg, msgtype)
    return None if img is None else (img.shape[1], img.shape[0])


def read_streams(path: str | Path, profile: RobotProfile) -> Streams:
    """Read odometry, IPT channels, frame stamps, intrinsics and tags; BagError when a needed topic is missing."""
    path = Path(path)
    topics = profile.topics
    with open_bag(path) as reader:
        present = {c.topic for c in reader.connections}
        needed = ["image", "odometry"] + sorted({c.source for c in profile.ipt_channels})
        if profile.K is None:
            needed.append("camera_info")
        missing = [f"{topics[k]} ({k})" for k in needed if topics.get(k) not in present]
        if missing:
            raise BagError(f"{path}: missing topic(s) the profile {profile.name!r} needs: {', '.join(missing)}; "
                           f"the bag has {', '.join(sorted(present)) or 'no topics'}")
        dropped = {"odom_nonfinite": 0, "frames_corrupt": 0, "frames_wrong_size": 0}

        # Odometry.
        odom_t, odom = [], []
        for _, t, msg in _messages(reader, _connections(reader, topics["odometry"]), path):
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            pose = (p.x, p.y, yaw_from_quaternion(q.x, q.y, q.z, q.w))
            if not np.all(np.isfinite(pose)):
                dropped["odom_nonfinite"] += 1
                continue
            odom_t.append(stamp_ns(msg, t) * 1e-9)
            odom.append(pose)
        if len(odom_t) < 2:
            raise BagError(f"{path}: fewer than two usable odometry messages on {topics['odometry']}")

        # IPT channels.
        channels: dict[str, tuple[list, list]] = {c.name: ([], []) for c in profile.ipt_channels}
        for src in ("imu", "joint_states"):
            chans = [c for c in profile.ipt_channels if c.source == src]
            if not chans:
                continue
            for _, t, msg in _messages(reader, _connections(reader, topics[src]), path):
                ts = stamp_ns(msg, t) * 1e-9
                for c in chans:
                    if src == "imu":
                        vec, axis = c.field.split(".")
                        value = getattr(getattr(msg, vec), axis)
                    else:
                        names = list(msg.name)
                        if c.joint not in names:
                            continue
                        arr = getattr(msg, c.field)
                        i = names.index(c.joint)
                        if i >= len(arr):
                            continue
                        value = arr[i]
                    channels[c.name][0].append(ts)
                    channels[c.name][1].append(float(value))

        # Intrinsics.
        K = None
        if topics.get("camera_info") in present:
            for _, _, msg in _messages(reader, _connections(reader, topics["camera_info"]), path):
                k = np.asarray(msg.k if hasattr(msg, "k") else msg.K, dtype=float).reshape(3, 3)
                if np.all(np.isfinite(k)) and k[0, 0] > 0:
                    K = k
                    break

        # Frames: stamps, and whether each decodes at the profile's size.
        image_t, image_ok = [], []
        for conn, t, msg in _messages(reader, _connections(reader, topics["image"]), path):
            if conn.msgtype not in IMAGE_TYPES:
                raise BagError(f"{path}: {topics['image']} has type {conn.msgtype}, expected one of {IMAGE_TYPES}")
            size = _quick_size(msg, conn.msgtype)
            ok = size is not None and _size_matches(size, profile)
            if size is None:
                dropped["frames_corrupt"] += 1
            elif not ok:
                dropped["frames_wrong_size"] += 1
            image_t.append(stamp_ns(msg, t) * 1e-9)
            image_ok.append(ok)

        tags = None
        if topics.get("terrain") in present:
            tt, names = [], []
            for _, t, msg in _messages(reader, _connections(reader, topics["terrain"]), path):
                tt.append(t * 1e-9)
                names.append(str(msg.data))
            tags = (np.asarray(tt), names)

    if image_t and not any(image_ok):
        raise BagError(f"{path}: no camera frame on {topics['image']} decodes at the profile's "
                       f"{profile.image_width}x{profile.image_height} ({dropped['frames_corrupt']} corrupt, "
                       f"{dropped['frames_wrong_size']} of another size)")
    order = np.argsort(odom_t, kind="stable")
    sorted_channels: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for name, (stamps, values) in channels.items():
        o = np.argsort(stamps, kind="stable")
        sorted_channels[name] = (np.asarray(stamps)[o], np.asarray(values)[o])
    return Streams(path, np.asarray(odom_t)[order], np.asarray(odom)[order], sorted_channels, np.asarray(image_t),
                   np.asarray(image_ok, dtype=bool), K, tags, dropped)


def _size_matches(size: tuple[int, int], profile: RobotProfile) -> bool:
    # A 1/8 JPEG decode rounds the size up to a multiple of 8.
    w, h = size
    return abs(w - profile.image_width) < 8 and abs(h - profile.image_height) < 8


def iter_images(path: str | Path, profile: RobotProfile) -> Iterator[tuple[int, np.ndarray | None]]:
    """(frame index, RGB image or None where it does not decode) in the order ``read_streams`` counted them."""
    path = Path(path)
    with open_bag(path) as reader:
        for i, (conn, _, msg) in enumerate(_messages(reader, _connections(reader, profile.topics["image"]), path)):
            yield i, _image_from_msg(msg, conn.msgtype)


def frame_jpeg(path: str | Path, topic: str, index: int, quality: int = 90) -> bytes | None:
    """The ``index``-th frame on ``topic`` as JPEG bytes (a JPEG CompressedImage as it was recorded, anything
    else encoded), None past the last frame or where it does not decode. Only that message is deserialized."""
    path = Path(path)
    with open_bag(path) as reader:
        conns = _connections(reader, topic)
        try:
            for i, (conn, _, raw) in enumerate(reader.messages(connections=conns)):
                if i == index:
                    msg = reader.deserialize(raw, conn.msgtype)
                    break
            else:
                return None
        except Exception as err:
            raise BagError(f"{path}: the recording is truncated or corrupt ({_why(err)})") from None
    if conn.msgtype.endswith("CompressedImage") and "jpeg" in str(msg.format).lower():
        return bytes(np.asarray(msg.data, dtype=np.uint8))
    img = _image_from_msg(msg, conn.msgtype)
    return None if img is None else cv2.imencode(".jpg", img[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, quality])[1].tobytes()


def topic_summary(path: str | Path) -> dict[str, dict]:
    """Per topic: message type, count and mean rate (Hz, from bag time stamps)."""
    out: dict[str, dict] = {}
    with open_bag(path) as reader:
        for c in reader.connections:
            out.setdefault(c.topic, {"type": c.msgtype, "count": 0, "t": []})
        try:
            for conn, t, _ in reader.messages():
                e = out[conn.topic]
                e["count"] += 1
                e["t"].append(t)
        except Exception as err:
            raise BagError(f"{path}: the recording is truncated or corrupt ({_why(err)})") from None
    for e in out.values():
        t = np.asarray(e.pop("t"), dtype=np.float64) * 1e-9
        e["rate_hz"] = float((len(t) - 1) / (t[-1] - t[0])) if len(t) > 1 and t[-1] > t[0] else 0.0
    return out
