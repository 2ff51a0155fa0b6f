"""Social demonstrations on disk: one format for every source, and the readers of each source.

A demonstration file is one ``.npz`` of ``models.social.SocialDemos``' arrays plus ``format`` and ``tags``
(the scene tags of SCAND, or the operator's). Sources:

- ``from_pedestrian_scenes``: every walking person of ETH/UCY scene files (``store.pedestrians``);
- ``from_bag``: a SCAND bag (Jackal: ``/velodyne_points``, ``/jackal_velocity_controller/odom``,
  ``/bluetooth_teleop/joy``; Spot: ``/velodyne_points``, ``/odom``, ``/joystick``) or a teleoperated
  simulator run written by ``sim.scand_bag`` (Spot's names, ``/scan`` beside or instead of the cloud,
  ``/cmd_vel``, ``/tags``). The cloud is flattened to the same 2-D scan a simulated laser gives and kept
  as a bird's-eye raster (0.05 m over +-10 m: every obstacle point, not only each beam's nearest); the
  goal is the first pose more than 10 m ahead.

Every refusal is a DatasetError (a BagError for an unreadable bag) that names the file and what is missing.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from alignav.models.errors import DatasetError
from alignav.models.social import (
    SCAN_BEAMS,
    SCAN_RANGE_M,
    SocialDemos,
    beam_angles,
    bev_raster,
    concatenate_demos,
    demonstrations_from_odometry,
    demonstrations_from_tracks,
    obstacle_points,
    pack_bev,
    scan_from_points,
)

from .bags import _connections, _messages, open_bag, stamp_ns, yaw_from_quaternion
from .pedestrians import OBSERVATION_DT_S, read_scene, scene_files

FORMAT = "alignav-social-demos/2"  # /2 added each state's past scans (history, history_pose)
ODOM_TOPICS = ("/jackal_velocity_controller/odom", "/odom")
JOY_TOPICS = ("/bluetooth_teleop/joy", "/joystick")
CLOUD_TOPIC, SCAN_TOPIC, TAGS_TOPIC = "/velodyne_points", "/scan", "/tags"


def save_demos(path: str | Path, demos: SocialDemos, tags: list[str] | None = None, source: str = "") -> Path:
    """Write ``demos`` to ``path`` (.npz), whole or not at all."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.partial.npz")
    arrays = demos.to_arrays()
    arrays["scene"] = arrays["scene"].astype(str)
    np.savez_compressed(tmp, format=np.array(FORMAT),
                        meta=np.array(json.dumps({"tags": sorted(set(tags or [])), "source": source})), **arrays)
    tmp.rename(path)
    return path


def load_demos(path: str | Path) -> tuple[SocialDemos, dict]:
    """The demonstrations of a file written by ``save_demos`` and its metadata (tags, source)."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as f:
            if "format" in f and str(f["format"]).startswith("alignav-social-demos/") and str(f["format"]) != FORMAT:
                raise DatasetError(f"{path}: written as {f['format']}, this version reads {FORMAT}: make it again "
                                   "(alignav social demos / alignav social import)")
            if "format" not in f or str(f["format"]) != FORMAT:
                raise DatasetError(f"{path}: not an alignav social demonstration file (format {FORMAT})")
            missing = [k for k in SocialDemos.__dataclass_fields__ if k not in f]
            if missing:
                raise DatasetError(f"{path}: missing arrays {missing}")
            demos = SocialDemos.from_arrays({k: f[k] for k in SocialDemos.__dataclass_fields__})
            meta = json.loads(str(f["meta"]))
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
        raise DatasetError(f"{path}: not a readable .npz demonstration file ({err.__class__.__name__})") from None
    if demos.path_start[-1] != len(demos.path) or demos.people_start[-1] != len(demos.people):
        raise DatasetError(f"{path}: its path or people offsets do not match their arrays")
    return demos, meta


def from_pedestrian_scenes(folder: str | Path, stride: int = 5) -> SocialDemos:
    """Every walking person of every ETH/UCY scene in ``folder`` as a demonstrator (every stride-th state)."""
    parts = []
    for path in scene_files(folder).values():
        scene = read_scene(path)
        parts.append(demonstrations_from_tracks(scene.name, [(t.person, t.t_s, t.xy) for t in scene.tracks],
                                                OBSERVATION_DT_S, stride=stride))
    return concatenate_demos(parts)


def _cloud_points(msg) -> np.ndarray:
    """x, y, z ``[N, 3]`` of a PointCloud2 (float32 fields at their offsets, any point_step)."""
    fields = {f.name: f for f in msg.fields}
    if not {"x", "y", "z"} <= set(fields) or any(fields[n].datatype != 7 for n in "xyz"):
        raise ValueError("a PointCloud2 without float32 x, y and z")
    n = int(msg.width) * int(msg.height)
    raw = np.asarray(msg.data, dtype=np.uint8)
    if n == 0:
        return np.zeros((0, 3))
    if len(raw) < n * int(msg.point_step):
        raise ValueError("a PointCloud2 shorter than width x height x point_step")
    dtype = np.dtype({"names": list("xyz"), "formats": ["<f4"] * 3 if not msg.is_bigendian else [">f4"] * 3,
                      "offsets": [fields[c].offset for c in "xyz"], "itemsize": int(msg.point_step)})
    pts = np.frombuffer(raw[:n * int(msg.point_step)].tobytes(), dtype=dtype)
    return np.column_stack([pts["x"], pts["y"], pts["z"]]).astype(np.float64)


def from_bag(path: str | Path, scene: str | None = None, goal_beyond_m: float = 10.0) -> tuple[SocialDemos, dict]:
    """The demonstration states of one SCAND bag or teleoperated run, and what was read (topics, counts, tags).
    Odometry with a NaN is dropped and counted; a bag without odometry, or without a cloud or scan, is refused.
    ``goal_beyond_m``: each state's goal is the first pose more than this far ahead (SCAND's 10 m)."""
    path = Path(path)
    name = scene or path.stem
    with open_bag(path) as reader:
        # Topics with messages: a writer may declare a topic it never wrote (a run without a point cloud).
        topics = {c.topic for c in reader.connections if c.msgcount > 0}
        odom_topic = next((t for t in ODOM_TOPICS if t in topics), None)
        if odom_topic is None:
            raise DatasetError(f"{path}: no odometry topic ({' or '.join(ODOM_TOPICS)}); it has {sorted(topics)}")
        sensor = CLOUD_TOPIC if CLOUD_TOPIC in topics else SCAN_TOPIC if SCAN_TOPIC in topics else None
        if sensor is None:
            raise DatasetError(f"{path}: no {CLOUD_TOPIC} (PointCloud2) or {SCAN_TOPIC} (LaserScan); it has {sorted(topics)}")
        t, pose, twist, dropped = [], [], [], 0
        for _, bag_t, msg in _messages(reader, _connections(reader, odom_topic), path):
            p, q, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
            row = (p.x, p.y, yaw_from_quaternion(q.x, q.y, q.z, q.w), tw.linear.x, tw.angular.z)
            if not np.all(np.isfinite(row)):
                dropped += 1
                continue
            t.append(stamp_ns(msg, bag_t) / 1e9)
            pose.append(row[:3])
            twist.append(row[3:])
        scan_t, scans, bevs = [], [], []
        angles = beam_angles(SCAN_BEAMS)
        for _, bag_t, msg in _messages(reader, _connections(reader, sensor), path):
            try:
                if sensor == CLOUD_TOPIC:
                    cloud = _cloud_points(msg)
                    scan = scan_from_points(cloud)
                    bevs.append(pack_bev(bev_raster(obstacle_points(cloud)[:, :2])))  # what the cloud has beyond a scan
                else:
                    r = np.asarray(msg.ranges, dtype=np.float64)
                    a = msg.angle_min + msg.angle_increment * np.arange(len(r))
                    ok = np.isfinite(r) & (r >= msg.range_min) & (r <= min(msg.range_max, SCAN_RANGE_M))
                    pts = np.column_stack([r[ok] * np.cos(a[ok]), r[ok] * np.sin(a[ok]), np.zeros(ok.sum())])
                    scan = scan_from_points(pts)
            except ValueError as err:
                raise DatasetError(f"{path}: {sensor} at {bag_t / 1e9:.2f} s: {err}") from None
            scan_t.append(stamp_ns(msg, bag_t) / 1e9)
            scans.append(scan)
        tags = []
        if TAGS_TOPIC in topics:
            tags = sorted({m.data for _, _, m in _messages(reader, _connections(reader, TAGS_TOPIC), path)})
        joy_topic = next((j for j in JOY_TOPICS if j in topics), None)
        joy = sum(c.msgcount for c in _connections(reader, joy_topic)) if joy_topic else 0  # counted, not read
    if len(t) < 2:
        raise DatasetError(f"{path}: fewer than 2 usable odometry messages on {odom_topic} ({dropped} with NaN dropped)")
    order = np.argsort(t)
    demos = demonstrations_from_odometry(name, np.array(t)[order], np.array(pose)[order], np.array(twist)[order],
                                         np.array(scan_t), np.array(scans).reshape(len(scans), len(angles)),
                                         goal_beyond_m=goal_beyond_m, bevs=np.array(bevs) if bevs else None)
    if len(demos) == 0:
        raise DatasetError(f"{path}: no state has a pose more than {goal_beyond_m:g} m ahead (the run covers "
                           f"{np.linalg.norm(np.ptp(np.array(pose)[:, :2], axis=0)):.1f} m): nothing to learn from")
    info = {"odometry_topic": odom_topic, "sensor_topic": sensor, "odometry": len(t), "odometry_dropped_nan": dropped,
            "sensor_messages": len(scans), "joystick_messages": joy, "states": len(demos), "tags": tags}
    return demos, info

