"""Robots watched through the server: a robot streams frames, scans and its odometry pose to ``/v1/stream`` under
a name; viewers list robots (``GET /v1/robots``), watch them (``WS /v1/robots/watch``) and send them goals
(``POST /v1/robots/{name}/goal``).

Over a real ``alignav serve`` on a copy of the session's deployed model; the robots are plain WebSocket clients
sending real simulator JPEGs, and one is a real ``alignav sim drive`` process. The registry's forgetting is
checked on the class itself with a short ``keep_s``.
"""

from __future__ import annotations

import asyncio
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from urllib.parse import urlencode

import httpx
import numpy as np
import pytest
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect

from alignav.bench.live import REPO, TOKENS, Process, auth, free_port
from alignav.models.planner import PlannerSettings, sample_arcs
from alignav.server.robots import REPLACED_REASON, RobotRegistry
from tests.conftest import serve_copy


@pytest.fixture(scope="module")
def server(tmp_path_factory, deployed_data):
    srv = serve_copy(deployed_data, tmp_path_factory.mktemp("robots") / "data")
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def frames() -> list[bytes]:
    """Real 640x480 simulator JPEGs (a drive through trail_narrow)."""
    from alignav.bench.planning import sample_frames
    return sample_frames(3)[0]


def ws_url(server, path: str, role: str | None = "robot", **query) -> str:
    if role is not None:
        query["token"] = TOKENS[role]
    return server.url.replace("http", "ws") + path + (f"?{urlencode(query)}" if query else "")


class Robot:
    """A robot as a plain WebSocket client: a control message and a frame, then wait for the answer."""

    def __init__(self, server, name: str | None, costmap: bool = True):
        query = {"costmap": "true"} if costmap else {}
        if name is not None:
            query["robot"] = name
        self.ws = connect(ws_url(server, "/v1/stream", **query), max_size=None, open_timeout=20)
        self.other: list[dict] = []  # what the server sent besides answers (goals)

    def control(self, **msg) -> None:
        self.ws.send(json.dumps({"goal_x": 4.0, "goal_y": 1.0} | msg))

    def answer(self, timeout: float = 30) -> dict:
        deadline = time.monotonic() + timeout
        while True:
            msg = json.loads(self.ws.recv(max(0.1, deadline - time.monotonic())))
            if msg["type"] in ("plan", "error"):
                return msg
            self.other.append(msg)

    def step(self, frame: bytes, **control) -> dict:
        self.control(**control)
        self.ws.send(frame)
        return self.answer()

    def close(self) -> None:
        self.ws.close()


def watch(server, role: str = "operator", **kw):
    return connect(ws_url(server, "/v1/robots/watch", role), max_size=None, open_timeout=20, **kw)


def next_about(ws, name: str, until=lambda m: True, timeout: float = 30) -> dict:
    """The first watch message about ``name`` for which ``until`` holds (others are skipped)."""
    deadline = time.monotonic() + timeout
    while True:
        msg = json.loads(ws.recv(max(0.1, deadline - time.monotonic())))
        if msg["name"] == name and until(msg):
            return msg


def listed(server, name: str) -> dict | None:
    r = server.client.get("/v1/robots", headers=auth("operator"))
    assert r.status_code == 200, r.text
    return next((x for x in r.json() if x["name"] == name), None)


def closed_with(ws) -> tuple[int, str]:
    """The close code and reason the server ended ``ws`` with."""
    with pytest.raises(ConnectionClosed) as closed:
        ws.recv(20)
    return closed.value.rcvd.code, closed.value.rcvd.reason


def handshake_refused(url: str) -> int:
    with pytest.raises(InvalidStatus) as refused:
        with connect(url, open_timeout=20):
            pass
    return refused.value.response.status_code


def test_viewers_see_a_robots_pose_plan_and_costmap_under_its_name_and_send_it_goals(server, frames):
    viewer = watch(server)
    robot = Robot(server, "rover-1")
    try:
        pose = [1.0, 2.0, math.pi / 2]
        info = {"world": "marble_detour", "terrain": "grass", "battery": 87}
        plan = robot.step(frames[0], stamp=1.5, pose=pose, info=info)
        assert plan["type"] == "plan" and plan["seq"] == 1 and len(plan["arcs"]) == 31
        # An infinite clearance (no scan: no obstacle in sight) is null, as in the HTTP answer: strict JSON.
        assert all(a["clearance_m"] is None for a in plan["arcs"])

        msg = next_about(viewer, "rover-1", lambda m: m["plan"] is not None)
        assert msg["type"] == "robot" and msg["connected"] and msg["error"] is None
        assert msg["pose"] == pose and msg["info"] == info
        # The goal, 4 m ahead and 1 m left of a robot facing +y at (1, 2), is at (0, 6) in its odometry frame.
        assert msg["goal"] == pytest.approx([0.0, 6.0])
        p = msg["plan"]
        assert (p["arcs"], p["chosen"], p["command"]) == (plan["arcs"], plan["chosen"], plan["command"])
        assert p["model_version"] == server.pipeline["model"]["version"] and p["latency_ms"] > 0
        assert p["seq"] == 1 and p["stamp"] == 1.5 and p["pose"] == pose
        cm = msg["costmap"]
        assert cm == plan["costmap"] and cm["width"] * cm["height"] > 0 and cm["cells"]
        assert msg["rate_hz"] > 0 and msg["t"] > time.time() - 60

        # A viewer that comes later is told about every known robot at once.
        with watch(server, role="robot") as late:  # readers are every role, robots too
            first = next_about(late, "rover-1", timeout=10)
            assert first["plan"]["seq"] == 1 and first["costmap"] == cm

        row = listed(server, "rover-1")
        assert row["connected"] and row["pose"] == pose and row["goal"] == pytest.approx([0.0, 6.0])
        assert row["info"] == info and row["rate_hz"] > 0 and row["error"] is None
        assert row["model_version"] == p["model_version"] and row["latency_ms"] == p["latency_ms"]
        assert time.time() - 60 < row["last_seen"] <= time.time()

        # An operator's goal reaches the robot's stream, in the robot's odometry frame.
        r = server.client.post("/v1/robots/rover-1/goal", json={"x": 3.0, "y": -2.5}, headers=auth("operator"))
        assert r.status_code == 202 and r.json() == {"name": "rover-1", "goal": [3.0, -2.5]}
        goal = json.loads(robot.ws.recv(10))
        assert goal == {"type": "goal", "x": 3.0, "y": -2.5}
        assert next_about(viewer, "rover-1", lambda m: m["goal_requested"] is not None)["goal_requested"] == [3.0, -2.5]
        h = auth("operator") | {"content-type": "application/json"}
        for body in ('{"x": NaN, "y": 0}', '{"x": 1, "y": Infinity}', '{"x": 1}', '{"x": "far", "y": 1}'):
            assert server.client.post("/v1/robots/rover-1/goal", content=body, headers=h).status_code == 422, body
        assert server.client.post("/v1/robots/nobody/goal", json={"x": 1, "y": 1}, headers=auth("operator")).status_code == 404
        assert server.client.post("/v1/robots/rover-1/goal", json={"x": 1, "y": 1}, headers=auth("robot")).status_code == 403
        assert robot.step(frames[1], pose=pose)["type"] == "plan"
        assert robot.other == []  # the rejected goals never reached it

        robot.close()
        gone = next_about(viewer, "rover-1", lambda m: not m["connected"])
        assert gone["plan"]["seq"] == 2 and gone["pose"] == pose  # its last state stays on show
        assert listed(server, "rover-1")["connected"] is False
        r = server.client.post("/v1/robots/rover-1/goal", json={"x": 1, "y": 1}, headers=auth("operator"))
        assert r.status_code == 409 and "not connected" in r.json()["detail"]
    finally:
        robot.close()
        viewer.close()


def test_bad_names_and_non_finite_poses_are_refused_and_nothing_is_recorded(server, frames):
    for bad in ("two words", "x" * 65, "a/b", "", "r\u00e9"):
        ws = connect(ws_url(server, "/v1/stream", robot=bad), open_timeout=20)
        code, reason = closed_with(ws)
        assert code == 1008 and "robot name" in reason, (bad, code, reason)
    names = [x["name"] for x in server.client.get("/v1/robots", headers=auth("operator")).json()]
    assert not [n for n in names if " " in n or "/" in n or len(n) > 64 or not n]

    robot = Robot(server, "careful.bot_2")
    try:
        good = {"pose": [0.5, -1.0, 0.1], "info": {"world": "trail_narrow"}}
        assert robot.step(frames[0], **good)["type"] == "plan"
        bad_controls = [
            {"pose": [float("nan"), 0.0, 0.0]}, {"pose": [0.0, float("inf"), 0.0]}, {"pose": [1.0, 2.0]},
            {"pose": ["1", 0, 0]}, {"goal_x": float("nan")},
            {"info": {f"k{i}": i for i in range(9)}}, {"info": {"world": "w" * 65}}, {"info": {"a": {"nested": 1}}},
            {"info": {"a": float("inf")}}, {"people": [[1.0, 0.0, float("nan"), 0.0]]}, {"people": [[1.0, 0.0, 0.0]]},
            {"people": [[0.0] * 4] * 65}, {"people": [[80.0, 0.0, 0.0, 0.0]]}, {"people": [[1.0, 0.0, 9.0, 0.0]]},
            {"people": {"x": 1}}, {"pose": [9.0, 9.0, 0.0], "info": {"ok": "fine", "bad": float("nan")}},
        ]
        for control in bad_controls:
            robot.control(**control)
            err = json.loads(robot.ws.recv(10))
            assert err["type"] == "error" and err["status"] == 422 and "bad control message" in err["detail"], control
        row = listed(server, "careful.bot_2")
        assert row["pose"] == good["pose"] and row["info"] == good["info"]  # nothing of the bad ones was kept
        c, s = math.cos(0.1), math.sin(0.1)  # the good message's goal (4, 1) in its base frame, in odometry
        assert row["goal"] == pytest.approx([0.5 + 4 * c - s, -1.0 + 4 * s + c])
        assert row["error"]["status"] == 422 and "finite" in row["error"]["detail"]
        # The frame after them is planned with the last good control message; the error is then over.
        plan = robot.step(frames[1])
        assert plan["type"] == "plan" and listed(server, "careful.bot_2")["error"] is None
    finally:
        robot.close()


def _person_scan(x_m: float, radius_m: float = 0.25) -> dict:
    """A 181-beam scan over the front half (8 m where nothing is hit) that sees one body at ``(x_m, 0)``."""
    angles = np.linspace(-math.pi / 2, math.pi / 2, 181)
    along = x_m * np.cos(angles)
    inside = radius_m ** 2 - (x_m * np.sin(angles)) ** 2
    ranges = np.where(inside > 0, along - np.sqrt(np.clip(inside, 0, None)), 8.5)
    return {"angle_min": -math.pi / 2, "angle_increment": math.pi / 180, "range_max": 8.0,
            "ranges": np.round(ranges, 3).tolist()}


def test_a_robot_that_tracks_people_has_them_planned_round_given_way_to_and_shown(server, frames):
    robot, viewer = Robot(server, "walker-aware"), watch(server)
    try:
        # Someone 1.4 m ahead blocks every arc. Tracked as a person, the robot stands for them; the same laser
        # points untracked are a post, and it turns in place to go round.
        scan, person = _person_scan(1.4), [[1.4, 0.0, -0.5, 0.0]]
        waiting = robot.step(frames[0], goal_x=6.0, goal_y=0.0, scan=scan, people=person, pose=[0.0, 0.0, 0.0])
        assert waiting["type"] == "plan" and waiting["command"] == {"v": 0.0, "omega": 0.0}
        assert waiting["people"] == person
        shown = next_about(viewer, "walker-aware", lambda m: (m.get("plan") or {}).get("people") is not None)
        assert shown["plan"]["people"] == person  # the live view draws them beside the plan
        # Someone who stays in the way is waited for 4 s at a time; then the robot goes round after all.
        time.sleep(4.2)
        impatient = robot.step(frames[0], goal_x=6.0, goal_y=0.0, scan=scan, people=person, pose=[0.0, 0.0, 0.0])
        assert impatient["command"]["v"] == 0.0 and impatient["command"]["omega"] != 0.0
        turning = robot.step(frames[0], goal_x=6.0, goal_y=0.0, scan=scan, pose=[0.0, 0.0, 0.0])
        assert turning["command"]["v"] == 0.0 and turning["command"]["omega"] != 0.0 and turning.get("people") is None
        # A person standing where the plan would go costs the arcs that pass them: the plan keeps further away.
        free = robot.step(frames[0], goal_x=6.0, goal_y=0.0, pose=[0.0, 0.0, 0.0])
        k, points = sample_arcs(PlannerSettings())
        on_the_way = points[int(np.argmin(np.abs(k - free["arcs"][free["chosen"]]["curvature"]))), 5]  # 2.5 m along
        near = robot.step(frames[0], goal_x=6.0, goal_y=0.0, people=[[*on_the_way.tolist(), 0.0, 0.0]],
                          pose=[0.0, 0.0, 0.0])
        gap = lambda plan: np.min(np.linalg.norm(  # noqa: E731
            points[int(np.argmin(np.abs(k - plan["arcs"][plan["chosen"]]["curvature"])))] - on_the_way, axis=1))
        assert gap(free) < 0.05 and gap(near) > 1.0
    finally:
        robot.close()
        viewer.close()


def test_a_stream_message_with_a_scan_has_the_social_planners_answer_beside_the_terrain_plan(server, frames):
    """The terrain plan and the deployed social planner on one message: nothing deployed is an error block
    beside a terrain plan that is still answered; a planner trained by the job and deployed answers with its
    branch and plan, and the live view gets both."""
    from tests.test_social_service import _scan, _train, zara_cut
    cut = zara_cut()
    r = server.client.post("/v1/social-datasets?name=zara-cut.txt", content=cut,
                           headers=auth("operator") | {"content-type": "application/octet-stream"})
    assert r.status_code == 201, r.text
    social = {"scan": _scan(), "velocity": [0.5, 0.0]}
    robot, viewer = Robot(server, "social-bot"), watch(server)
    try:
        alone = robot.step(frames[0], goal_x=8.0, goal_y=0.5, pose=[0.0, 0.0, 0.0], social=social)
        assert alone["type"] == "plan" and alone["arcs"] and alone["social"]["error"]["status"] == 409
        planner_id, job = _train(server, [r.json()["id"]])
        assert job["state"] == "succeeded", job
        assert server.client.post("/v1/social-planner-deployments", json={"planner_id": planner_id},
                                  headers=auth("operator")).status_code == 201
        both = robot.step(frames[1], goal_x=8.0, goal_y=0.5, pose=[0.1, 0.0, 0.0], social=social,
                          people=[[4.2, 0.0, -0.8, 0.0]])
        assert both["type"] == "plan" and both["arcs"] and both["command"] is not None  # the terrain plan
        answer = both["social"]
        assert answer["planner_id"] == planner_id and answer["branch"] in ("classical", "learned")
        plan = np.asarray(answer["plan"])
        assert plan.shape[1] == 2 and np.isfinite(plan).all() and np.linalg.norm(plan[-1] - [8.0, 0.5]) < 1.0
        assert answer["people"] == [[4.2, 0.0, -0.8, 0.0]]
        shown = next_about(viewer, "social-bot", lambda m: "branch" in ((m.get("plan") or {}).get("social") or {}))
        assert shown["plan"]["social"]["branch"] == answer["branch"] and shown["plan"]["arcs"]
    finally:
        robot.close()
        viewer.close()


def test_streaming_watching_and_goals_follow_the_roles(server):
    assert handshake_refused(ws_url(server, "/v1/stream", "operator", robot="op")) == 403  # a reader cannot stream
    assert handshake_refused(ws_url(server, "/v1/stream", None, robot="anon")) == 403
    assert handshake_refused(ws_url(server, "/v1/robots/watch", None)) == 403
    assert handshake_refused(server.url.replace("http", "ws") + "/v1/robots/watch?token=not-a-token-1234") == 403
    for role in ("robot", "operator", "admin"):
        with watch(server, role) as ws:
            ws.ping().wait(10)  # accepted and alive
    assert server.client.get("/v1/robots").status_code == 401
    assert server.client.get("/v1/robots", headers=auth("robot")).status_code == 200
    assert server.client.post("/v1/robots/x/goal", json={"x": 0, "y": 0}).status_code == 401


def test_a_newer_connection_under_a_name_replaces_the_older_one(server, frames):
    old = Robot(server, "twin")
    new = None
    try:
        assert old.step(frames[0], pose=[0.0, 0.0, 0.0])["type"] == "plan"
        new = Robot(server, "twin")
        assert closed_with(old.ws) == (1008, REPLACED_REASON)
        assert new.step(frames[1], pose=[5.0, 5.0, 0.0])["type"] == "plan"
        rows = [x for x in server.client.get("/v1/robots", headers=auth("operator")).json() if x["name"] == "twin"]
        assert len(rows) == 1 and rows[0]["connected"] and rows[0]["pose"] == [5.0, 5.0, 0.0]  # the old one's end
        # changed nothing; the new one's entry is its own
        assert rows[0]["plans"] == 1
        # Without a name, a robot is robot-N.
        anon = Robot(server, None)
        anon.step(frames[0])
        names = [x["name"] for x in server.client.get("/v1/robots", headers=auth("operator")).json()]
        assert any(n.startswith("robot-") and n[6:].isdigit() for n in names)
        anon.close()
    finally:
        old.close()
        if new is not None:
            new.close()


def slow_link_socket(port: int) -> socket.socket:
    """A viewer's socket as over a slow link: small segments and a small receive window, so the server's
    socket buffers hold about 100 kB for it (on loopback they would grow to 4 MB before it looked slow).
    Its client does not compress (permessage-deflate makes an update about 1 kB instead of 6)."""
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_MAXSEG, 1000)
    s.connect(("127.0.0.1", port))
    return s


@pytest.mark.slow  # 50 plans: 15 to 24 s on two busy cores (the registry test checks the slots in 1 s)
def test_a_slow_viewer_skips_to_the_newest_state_and_a_gone_viewer_leaves_the_robot_be(server, frames):
    robot = Robot(server, "busy")
    slow = connect(ws_url(server, "/v1/robots/watch", "operator"), sock=slow_link_socket(server.port), max_size=None,
                   max_queue=1, compression=None, ping_interval=None, open_timeout=20)
    vanishing = watch(server)
    try:
        n = 50
        info = {f"key{j}": f"{j}" * 64 for j in range(8)}  # the most info a robot may send: 6 kB an update
        for i in range(n):  # each frame waits for its plan: 50 plans, each an update with its frame's pose
            plan = robot.step(frames[i % len(frames)], stamp=i, pose=[0.1 * i, 0.0, 0.0], info=info)
            assert plan["type"] == "plan" and plan["dropped"] == 0
            if i == 5:  # a viewer that vanishes without a word changes nothing for the robot
                vanishing.socket.shutdown(socket.SHUT_RDWR)
                vanishing.socket.close()
        got = []
        while True:
            try:
                got.append(json.loads(slow.recv(1.5)))
            except TimeoutError:
                break
        about = [m for m in got if m["name"] == "busy"]
        assert 0 < len(about) < n, len(about)
        newest = about[-1]
        assert newest["plan"]["seq"] == n and newest["pose"] == pytest.approx([0.1 * (n - 1), 0.0, 0.0])
        seqs = [m["plan"]["seq"] for m in about if m["plan"] is not None]
        assert seqs == sorted(seqs) and len(set(seqs)) < n
        assert listed(server, "busy")["plans"] == n
        slow.close()
        assert robot.step(frames[0], pose=[9.0, 0.0, 0.0])["type"] == "plan"
    finally:
        robot.close()
        slow.close()


def test_the_registry_keeps_one_slot_per_robot_per_viewer_and_forgets_a_gone_robot_after_keep_s():
    async def scenario() -> None:
        reg = RobotRegistry(keep_s=0.2)
        viewer = reg.watch()
        session, replaced = reg.connect("a")
        assert replaced is None
        for i in range(50):
            reg.control(session, (1.0, 0.0), (float(i), 0.0, 0.0), {"world": "w"})
            reg.planned(session, {"arcs": [], "chosen": 0, "command": {"v": 0.5, "omega": 0.0}, "latency_ms": 3.0,
                                  "model_version": 1, "costmap": {"cells": "AA=="}}, pose=(float(i), 0.0, 0.0), seq=i)
        assert list(viewer.dirty) == ["a"]  # 100 updates, one slot
        msg = json.loads(reg.message(viewer.take()))
        assert msg["plan"]["seq"] == 49 and msg["pose"] == [49.0, 0.0, 0.0] and msg["goal"] == [50.0, 0.0]
        assert viewer.take() is None
        # The pose of a planning robot waits (hold_s) for its frame's plan, to go out with it as one update...
        reg.control(session, (1.0, 0.0), (50.0, 0.0, 0.0), None)
        assert viewer.take() is None
        await asyncio.sleep(0.35)  # ...or alone when no plan came
        assert json.loads(reg.message(viewer.take()))["pose"] == [50.0, 0.0, 0.0]
        other, _ = reg.connect("pose-only")  # a robot that never planned: its poses go out at once
        reg.control(other, None, (1.0, 1.0, 0.0), None)
        assert list(viewer.dirty) == ["pose-only"] and json.loads(reg.message("pose-only"))["pose"] == [1.0, 1.0, 0.0]
        reg.disconnect(other)
        viewer.dirty.clear()

        reg.disconnect(session)
        assert json.loads(reg.message(viewer.take()))["connected"] is False
        back, _ = reg.connect("a")  # back within keep_s: not forgotten
        await asyncio.sleep(0.3)
        assert reg.names() == ["a"] and reg.summary("a")["connected"]
        reg.disconnect(back)
        reg.disconnect(back)  # twice changes nothing
        later, _ = reg.connect("b")
        await asyncio.sleep(0.1)
        assert reg.summary("a")["connected"] is False
        await asyncio.sleep(0.2)
        assert reg.names() == ["b"] and reg.summary("a") is None and reg.summary("pose-only") is None
        while (name := viewer.take()) != "a":
            assert name is not None
        assert json.loads(reg.message("a")) == {"type": "gone", "name": "a"}
        # A stale session's updates are ignored.
        reg.control(back, (1.0, 0.0), (7.0, 7.0, 0.0), None)
        assert reg.summary("a") is None
        reg.unwatch(viewer)
        assert reg.watchers == 0
    asyncio.run(scenario())


@pytest.mark.slow
def test_sim_drive_is_a_robot_process_that_reconnects_obeys_goals_and_stops_on_sigterm(deployed_data, tmp_path):
    """``alignav sim drive`` started before its server is up: it connects once the server is, streams with
    rate_hz > 0 and the people of its world, drives to an operator's goal, reconnects after the server
    restarts, and exits 0 at SIGTERM."""
    data = tmp_path / "data"
    shutil.copytree(deployed_data[0], data)
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    h = auth("operator")

    def serve(n: int) -> Process:
        env = os.environ | {"ALIGNAV_TOKENS": ",".join(f"{r}:{t}" for r, t in TOKENS.items())}
        p = Process(["serve", "--port", str(port), "--data-dir", str(data), "--workers", "0"], env,
                    tmp_path / f"server-{n}.log")
        p.wait_until_up(f"{url}/healthz", "server")
        return p

    def wait_for(pred, what: str, timeout: float = 60) -> dict:
        deadline = time.monotonic() + timeout
        while True:
            rows = {x["name"]: x for x in httpx.get(f"{url}/v1/robots", headers=h, timeout=10).json()}
            row = rows.get("sim-1")
            if row is not None and pred(row):
                return row
            assert time.monotonic() < deadline, f"{what}: {row}\n{log.read_text()[-3000:]}"
            time.sleep(0.3)

    log = tmp_path / "drive.log"
    with open(log, "wb") as out:
        drive = subprocess.Popen([sys.executable, "-m", "alignav", "sim", "drive", "--server", url, "--token",
                                  TOKENS["robot"], "--world", "sidewalk_people", "--name", "sim-1", "--seed", "2",
                                  "--renderer", "tiny", "--physics-hz", "100", "--no-patrol"], cwd=REPO, stdout=out,
                                 stderr=subprocess.STDOUT)
    srv = None
    try:
        time.sleep(1.0)  # it starts with nothing to connect to
        srv = serve(1)
        row = wait_for(lambda r: r["rate_hz"] > 0, "streaming")
        assert row["connected"] and row["info"]["world"] == "sidewalk_people" and isinstance(row["info"]["terrain"], str)
        # A world with people: the robot tracks them (the first walks into its laser's range within seconds).
        assert wait_for(lambda r: (r["people"] or 0) > 0, "tracking people")["people"] <= 3
        assert len(row["pose"]) == 3 and row["model_version"] == deployed_data[1]["model"]["version"]
        # An operator's goal: its control messages then aim there (the goal they imply, in odometry, is it).
        x, y = row["pose"][0] + 6.0, row["pose"][1] + 6.0
        assert httpx.post(f"{url}/v1/robots/sim-1/goal", json={"x": x, "y": y}, headers=h).status_code == 202
        wait_for(lambda r: r["goal"] is not None and math.dist(r["goal"], (x, y)) < 1e-6, "the new goal")

        srv.kill()
        srv = serve(2)
        wait_for(lambda r: r["connected"] and r["pose"] is not None, "reconnected")

        t0 = time.monotonic()
        drive.send_signal(signal.SIGTERM)
        assert drive.wait(15) == 0
        assert time.monotonic() - t0 < 10
        wait_for(lambda r: not r["connected"], "disconnected", timeout=10)
        text = log.read_text()
        assert "sim-1 connected" in text and "stopped" in text and "Traceback" not in text, text[-3000:]
    finally:
        if drive.poll() is None:
            drive.kill()
        if srv is not None:
            srv.kill()
