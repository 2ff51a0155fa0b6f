"""The UI's pure parts: the ranking draft (clicks -> the API's ranking), and the geometry and colours the
3-D view draws (arcs, costmap planes)."""

from __future__ import annotations

import base64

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


def test_the_utility_table_shows_the_planners_cost_of_each_rank():
    from alignav.webui.app import utility_table
    c = [float(np.exp(-u)) for u in (3.48, 2.09, 0.50)]  # PATERN-'s mean utilities per rank
    clusters = [{"id": 7, "rank": 2, "mean_cost": c[2]}, {"id": 4, "rank": 0, "mean_cost": c[0]},
                {"id": 5, "rank": 1, "mean_cost": c[1]}]
    table = utility_table({"revision": 2, "clusters": clusters,
                           "calibration": {"best_cost": c[0], "worst_cost": c[2], "rank_costs": c}})
    rows = [line for line in table.splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert rows == ["| 4 | 1 | 0.00 |", "| 5 | 2 | 0.50 |", "| 7 | 3 | 1.00 |"]  # best first; middle rank 0.5
    # A utility fitted before rank_costs were stored: the two ends only (the middle rank at 0.16).
    old = utility_table({"revision": 1, "clusters": clusters, "calibration": {"best_cost": c[0], "worst_cost": c[2]}})
    assert "| 5 | 2 | 0.16 |" in old


def _live_robot(last: dict):
    from alignav.webui.app import LiveRobot
    return LiveRobot("r0", "marble_detour", (0.0, 0.0), (255, 0, 0), process=None, commands=None, last=last)


def test_the_costmap_rate_is_read_while_the_report_thread_appends():
    # Iterating a deque that another thread appends to raises RuntimeError; that once stopped the status thread.
    import threading
    import time
    robot = _live_robot({})
    stop = threading.Event()

    def report_thread():
        while not stop.is_set():
            robot.updates.append(time.time())

    t = threading.Thread(target=report_thread)
    t.start()
    try:
        rates = [robot.rate_hz() for _ in range(20_000)]
    finally:
        stop.set()
        t.join()
    assert max(rates) > 0


def test_the_status_line_names_the_rate_while_driving_and_at_the_goal():
    from alignav.webui.app import status_line
    plan = {"kind": "plan", "latency_ms": 41.0, "round_trip_ms": 60.0, "command": {"v": 0.5}, "model_version": 3,
            "terrain": "cement"}
    robot = _live_robot(plan)
    robot.updates.extend([100.0, 100.5, 101.0])
    line = status_line(robot)
    assert "costmap updates/s" in line and "plan 41 ms (round trip 60 ms)" in line and "on cement" in line
    robot.last = {"kind": "reached"}
    assert "reached the goal" in status_line(robot) and "costmap updates/s" in status_line(robot)
    robot.last = {"kind": "error", "status": 409, "detail": "nothing deployed"}
    assert status_line(robot) == "**r0** · marble_detour · waiting: nothing deployed (HTTP 409)"
