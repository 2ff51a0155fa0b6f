"""The UI's parts without a browser: the ranking draft (clicks -> the API's ranking), the geometry and colours
the 3-D view draws (arcs, costmap planes, grounds, the Rank tab's board), the robots' status lines, the watch
stream's client, the simulated robots' command line, and what the UI does not import."""

from __future__ import annotations

import base64
import subprocess
import sys

import numpy as np
import pytest

from alignav.models.planner import PlannerSettings, sample_arcs
from alignav.webui.draw import arc_points, arcs_segments, costmap_cells, costmap_image, ground_under_costmap
from alignav.webui.ranking import RankingDraft


def test_one_click_per_cluster_ranks_eight_clusters_with_ties():
    draft = RankingDraft(list(range(8)))
    clicks = {3: 1, 0: 2, 5: 2, 1: 4, 2: 5, 4: 6, 6: 7, 7: 8}
    for cluster, rank in clicks.items():
        draft.set_rank(cluster, rank)
    assert len(clicks) == 8  # 8 clicks, then one submit: within the 16
    assert draft.to_ranking() == [[3], [0, 5], [1], [2], [4], [6], [7]]
    assert draft.describe() == "3 > 0 = 5 > 1 > 2 > 4 > 6 > 7"


def test_undo_reverts_clicks_in_reverse_order_and_knows_when_to_stop():
    draft = RankingDraft([0, 1, 2], ranking=[[2], [0], [1]])
    assert draft.ranks == {0: 2, 1: 3, 2: 1} and not draft.can_undo
    draft.set_rank(0, 1)
    draft.set_rank(0, 3)
    draft.set_rank(1, 1)
    assert draft.to_ranking() == [[1, 2], [0]]
    assert draft.undo() == 1 and draft.undo() == 0
    assert draft.ranks[0] == 1
    assert draft.undo() == 0 and draft.ranks == {0: 2, 1: 3, 2: 1}
    assert draft.undo() is None


def test_an_incomplete_or_invalid_draft_says_what_is_wrong():
    draft = RankingDraft([4, 7, 9])
    draft.set_rank(7, 1)
    with pytest.raises(ValueError, match="4, 9 have none"):
        draft.to_ranking()
    assert draft.describe() == "7 · unranked: 4, 9"
    with pytest.raises(KeyError, match="no cluster 5"):
        draft.set_rank(5, 1)
    with pytest.raises(ValueError, match="rank must be 1..3"):
        draft.set_rank(4, 4)
    draft.set_rank(7, 1)  # the same rank again is not a change: nothing to undo for it
    assert draft.undo() == 7 and draft.undo() is None


def test_arc_points_match_the_planners_arcs():
    s = PlannerSettings()
    curvatures, points = sample_arcs(s)
    for k, pts in zip(curvatures, points):
        ours = arc_points(float(k), s.horizon_m, n=s.n_points)
        assert np.allclose(ours, pts, atol=1e-6)


def test_arcs_are_coloured_cheap_green_to_costly_red_with_discarded_grey():
    arcs = [{"curvature": -0.3, "length": 5.0, "total": 1.0}, {"curvature": 0.0, "length": 5.0, "total": 0.2},
            {"curvature": 0.3, "length": 2.0, "total": None}]
    segs, cols, chosen = arcs_segments(arcs, chosen=1)
    per_arc = len(segs) // 3
    assert segs.shape == (3 * per_arc, 2, 3) and cols.shape == segs.shape
    costly, cheap, discarded = cols[0, 0], cols[per_arc, 0], cols[2 * per_arc, 0]
    assert costly[0] > costly[1] and cheap[1] > cheap[0] and tuple(discarded) == (110, 110, 110)
    assert np.allclose(chosen[:, :, :2], segs[per_arc:2 * per_arc, :, :2])
    assert np.abs(segs[2 * per_arc:, :, :2]).max() <= 2.0 + 1e-6  # drawn only as far as it is free


def test_costmap_plane_puts_min_y_at_the_bottom_and_unseen_cells_transparent():
    cells = np.full((12, 12), 255, np.uint8)
    cells[0, :] = 0  # the row at min y (the robot's right): free
    cells[11, :] = 252  # the row at max y: costliest
    msg = {"cells": base64.b64encode(cells.tobytes()).decode(), "width": 12, "height": 12, "resolution_m": 0.5,
           "origin": {"x": 0.0, "y": -3.0, "yaw": 0.0}}
    assert np.array_equal(costmap_cells(msg), cells)
    img = costmap_image(msg, px_per_cell=2)
    assert img.shape == (24, 24, 4)
    top, bottom, middle = img[0, 0], img[-1, 0], img[12, 0]
    assert top[0] > 200 and top[1] < 30  # image top = max y = red
    assert bottom[1] > 200 and bottom[0] < 30  # image bottom = min y = green
    assert middle[3] == 0  # unseen


def test_the_ground_under_a_costmap_is_the_ground_the_robot_stands_on():
    # A 10 m x 10 m world at 10 px/m: red where x < 5 m, blue beyond; green stripe where y > 8 m.
    tex = np.zeros((100, 100, 3), np.uint8)
    tex[:, :50] = (255, 0, 0)
    tex[:, 50:] = (0, 0, 255)
    tex[80:, :] = (0, 255, 0)  # rows are y (row 0 at min y)
    msg = {"width": 12, "height": 12, "resolution_m": 0.5, "origin": {"x": 0.0, "y": -3.0, "yaw": 0.0}}
    px = 4  # 8 image px per m

    def at(img, bx, by):  # the image pixel of a base-frame point (row 0 at max y)
        return tuple(img[int((3.0 - by) * 8), int(bx * 8)])

    ahead = ground_under_costmap(msg, (3.0, 5.0, 0.0), tex, 10, px)  # facing +x from x = 3 m
    assert at(ahead, 1.0, 0.0) == (255, 0, 0) and at(ahead, 4.0, 0.0) == (0, 0, 255)
    left = ground_under_costmap(msg, (3.0, 5.0, np.pi / 2), tex, 10, px)  # facing +y: ahead is +y
    assert at(left, 1.0, 0.0) == (255, 0, 0) and at(left, 4.5, 0.0) == (0, 255, 0)
    assert at(left, 1.0, -2.5) == (0, 0, 255)  # its right is +x


def test_the_server_reports_the_planners_cost_of_each_rank_and_the_ui_shows_it():
    from alignav.server.routers.models import utility_out
    from alignav.webui.rank_tab import utility_table
    c = [float(np.exp(-u)) for u in (3.48, 2.09, 0.50)]  # PATERN-'s mean utilities per rank
    clusters = [{"id": 7, "rank": 2, "mean_cost": c[2]}, {"id": 4, "rank": 0, "mean_cost": c[0]},
                {"id": 5, "rank": 1, "mean_cost": c[1]}]
    utility = utility_out({"revision": 2, "clusters": clusters,
                           "calibration": {"best_cost": c[0], "worst_cost": c[2], "rank_costs": c}})
    assert {k["id"]: round(k["planner_cost"], 2) for k in utility["clusters"]} == {7: 1.0, 4: 0.0, 5: 0.5}
    table = utility_table(utility)
    rows = [line for line in table.splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert rows == ["| 4 | 1 | 0.00 |", "| 5 | 2 | 0.50 |", "| 7 | 3 | 1.00 |"]  # best first; middle rank 0.5
    # A utility fitted before rank_costs were stored: the two ends only (the middle rank at 0.16).
    old = utility_out({"revision": 1, "clusters": clusters, "calibration": {"best_cost": c[0], "worst_cost": c[2]}})
    assert "| 5 | 2 | 0.16 |" in utility_table(old)
    assert "| 5 | 2 | – |" in utility_table({"revision": 1, "clusters": clusters})  # a server that does not say


def test_the_ui_imports_neither_the_models_nor_the_physics():
    code = ("import sys, alignav.webui.app; "
            "print(' '.join(m for m in ('pybullet', 'torch', 'alignav.models.utility') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == ""


def test_the_drawn_chassis_is_the_simulated_huskys():
    from alignav.sim.robot import CHASSIS_SIZE_M, CHASSIS_Z_M
    from alignav.webui import draw
    assert draw.CHASSIS_SIZE_M == CHASSIS_SIZE_M and draw.CHASSIS_Z_M == CHASSIS_Z_M


def test_the_rank_board_lays_every_cluster_out_inside_the_view():
    from alignav.webui.rank_tab import CAPTION_M, CELL_M, board_camera, board_cell, board_layout
    for k in (1, 3, 8, 10, 16):
        cols, rows = board_layout(k)
        assert cols * rows >= k and cols * rows - k < cols  # no empty row
        cells = [board_cell(i, cols, rows) for i in range(k)]
        assert len({(round(x, 6), round(z, 6)) for x, z in cells}) == k
        for (x0, z0), (x1, z1) in zip(cells, cells[1:]):  # row by row, left to right, top first
            assert (z1 < z0) or (z1 == z0 and x1 > x0)
        position, target = board_camera(cols, rows)
        d = target[1] - position[1]
        half_h, half_w = d * np.tan(np.radians(75.0) / 2), d * np.tan(np.radians(75.0) / 2) * 1.22
        for x, z in cells:  # every grid and its caption within the camera's view
            assert abs(x) + CELL_M / 2 <= half_w and z - CELL_M / 2 >= target[2] - half_h
            assert z + CELL_M / 2 + CAPTION_M <= target[2] + half_h
    assert board_layout(10) == (4, 3) and board_layout(8) == (4, 2)


def _view(last: dict, started_here: bool = False, world: str | None = "marble_detour"):
    from alignav.webui.robots_tab import Ground, RobotView
    ground = Ground(world or "robot r0", world or "r0", (0.0, 0.0), (14.0, 10.0), (0.0, 0.0),
                    np.zeros((10, 14, 3), np.uint8), world)
    return RobotView("r0", ground, (255, 0, 0), started_here=started_here, last=last)


def test_the_costmap_rate_is_read_while_the_drawing_thread_appends():
    # Iterating a deque that another thread appends to raises RuntimeError; that once stopped the status thread.
    import threading
    import time
    robot = _view({})
    stop = threading.Event()

    def drawing_thread():
        while not stop.is_set():
            robot.updates.append(time.time())

    t = threading.Thread(target=drawing_thread)
    t.start()
    try:
        rates = [robot.rate_hz() for _ in range(20_000)]
    finally:
        stop.set()
        t.join()
    assert max(rates) > 0


def test_the_status_line_says_what_the_server_reports_of_a_robot():
    from alignav.webui.robots_tab import status_line
    msg = {"type": "robot", "name": "r0", "connected": True, "rate_hz": 7.9, "info": {"world": "marble_detour",
           "terrain": "cement", "battery": 0.8}, "plan": {"latency_ms": 41.0, "command": {"v": 0.5, "omega": 0.1},
           "model_version": 3}, "error": None}
    robot = _view(msg, started_here=True)
    robot.updates.extend([100.0, 100.5, 101.0])
    line = status_line(robot)
    assert line.startswith("**r0** · marble_detour · started here")
    assert "costmap updates/s** here (7.9/s at the server)" in line and "plan 41 ms" in line
    assert "model v3" in line and "on cement" in line and "battery 0.8" in line
    robot.last = msg | {"error": {"status": 409, "detail": "nothing deployed"}}
    assert status_line(robot).endswith("· waiting: nothing deployed (HTTP 409)")
    robot.last = msg | {"connected": False, "last_seen": 90.0}
    assert status_line(robot, now=100.0).endswith("· disconnected (last seen 10 s ago)")
    assert status_line(robot, exit_code=2).endswith("its process exited (2); the UI's log says why")
    real = _view({"type": "robot", "connected": True, "info": {}, "plan": None}, world=None)
    assert status_line(real) == "**r0** · connected, no plan yet"  # a robot that names no world
    assert status_line(_view({}, started_here=True)) == "**r0** · marble_detour · started here · starting"


def test_a_plain_ground_puts_the_odometry_origin_at_its_centre():
    from alignav.webui.draw import plain_ground
    from alignav.webui.robots_tab import Ground
    tex = plain_ground((16.0, 16.0), 4)
    assert tex.shape == (64, 64, 3)
    g = Ground("robot ext", "ext", (20.0, 0.0), (16.0, 16.0), (28.0, 8.0), tex)
    assert g.contains(21.0, 15.0) and not g.contains(19.0, 5.0)
    assert g.local(30.0, 7.0) == (2.0, -1.0)  # a click 2 m east and 1 m south of the origin
    assert g.texture_pose((2.0, -1.0, 0.3)) == (10.0, 7.0, 0.3)


def test_a_started_robot_is_an_alignav_sim_drive_process_with_the_protocols_arguments():
    from alignav.webui.sim_robots import SimRobots
    cmd = SimRobots("http://127.0.0.1:8000", "robot-token", renderer="tiny", physics_hz=200.0).command("grass_bush", "r1", 1)
    assert cmd == [sys.executable, "-m", "alignav", "sim", "drive", "--server", "http://127.0.0.1:8000", "--token",
                   "robot-token", "--world", "grass_bush", "--name", "r1", "--seed", "1", "--physics-hz", "200",
                   "--renderer", "tiny", "--stop-with-parent"]


def test_the_watch_hands_on_each_robots_newest_state_and_reconnects():
    # A stand-in for /v1/robots/watch: a burst of updates for two robots, then it drops the connection.
    import json
    import threading

    from websockets.sync.server import serve

    from alignav.webui.watch import RobotWatch

    connections = []

    def handler(ws):
        connections.append(ws)
        for i in range(200):
            ws.send(json.dumps({"type": "robot", "name": f"r{i % 2}", "i": i}))
        ws.send(json.dumps({"type": "gone", "name": "r0"}))
        ws.close()

    got, states, done = [], [], threading.Event()

    def on_message(msg):
        got.append(msg)
        if msg.get("type") == "gone" and len(connections) >= 2:
            done.set()

    with serve(handler, "127.0.0.1", 0) as server:
        threading.Thread(target=server.serve_forever, daemon=True).start()
        port = server.socket.getsockname()[1]
        watch = RobotWatch(f"ws://127.0.0.1:{port}/v1/robots/watch", on_message, states.append, retry_s=0.1).start()
        try:
            assert done.wait(20)
        finally:
            watch.stop()
            server.shutdown()
    assert len(got) <= 2 * 203  # never more than what came; usually far fewer (each robot's newest only)
    last_r1 = [m for m in got if m["name"] == "r1"]
    assert last_r1 and all(m["i"] % 2 == 1 for m in last_r1)
    assert max(m["i"] for m in last_r1) == 199  # the newest state always gets through
    assert any("watching" in s for s in states) and any("reconnecting" in s for s in states)


def test_the_people_a_plan_went_round_are_drawn_and_those_gone_are_hidden():
    import viser

    from alignav.bench.live import free_port
    from alignav.webui.draw import draw_people
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        bodies: list = []
        draw_people(server, "/robots/r0/people", [[1.0, 2.0, 0.5, 0.0], [3.0, -1.0, 0.0, 0.0]], bodies)
        assert len(bodies) == 2 and all(b.visible for b in bodies)
        assert tuple(bodies[1].position) == pytest.approx((3.0, -1.0, 0.85))  # upright, standing on the ground
        draw_people(server, "/robots/r0/people", [[5.0, 6.0, 0.0, 0.0]], bodies)
        assert len(bodies) == 2 and bodies[0].visible and not bodies[1].visible  # kept for the next, hidden
        assert tuple(bodies[0].position) == pytest.approx((5.0, 6.0, 0.85))
        draw_people(server, "/demonstrate/people", [[1.0, 1.0]], (kept := []), offset=(-40.0, 0.0))
        assert tuple(kept[0].position) == pytest.approx((-39.0, 1.0, 0.85))  # a tab's ground offset
    finally:
        server.stop()


def test_the_social_plan_is_drawn_in_its_branchs_colour_with_a_label_of_the_gates_choice():
    import viser

    from alignav.bench.live import free_port
    from alignav.webui.draw import SOCIAL_BRANCH_RGB, SOCIAL_CLASSICAL_RGB, draw_social_plan
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    learned = {"branch": "learned", "p_compliant": 0.21, "threshold": 0.47, "vetoed": False,
               "plan": [[0.0, 0.0], [1.0, 0.5], [2.0, 1.0]], "classical_plan": [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]}
    try:
        nodes = draw_social_plan(server, "/robots/r0/social", learned)
        assert nodes["label"].text == "social: learned (p_compliant 0.21, threshold 0.47)"
        assert nodes["plan"].points.shape == (2, 2, 3) and (nodes["plan"].colors == SOCIAL_BRANCH_RGB["learned"]).all()
        np.testing.assert_allclose(nodes["plan"].points[1, 1, :2], [2.0, 1.0])
        assert (nodes["classical"].colors == SOCIAL_CLASSICAL_RGB).all()  # C's own plan beside the one followed
        vetoed = learned | {"branch": "classical", "p_compliant": 0.3, "vetoed": True, "plan": learned["classical_plan"]}
        nodes = draw_social_plan(server, "/robots/r0/social", vetoed)
        assert (nodes["plan"].colors == SOCIAL_BRANCH_RGB["classical"]).all() and "classical" not in nodes
        assert nodes["label"].text.endswith(", learned path vetoed")
        nodes = draw_social_plan(server, "/robots/r0/social", {"error": {"status": 409, "detail": "no social planner "
                                                                                                  "is deployed yet"}})
        assert set(nodes) == {"label"} and nodes["label"].text == "social planner: no social planner is deployed yet"
    finally:
        server.stop()
