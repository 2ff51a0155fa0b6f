"""The operator UI in a real browser: Debian's chromium (headless, software WebGL) driven by Playwright,
against a real ``alignav serve`` and a real ``alignav ui`` process, with robots that stream to the server:
one the page starts (an ``alignav sim drive`` process) and one it knows nothing of (a plain WebSocket
client). What the page does is checked over the API and in the frames its viser WebSocket receives.
Screenshots are kept in ``test-output/webui/`` (``ALIGNAV_TEST_OUTPUT`` moves it). One server, UI and page
serve the whole module, in the order of its tests.
"""

from __future__ import annotations

import json
import math
import os
import threading
import time
from pathlib import Path

import pytest
from playwright.sync_api import expect

from alignav.bench.browser import SceneMessages, browser_page, dismiss_software_webgl_notice, screenshot
from alignav.bench.live import REPO, TOKENS, UI, auth
from tests.conftest import SMALL_PATERN, serve_copy

pytestmark = pytest.mark.slow

SHOTS = Path(os.environ.get("ALIGNAV_TEST_OUTPUT", REPO / "test-output")) / "webui"
EXTERNAL = "ext-1"  # the robot the UI did not start


@pytest.fixture(scope="module")
def server(tmp_path_factory, adapted_data):
    """A copy of the session's ``adapted_data``: a deployed model, and an adaptation of it (PATERN, new ground)
    that waits for the operator, which the Review tab's test takes up."""
    srv = serve_copy(adapted_data, tmp_path_factory.mktemp("ui") / "data", **SMALL_PATERN)
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def ui(server, tmp_path_factory):
    social = tmp_path_factory.mktemp("social")
    proc = UI(server, tmp_path_factory.mktemp("ui-log") / "ui.log", extra_args=("--social-dir", str(social)))
    proc.social_dir = social
    yield proc
    proc.kill()


@pytest.fixture(scope="module")
def page(server, ui):
    watch = {"/costmaps/r0": "SetPositionMessage", "/paths/r0/goal": "SetPositionMessage",
             f"/costmaps/{EXTERNAL}": "SetPositionMessage"}
    watch |= {f"/rank/c{c['id']}/grid": "ImageMessage" for c in server.pipeline["clusters"]}
    watch |= {"/teach/demo_path": "LineSegmentsMessage", "/teach/rollout": "LineSegmentsMessage",
              "/teach/ground": "ImageMessage", "/demonstrate/people/0": "SetPositionMessage",
              "/demonstrate/robot": "SetPositionMessage"}
    with browser_page() as page:
        page.scene = SceneMessages(page, watch)

        page.goto(ui.url)
        page.get_by_text("Order (best first)").wait_for(timeout=60_000)
        dismiss_software_webgl_notice(page)
        yield page


def _model(server) -> tuple[dict, str]:
    r = server.client.get(f"/v1/models/{server.pipeline['model']['id']}", headers=auth("operator"))
    return r.json(), r.headers["etag"]


def _wait_for(predicate, timeout_s: float, page, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        page.wait_for_timeout(250)  # lets Playwright dispatch the page's events meanwhile
    raise AssertionError(f"timed out waiting for {what}")


def test_the_rank_board_shows_every_clusters_patches_large_in_the_3d_view(server, page):
    clusters = server.pipeline["clusters"]
    for c in clusters:  # the panel: one line per cluster, its rank buttons under it
        page.get_by_text(f"Cluster {c['id']} · {c['size']} patches").first.wait_for(timeout=30_000)
    # The 3-D view: every cluster's grid as an image on the board (what the page's viser socket received).
    _wait_for(lambda: all(page.scene.count(f"/rank/c{c['id']}/grid") for c in clusters), 30, page, "the board's grids")
    canvas = page.locator("canvas").first.bounding_box()
    assert canvas["width"] >= 1100  # the panel is docked beside the view, not over it
    screenshot(page, SHOTS / "clusters.png")


def test_a_ranking_clicked_in_the_page_is_stored_on_the_server(server, page):
    clusters = [c["id"] for c in server.pipeline["clusters"]]
    k = len(clusters)
    # Worst first, and the two best tied: rank 1 for the last two ids, then 2, 3, ... for the rest.
    wanted = {c: max(1, k - i - 1) for i, c in enumerate(clusters)}
    page.get_by_role("button", name=str(k)).nth(0).click()  # a slip ...
    page.get_by_role("button", name="Undo").click()  # ... undone
    clicks = 0  # the ranking itself: one per cluster, then submit (8 clusters: 9 clicks, the issue allows 16)
    for i, c in enumerate(clusters):
        page.get_by_role("button", name=str(wanted[c]), exact=True).nth(i).click()
        clicks += 1
    expected = [[c for c in clusters if wanted[c] == r] for r in sorted(set(wanted.values()))]
    order = " > ".join(" = ".join(map(str, g)) for g in expected)
    page.get_by_text(order, exact=False).first.wait_for(timeout=10_000)
    page.get_by_role("button", name="Submit ranking").click()
    clicks += 1
    assert clicks == k + 1
    stored = _wait_for(lambda: _model(server)[0]["ranking"] == expected and _model(server)[0], 30, page,
                       "the ranking on the server")
    assert stored["revision"] == 2
    page.get_by_text("Utility fitted", exact=True).wait_for(timeout=120_000)  # the result table's title
    # The planner's cost per cluster comes from the server (0 for the best-ranked, 1 for the worst) and is shown.
    utility = _model(server)[0]["utility"]
    costs = {c["id"]: c["planner_cost"] for c in utility["clusters"]}
    assert max(costs[c] for c in expected[0]) < min(costs[c] for c in expected[-1]) == 1.0, costs
    for c, cost in costs.items():
        assert page.get_by_role("cell", name=f"{cost:.2f}", exact=True).count() >= 1, (c, cost)
    page.get_by_text("Costmaps of sample frames").wait_for(timeout=60_000)  # of the model's own recorded frames
    expect(page.get_by_role("button", name="Deploy this ranking")).to_be_enabled(timeout=60_000)
    screenshot(page, SHOTS / "result.png")


def test_a_stale_revision_is_shown_and_not_overwritten(server, page):
    model, etag = _model(server)
    clusters = [c["id"] for c in server.pipeline["clusters"]]
    theirs = [clusters]  # another operator: everything tied
    r = server.client.put(f"/v1/models/{model['id']}/ranking", json={"ranking": theirs},
                          headers=auth("operator") | {"If-Match": etag})
    assert r.status_code == 202
    page.get_by_text("Someone else ranked this model meanwhile").wait_for(timeout=15_000)  # before any submit
    page.get_by_role("button", name="1", exact=True).nth(0).click()
    page.get_by_role("button", name="Submit ranking").click()
    page.get_by_text("someone else ranked this model").wait_for(timeout=10_000)
    assert _model(server)[0]["ranking"] == theirs
    screenshot(page, SHOTS / "stale.png")
    page.get_by_role("button", name="Reload from server").click()
    page.get_by_text("Order (best first): " + " = ".join(map(str, clusters))).wait_for(timeout=10_000)


def test_the_live_view_receives_costmap_updates_of_a_robot_started_in_the_page(server, page):
    r = server.client.post("/v1/deployments", json={"model_id": server.pipeline["model"]["id"]},
                           headers=auth("operator"))
    assert r.status_code == 201
    page.get_by_role("tab", name="Robots").click()
    page.get_by_role("button", name="Start robot").click()  # an `alignav sim drive` process
    start = time.monotonic()
    _wait_for(lambda: page.scene.count("/costmaps/r0") >= 10, 90, page, "10 costmap updates in the page")
    # Generous: with software WebGL drawing two costmap textures a second, the page's first query of a
    # status line that is already shown took over 10 s here (2 cores), a second one under 3 s.
    page.get_by_text("costmap updates/s").first.wait_for(timeout=45_000)
    screenshot(page, SHOTS / "live.png")
    assert page.scene.count("/costmaps/r0", since=start) >= 10
    robots = server.client.get("/v1/robots", headers=auth("operator")).json()
    assert [r["info"]["world"] for r in robots if r["name"] == "r0"] == ["marble_detour"]
    # The operator sets the goal by clicking the ground (the view looks at the world's centre).
    page.get_by_role("button", name="Pick goal: click the ground").click()
    page.get_by_text("Click the ground where the robots should go").wait_for(timeout=10_000)
    box = page.locator("canvas").first.bounding_box()
    clicked = time.monotonic()
    page.mouse.click(box["x"] + box["width"] * 0.4, box["y"] + box["height"] * 0.55)
    set_to = page.get_by_text("Goal set to")
    set_to.wait_for(timeout=10_000)
    x, y = (float(v) for v in set_to.inner_text().split("(")[1].split(")")[0].split(","))
    assert 0 <= x <= 14 and 0 <= y <= 10  # inside marble_detour (14 m x 10 m)
    assert "for r0" in set_to.inner_text()
    # The robot takes it (POST /v1/robots/r0/goal): its next control messages carry the new goal, the server's
    # watch stream reports it, and the view's goal marker is redrawn there.
    _wait_for(lambda: page.scene.count("/paths/r0/goal", since=clicked) >= 1, 30, page, "the goal marker moved")
    marker = page.scene.last["/paths/r0/goal"]
    position = marker["position"]
    assert abs(position[0] - x) < 0.06 and abs(position[1] - y) < 0.06, (position, x, y)
    # Stopped from the page: the robot's process ends, and the server (so the view) says it is gone.
    page.get_by_role("button", name="Stop all robots").click()
    page.get_by_text("Stopped r0: the robots this UI started").wait_for(timeout=30_000)
    page.get_by_text("disconnected (last seen").first.wait_for(timeout=30_000)


def _external_robot(server, stop: threading.Event, plans: list) -> None:
    """A robot the UI knows nothing of: a plain WebSocket client on /v1/stream with camera frames (a recording's,
    from the server), a laser scan and its odometry pose, driving a slow circle."""
    from websockets.sync.client import connect
    rec = server.pipeline["recording"]["id"]
    frames = [server.client.get(f"/v1/recordings/{rec}/frame?at={at}", headers=auth("robot")).content for at in (0.3, 0.7)]
    assert all(f[:2] == b"\xff\xd8" for f in frames)  # JPEG
    scan = {"angle_min": -math.pi / 2, "angle_increment": math.pi / 90, "range_max": 8.0, "ranges": [8.5] * 91}
    url = f"{server.url.replace('http', 'ws', 1)}/v1/stream?robot={EXTERNAL}&costmap=true&token={TOKENS['robot']}"
    with connect(url, max_size=None, open_timeout=10) as ws:
        i = 0
        while not stop.is_set():
            t = 0.1 * i
            pose = [2.0 * math.cos(t) - 2.0, 2.0 * math.sin(t), t + math.pi / 2]
            ws.send(json.dumps({"goal_x": 3.0, "goal_y": 0.0, "stamp": i, "scan": scan, "pose": pose,
                                "info": {"kind": "plain WebSocket client"}}))
            ws.send(frames[i % 2])
            while (msg := json.loads(ws.recv(timeout=30)))["type"] not in ("plan", "error"):
                pass
            plans.append(msg)
            i += 1
            stop.wait(0.1)


def test_a_robot_the_ui_did_not_start_appears_in_the_live_view_with_its_costmap(server, page):
    stop, plans = threading.Event(), []
    robot = threading.Thread(target=_external_robot, args=(server, stop, plans), daemon=True)
    start = time.monotonic()
    robot.start()
    try:
        _wait_for(lambda: page.scene.count(f"/costmaps/{EXTERNAL}", since=start) >= 5, 60, page,
                  "5 costmap updates of the external robot in the page")
        line = page.get_by_text(f"{EXTERNAL} · ").first
        line.wait_for(timeout=30_000)
        expect(line).to_contain_text("costmap updates/s", timeout=30_000)
        expect(line).to_contain_text("kind plain WebSocket client")
        expect(line).not_to_contain_text("started here")
        screenshot(page, SHOTS / "external.png")
        # "Stop all robots" stops the robots this UI started, and no other.
        page.get_by_role("button", name="Stop all robots").click()
        page.get_by_text("This UI started no robot.").wait_for(timeout=10_000)
        stopped = time.monotonic()
        _wait_for(lambda: page.scene.count(f"/costmaps/{EXTERNAL}", since=stopped) >= 2, 30, page,
                  "the external robot's costmaps after Stop all robots")
    finally:
        stop.set()
        robot.join(30)
    assert plans and all(p["type"] == "plan" for p in plans), plans[-1:]
    page.get_by_text(f"{EXTERNAL} · disconnected").wait_for(timeout=30_000)


def test_the_review_tab_places_new_terrain_and_approves_the_adaptation(server, page):
    # The fixture's adaptation, at a threshold nothing lies within: PATERN asks the operator about every feel cluster.
    adapted = server.pipeline["adaptation"]["model_id"]
    report = server.client.get(f"/v1/models/{adapted}/adaptation", headers=auth("operator")).json()
    page.get_by_role("tab", name="Review").click()
    page.get_by_role("button", name="Reload adaptations").click()
    page.get_by_text(f"{len(report['clusters'])} need you").wait_for(timeout=30_000)
    for c in report["clusters"]:
        page.get_by_text(f"New terrain {c['id']} · {c['size']} patches").wait_for(timeout=10_000)
    assert page.get_by_text("nothing known feels like it").count() >= len(report["clusters"])
    expect(page.get_by_role("button", name="Approve and deploy")).to_be_disabled()
    for i in range(len(report["clusters"])):  # one click each: below every known terrain
        page.get_by_role("button", name="below all").nth(i).click()
    page.get_by_text("below every known terrain, your change").first.wait_for(timeout=10_000)
    page.get_by_role("button", name="Submit changes").click()
    page.get_by_text("Your ranking is fitted").wait_for(timeout=120_000)
    expected = [list(g) for g in report["base_ranking"]] + [sorted(c["id"] for c in report["clusters"])]
    assert server.client.get(f"/v1/models/{adapted}", headers=auth("operator")).json()["ranking"] == expected
    active = server.client.get("/v1/deployments/active", headers=auth("operator")).json()
    assert active["model_id"] != adapted  # placed, not yet approved
    page.get_by_role("button", name="Approve and deploy").click()
    page.get_by_text("Approved:").wait_for(timeout=30_000)
    screenshot(page, SHOTS / "review.png")
    active = server.client.get("/v1/deployments/active", headers=auth("operator")).json()
    assert active["model_id"] == adapted


def test_the_ui_refuses_a_wrong_token_and_an_unknown_world_with_one_line(server):
    from tests.conftest import run_cli
    r = run_cli("ui", "--server", server.url, "--token", "not-a-token-0000", "--port", "0")
    assert r.returncode == 2 and "a valid 'Authorization: Bearer TOKEN' is required" in r.stderr
    assert "is --token one of the server's tokens?" in r.stderr
    r = run_cli("ui", "--server", server.url, "--token", TOKENS["operator"], "--robot", "atlantis")
    assert r.returncode == 2 and "--robot: no world 'atlantis'" in r.stderr


def test_the_teach_tab_films_uploads_trains_deploys_and_drives_a_voila_policy(server, page, tmp_path):
    """VOILA from the page: a walker filmed in the simulator, a video uploaded, a policy trained (tiny settings),
    its reward curve, deployed, and VOILA's simulated robot driving with it by POST /v1/act."""
    from alignav.store.demos import read_demo_frames, write_demo_video
    page.get_by_role("tab", name="Teach").click()
    page.get_by_role("button", name="Film in the simulator").wait_for(timeout=30_000)
    page.get_by_role("combobox", name="World").first.click()
    page.get_by_role("option", name="grass_bush", exact=True).click()
    page.get_by_role("button", name="Film in the simulator").click()
    page.get_by_text("frames of 320x240, filmed in grass_bush").wait_for(timeout=180_000)
    demos = server.client.get("/v1/demonstrations", headers=auth("operator")).json()
    assert len(demos) == 1 and demos[0]["world"] == "grass_bush" and demos[0]["has_path"]
    _wait_for(lambda: page.scene.count("/teach/demo_path") and page.scene.count("/teach/ground"), 30, page,
              "the demonstration's path on the world's ground")

    # A video of one's own (here: the filmed one backwards), through the upload button.
    video = next((server.data_dir / "artifacts" / "demonstrations" / demos[0]["id"]).glob("demo.*"))
    backwards = write_demo_video(tmp_path / "backwards.mp4", read_demo_frames(video)[::-1])
    with page.expect_file_chooser() as chooser:
        page.get_by_role("button", name="Upload a video").click()
    chooser.value.set_files(str(backwards))
    page.get_by_text("Stored demo_").wait_for(timeout=60_000)
    uploaded = [d for d in server.client.get("/v1/demonstrations", headers=auth("operator")).json() if d["id"] != demos[0]["id"]]
    assert len(uploaded) == 1 and uploaded[0]["world"] is None and uploaded[0]["frames"] == demos[0]["frames"]
    screenshot(page, SHOTS / "teach-demonstration.png")

    # Train on the filmed one, with settings small enough for a test.
    page.get_by_role("combobox", name="Demonstration").first.click()
    page.get_by_role("option", name=f"({demos[0]['id']})", exact=False).click()
    page.get_by_text("Advanced", exact=True).first.click()  # the folder opens
    for label, value in (("Steps", "60"), ("Random frames", "40"), ("Autoencoder epochs", "1"), ("Learning starts", "20"),
                         ("Drive steps", "30")):
        field = page.get_by_label(label, exact=True).first
        field.fill(value)
        field.press("Enter")
    page.get_by_role("combobox", name="Camera").first.click()
    page.get_by_role("option", name="160x120 (fast, for trying it out)").click()
    page.get_by_role("button", name="Train").click()
    page.get_by_text("trained: 60 steps").wait_for(timeout=300_000)
    policies = server.client.get("/v1/policies", headers=auth("operator")).json()
    assert len(policies) == 1 and policies[0]["config"]["steps"] == 60 and policies[0]["config"]["camera"] == [160, 120]
    assert policies[0]["demonstration_id"] == demos[0]["id"] and policies[0]["world"] == "grass_bush"

    page.get_by_role("button", name="Deploy", exact=True).click()
    _wait_for(lambda: server.client.get("/v1/policy-deployments/active", headers=auth("operator")).status_code == 200,
              30, page, "the policy deployed")
    assert server.client.get("/v1/policy-deployments/active", headers=auth("operator")).json()["policy_id"] == policies[0]["id"]
    page.get_by_role("button", name="Drive in the simulator").click()
    page.get_by_text("Hausdorff from the route").wait_for(timeout=300_000)
    assert page.scene.count("/teach/rollout") >= 1
    screenshot(page, SHOTS / "teach-drive.png")


def test_a_run_driven_by_hand_among_people_is_a_bag_the_importer_reads(ui, page):
    """The Demonstrate tab: a scenario started, the robot steered with the speed slider past the person coming
    the other way, a tag ticked, stopped and saved; the bag has SCAND's topics and becomes a demonstration."""
    from alignav.store.social_demos import from_bag, load_demos
    page.get_by_role("tab", name="Demonstrate").click()
    page.get_by_role("combobox", name="Scenario").first.click()
    page.get_by_role("option", name="social_frontal", exact=True).click()
    page.get_by_role("button", name="Start driving").click()
    page.get_by_text("Driving in").wait_for(timeout=60_000)
    _wait_for(lambda: page.scene.count("/demonstrate/people/0") and page.scene.count("/demonstrate/robot"), 60, page,
              "the robot and the person walking in the 3-D view")
    row = page.locator("div.mantine-Flex-root").filter(has=page.get_by_text("Speed", exact=True)).last
    speed = row.locator("input[inputmode=decimal]")  # the number beside the slider
    speed.fill("1")
    speed.press("Enter")
    page.get_by_text("Tags", exact=True).first.click()  # the folder opens
    page.get_by_text("against traffic", exact=True).first.click()
    moved = page.scene.count("/demonstrate/robot")
    _wait_for(lambda: page.scene.count("/demonstrate/robot") > moved + 35, 60, page, "7 s of driving")
    screenshot(page, SHOTS / "demonstrate.png")
    page.get_by_role("button", name="Stop and save").click()
    page.get_by_text("Demonstration teleop-social_frontal").wait_for(timeout=120_000)
    bag = next(ui.social_dir.glob("teleop-social_frontal-*.bag"))
    demos, info = from_bag(bag, goal_beyond_m=5.0)
    assert info["sensor_topic"] == "/scan" and info["odometry_topic"] == "/odom" and info["joystick_messages"] > 100
    assert info["tags"] == ["against_traffic"] and len(demos) >= 2
    assert demos.velocity[:, 0].max() > 0.9  # it stood until the slider moved, then drove at its 1 m/s
    saved, meta = load_demos(bag.with_suffix(".npz"))
    assert len(saved) == len(demos) and meta["tags"] == ["against_traffic"]
