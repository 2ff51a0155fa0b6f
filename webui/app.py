"""The operator UI: rank a model's terrain clusters, see what the ranking costs, deploy it, and watch
simulated robots drive on live costmaps. A viser app and a client of the alignav HTTP/WebSocket API
only, so it runs on any machine that can reach the server.

Tabs:
- Rank: pick a model; every cluster shows its grid of sample patches, its size and a row of rank buttons
  (one click sets a cluster's rank; the same rank twice is a tie). The current order is always shown;
  Undo reverts the last click; Submit sends the ranking with the revision it was based on, so a ranking
  someone else stored meanwhile is reported (412) and never overwritten. Then the utility job's
  progress, the cost per cluster, costmaps of sample frames under the new ranking, and Deploy.
- Robots: start simulated robots in a chosen world; each streams camera frames and scans to
  ``/v1/stream`` like a real robot. The view shows the textured ground, each robot, its path, its live
  costmap under it, the candidate arcs coloured by cost with the chosen one in blue, and the goal
  (set by clicking the ground, or typed).
- Review: what PATERN inferred for new terrain. Per adaptation (a model adapted to recordings of new
  ground), each new terrain's sample patches beside the known cluster it feels like, the distance and
  the preference it inherited, or that it needs the operator. Approve and deploy it as inferred, or put
  a terrain elsewhere in the ranking (one click), or place one PATERN could not, then submit and deploy.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import queue
import threading
import time
from collections import deque
from dataclasses import dataclass, field

import cv2
import numpy as np
import viser

from alignav.models.utility import rank_calibrated_cost, rank_costs_of
from alignav.sim.live import LiveRobotConfig, run_live_robot
from alignav.sim.worlds import builtin_worlds, load_world

from . import draw
from .api import ApiClient, ApiError, ModelSnapshot
from .ranking import RankingDraft
from .review import ReviewDraft

log = logging.getLogger(__name__)

ROBOT_COLOURS = [(250, 190, 30), (40, 200, 240), (240, 90, 60), (150, 230, 90)]
WORLD_GAP_M = 3.0
GROUND_PX_PER_M = 48  # the ground texture the view shows (the simulator's own is 128 px/m)
PREVIEW_WORLD = "collection"  # every terrain of the built-in worlds


@dataclass
class LiveRobot:
    name: str
    world: str
    offset: tuple[float, float]
    colour: tuple[int, int, int]
    process: mp.Process
    commands: object
    frame: viser.FrameHandle | None = None
    costmap_frame: viser.FrameHandle | None = None
    costmap: viser.ImageHandle | None = None
    path: list = field(default_factory=list)
    updates: deque = field(default_factory=lambda: deque(maxlen=40))  # wall times of costmap updates
    last: dict = field(default_factory=dict)
    status: viser.GuiMarkdownHandle | None = None
    goal: tuple[float, float] | None = None

    def rate_hz(self, window_s: float = 5.0) -> float:
        now = time.time()
        # A copy first: the report thread appends while this runs, and iterating a deque that changes raises.
        recent = [t for t in tuple(self.updates) if now - t <= window_s]
        return (len(recent) - 1) / (recent[-1] - recent[0]) if len(recent) >= 2 and recent[-1] > recent[0] else 0.0


class OperatorUI:
    def __init__(self, api: ApiClient, robot_token: str, host: str = "127.0.0.1", port: int = 8080,
                 renderer: str = "auto", physics_hz: float = 200.0):
        self.api = api
        self.physics_hz = physics_hz
        self.robot_token = robot_token
        self.renderer = renderer
        self.server = viser.ViserServer(host=host, port=port, label="alignav")
        self.server.gui.configure_theme(control_width="large", dark_mode=False)
        self.url = f"http://{host}:{port}"
        self._mp = mp.get_context("spawn")
        self.reports = self._mp.Queue()
        self.robots: dict[str, LiveRobot] = {}
        self.world_offsets: dict[str, tuple[float, float]] = {}
        self.world_textures: dict[str, np.ndarray] = {}
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._goal_pick = False
        self.snapshot: ModelSnapshot | None = None
        self.draft: RankingDraft | None = None
        self._cluster_gui: list = []
        self._rank_labels: dict[int, viser.GuiMarkdownHandle] = {}
        self._preview_frames: dict[str, list[bytes]] = {}
        tabs = self.server.gui.add_tab_group()
        with tabs.add_tab("Rank"):
            self.build_rank_tab()
        with tabs.add_tab("Robots"):
            self.build_robots_tab()
        with tabs.add_tab("Review"):
            self.build_review_tab()
        self.server.scene.add_grid("/grid", width=60, height=60, cell_size=1.0, position=(20, 20, -0.02),
                                   plane="xy")  # 1 m cells: the scale of the worlds
        self.server.scene.on_pointer_event("click")(self.on_scene_click)
        threading.Thread(target=self._consume_reports, daemon=True, name="robot-reports").start()
        threading.Thread(target=self._refresh_status, daemon=True, name="robot-status").start()
        threading.Thread(target=self._watch_revision, daemon=True, name="revision-watch").start()
        self.reload_models()

    # ------------------------------------------------------------------ Rank tab
    def build_rank_tab(self) -> None:
        gui = self.server.gui
        self.model_menu = gui.add_dropdown("Model", ["(none)"], hint="models with clusters, newest first")
        self.model_menu.on_update(lambda _: self.open_model(self.model_menu.value))
        gui.add_button("Reload models", icon=viser.Icon.REFRESH).on_click(lambda _: self.reload_models())
        self.order_md = gui.add_markdown("Pick a model to rank its terrain clusters.")
        self.message_md = gui.add_markdown("")
        with gui.add_folder("Ranking"):
            self.undo_button = gui.add_button("Undo", icon=viser.Icon.ARROW_BACK_UP, disabled=True)
            self.undo_button.on_click(lambda _: self.undo())
            self.submit_button = gui.add_button("Submit ranking", icon=viser.Icon.SEND, color="green", disabled=True)
            self.submit_button.on_click(lambda _: self.submit())
            gui.add_button("Reload from server", icon=viser.Icon.DOWNLOAD,
                           hint="the stored ranking and revision (after someone else ranked)"
                           ).on_click(lambda _: self.open_model(self.model_menu.value))
        self.result_folder = gui.add_folder("Result")
        with self.result_folder:
            self.progress = gui.add_progress_bar(0.0, visible=False, animated=True)
            self.result_md = gui.add_markdown("")
            self.preview_images: list = []
            self.deploy_button = gui.add_button("Deploy this ranking", icon=viser.Icon.ROCKET, disabled=True)
            self.deploy_button.on_click(lambda _: self.deploy())
        self.clusters_folder = gui.add_folder("Clusters")

    def say(self, text: str) -> None:
        self.message_md.content = text

    def reload_models(self) -> None:
        try:
            models = [m for m in self.api.models() if m.get("clusters")]
        except ApiError as err:
            self.say(f"**Cannot list models:** {err.detail}")
            return
        models.sort(key=lambda m: m["version"], reverse=True)
        options = [m["id"] for m in models] or ["(none)"]
        self.model_menu.options = options
        if self.model_menu.value not in options or self.snapshot is None:
            self.model_menu.value = options[0]
            self.open_model(options[0])

    def open_model(self, model_id: str) -> None:
        if model_id == "(none)":
            self.order_md.content = "No trained model with clusters on the server yet."
            return
        try:
            snap = self.api.snapshot(model_id)
            images = [cv2.imdecode(np.frombuffer(self.api.cluster_png(c["samples_url"]), np.uint8), cv2.IMREAD_COLOR)
                      for c in snap.clusters]
        except ApiError as err:
            self.say(f"**Cannot open {model_id}:** {err.detail}")
            return
        with self._lock:
            self.snapshot = snap
            self.draft = RankingDraft([c["id"] for c in snap.clusters], snap.model.get("ranking"))
            for handle in self._cluster_gui:
                handle.remove()
            self._cluster_gui, self._rank_labels = [], {}
            k = len(snap.clusters)
            with self.clusters_folder:
                for c, img in zip(snap.clusters, images):
                    folder = self.server.gui.add_folder(f"Cluster {c['id']} · {c['size']} patches")
                    with folder:
                        self.server.gui.add_image(img[:, :, ::-1], label=f"cluster {c['id']}", format="jpeg")
                        self._rank_labels[c["id"]] = self.server.gui.add_markdown("")
                        group = self.server.gui.add_button_group(f"Rank of {c['id']}", [str(r) for r in range(1, k + 1)],
                                                                 hint="1 = most preferred; the same rank twice is a tie")
                        group.on_click(lambda event, cid=c["id"]: self.set_rank(cid, int(event.target.value)))
                    self._cluster_gui.append(folder)
        self.say(f"Opened **{model_id}** (version {snap.model['version']}, revision {snap.etag}).")
        self.show_order()

    def _watch_revision(self, every_s: float = 3.0) -> None:
        """Say so as soon as someone else stores a ranking for the open model (before a submit is refused)."""
        warned = None
        while not self._stop.wait(every_s):
            snap = self.snapshot
            if snap is None:
                continue
            try:
                current = self.api.revision(snap.model["id"])
            except ApiError:
                continue
            if current != snap.etag and current != warned and self.snapshot is snap:
                warned = current
                self.say(f"**Someone else ranked this model meanwhile** (now {current}; you started from "
                         f"{snap.etag}). Submitting would be refused; press *Reload from server* to see theirs.")

    def set_rank(self, cluster_id: int, rank: int) -> None:
        with self._lock:
            self.draft.set_rank(cluster_id, rank)
        self.show_order()

    def undo(self) -> None:
        with self._lock:
            self.draft.undo()
        self.show_order()

    def show_order(self) -> None:
        d = self.draft
        if d is None:
            return
        self.order_md.content = (f"**Order (best first):** {d.describe()}  \n"
                                 f"_revision {self.snapshot.etag}; one click per cluster sets its rank_")
        for c, label in self._rank_labels.items():
            r = d.ranks[c]
            ties = [o for o in d.cluster_ids if o != c and r is not None and d.ranks[o] == r]
            label.content = ("unranked" if r is None else f"**rank {r}**" + (f" (tied with {', '.join(map(str, ties))})"
                                                                              if ties else ""))
        self.undo_button.disabled = not d.can_undo
        self.submit_button.disabled = bool(d.unranked())

    def submit(self) -> None:
        snap, d = self.snapshot, self.draft
        try:
            ranking = d.to_ranking()
        except ValueError as err:
            self.say(f"**Not sent:** {err}")
            return
        try:
            job_id, new_etag = self.api.put_ranking(snap.model["id"], ranking, snap.etag)
        except ApiError as err:
            if err.status == 412:
                self.say("**Not saved: someone else ranked this model since you opened it** "
                         f"(you started from {snap.etag}). Your draft is kept here; press *Reload from server* "
                         "to see the stored ranking, then rank again.")
            else:
                self.say(f"**Not saved:** {err.detail} (HTTP {err.status})")
            return
        self.snapshot = ModelSnapshot(snap.model | {"ranking": ranking}, snap.clusters, new_etag)
        self.say(f"Ranking stored as revision {new_etag}; fitting the utility (job {job_id}).")
        self.show_order()
        threading.Thread(target=self._follow_utility_job, args=(snap.model["id"], job_id), daemon=True).start()

    def _follow_utility_job(self, model_id: str, job_id: str) -> None:
        self.progress.visible, self.progress.value = True, 0.0
        self.deploy_button.disabled = True
        while True:
            try:
                job = self.api.job(job_id)
            except ApiError as err:
                self.say(f"**Lost the utility job:** {err.detail}")
                return
            self.progress.value = 100.0 * float(job.get("progress") or 0.0)
            if job["state"] in ("succeeded", "failed", "cancelled"):
                break
            time.sleep(0.3)
        self.progress.visible = False
        if job["state"] != "succeeded":
            self.say(f"**Utility job {job['state']}:** {job.get('message')}")
            return
        model = self.api.snapshot(model_id).model
        self.result_md.content = utility_table(model["utility"])
        self.say(f"Utility fitted for ranking revision {model['utility']['revision']}: check the costs and the "
                 "sample costmaps below, then deploy.")
        self.show_previews(model_id)
        self.deploy_button.disabled = False

    def show_previews(self, model_id: str, world: str = PREVIEW_WORLD) -> None:
        """Costmaps of a few sample frames of a world under the model's new ranking (not yet deployed)."""
        for handle in self.preview_images:
            handle.remove()
        self.preview_images = []
        try:
            frames = self._sample_frames(world)
            with self.result_folder, self.server.gui.add_folder("Costmaps of sample frames") as folder:
                self.preview_images.append(folder)
                for jpeg in frames:
                    costmap = self.api.preview_costmap(model_id, jpeg)
                    self.server.gui.add_image(preview_image(jpeg, costmap), format="jpeg")
        except ApiError as err:
            self.say(f"**No costmap preview:** {err.detail}")

    def _sample_frames(self, world_name: str, n: int = 4) -> list[bytes]:
        """Camera frames from a few fixed poses in a world (seeded), rendered once per UI."""
        if world_name not in self._preview_frames:
            from alignav.sim.robot import HuskyRobot
            from alignav.sim.scene import Scene
            world = load_world(world_name)
            rng = np.random.default_rng(0)
            frames = []
            with Scene(world, seed=0, renderer=self.renderer) as scene:
                for i in range(n):
                    x, y = (rng.uniform(2.0, s - 2.0) for s in world.size_m)
                    robot = HuskyRobot(scene, (x, y), float(rng.uniform(-np.pi, np.pi)), np.random.default_rng(i))
                    frames.append(cv2.imencode(".jpg", robot.render()[:, :, ::-1])[1].tobytes())
                    pybullet_remove(scene, robot)
            self._preview_frames[world_name] = frames
        return self._preview_frames[world_name]

    def deploy(self) -> None:
        try:
            dep = self.api.deploy(self.snapshot.model["id"])
        except ApiError as err:
            self.say(f"**Not deployed:** {err.detail}")
            return
        self.say(f"Deployed {dep['model_id']} with ranking revision {dep['utility_revision']} "
                 f"(deployment {dep['seq']}); robots use it from their next frame.")

    # ------------------------------------------------------------------ Review tab
    def build_review_tab(self) -> None:
        gui = self.server.gui
        self.review: ReviewDraft | None = None
        self.review_report: dict | None = None
        self._review_gui: list = []
        self._place_labels: dict[int, viser.GuiMarkdownHandle] = {}
        self.adaptation_menu = gui.add_dropdown("Adaptation", ["(none)"], hint="models adapted by PATERN, newest first")
        self.adaptation_menu.on_update(lambda _: self.open_adaptation(self.adaptation_menu.value))
        gui.add_button("Reload adaptations", icon=viser.Icon.REFRESH).on_click(lambda _: self.reload_adaptations())
        self.review_md = gui.add_markdown("No adaptation yet: POST /v1/models/{id}/adaptations with recordings of the "
                                          "new ground.")
        self.review_message = gui.add_markdown("")
        self.review_progress = gui.add_progress_bar(0.0, visible=False, animated=True)
        self.approve_button = gui.add_button("Approve and deploy", icon=viser.Icon.CHECK, color="green", disabled=True,
                                             hint="deploy the adapted model with the preferences shown")
        self.approve_button.on_click(lambda _: self.approve_adaptation())
        self.review_submit = gui.add_button("Submit changes", icon=viser.Icon.SEND, disabled=True,
                                            hint="store the ranking with your changes and refit the utility")
        self.review_submit.on_click(lambda _: self.submit_review())
        self.review_folder = gui.add_folder("New terrains")
        self.reload_adaptations()

    def reload_adaptations(self) -> None:
        try:
            models = [m for m in self.api.models() if m["method"] == "patern"]
        except ApiError as err:
            self.review_message.content = f"**Cannot list models:** {err.detail}"
            return
        models.sort(key=lambda m: m["version"], reverse=True)
        options = [m["id"] for m in models] or ["(none)"]
        self.adaptation_menu.options = options
        if self.adaptation_menu.value not in options or self.review is None:
            self.adaptation_menu.value = options[0]
            self.open_adaptation(options[0])

    def open_adaptation(self, model_id: str) -> None:
        if model_id == "(none)":
            return
        try:
            rep = self.api.adaptation(model_id)
            if rep["status"] in ("training", "failed"):
                self.review_md.content = f"**{model_id}** is {rep['status']} (job {rep['job_id']})."
                return
            snap = self.api.snapshot(model_id)
            by_id = {c["id"]: c for c in snap.clusters}
            images = {c["id"]: self._png(by_id[c["id"]]["samples_url"]) for c in rep["clusters"]}
            known = {c["nearest_known"] for c in rep["clusters"]}
            images |= {k: self._png(by_id[k]["samples_url"]) for k in known}
        except ApiError as err:
            self.review_message.content = f"**Cannot open {model_id}:** {err.detail}"
            return
        with self._lock:
            self.review_report, self.review_snapshot = rep, snap
            self.review = ReviewDraft(rep["base_ranking"], rep["clusters"])
            for handle in self._review_gui:
                handle.remove()
            self._review_gui, self._place_labels = [], {}
            with self.review_folder:
                for c in rep["clusters"]:
                    self._review_gui.append(self.draw_review_cluster(c, images, rep["threshold"]))
        self.review_md.content = (
            f"**{model_id}** (version {snap.model['version']}) adapts {rep['base_model_id']} with "
            f"{rep['adaptation_samples']} samples of new ground: {len(rep['clusters'])} feel clusters, "
            f"{len(rep['needs_operator'])} need you. Status: **{rep['status'].replace('_', ' ')}**. "
            f"Threshold {rep['threshold']:g} (feel distance).")
        self.show_review()

    def _png(self, url: str) -> np.ndarray:
        return cv2.imdecode(np.frombuffer(self.api.cluster_png(url), np.uint8), cv2.IMREAD_COLOR)[:, :, ::-1]

    def draw_review_cluster(self, c: dict, images: dict, threshold: float):
        gui = self.server.gui
        if not c["needs_operator"]:
            verdict = f"feels like known cluster {c['nearest_known']} (distance {c['distance']:.2f} ≤ {threshold:g})"
        elif c.get("ambiguous"):
            verdict = (f"feels as much like known cluster {c['nearest_known']} ({c['distance']:.2f}) as like "
                       f"cluster {c['runner_up']} ({c['runner_up_distance']:.2f}), which you ranked differently")
        else:
            verdict = f"feels like nothing known (nearest: cluster {c['nearest_known']} at {c['distance']:.2f} > {threshold:g})"
        folder = gui.add_folder(f"New terrain {c['id']} · {c['size']} patches")
        with folder:
            gui.add_markdown(f"{verdict}; looks {'new' if c['visually_novel'] else 'familiar'} "
                             f"({100 * c['visual_agreement']:.0f}% of it already looked like the terrain it feels like).")
            gui.add_image(images[c["id"]], label=f"new terrain {c['id']}", format="jpeg")
            gui.add_image(images[c["nearest_known"]], label=f"known cluster {c['nearest_known']} (feels alike)",
                          format="jpeg")
            self._place_labels[c["id"]] = gui.add_markdown("")
            options = [str(i + 1) for i in range(len(self.review.base))] + ["below all"]
            group = gui.add_button_group(f"Place of {c['id']}", options,
                                         hint="tie it with the known terrains of that rank, or below all of them")
            group.on_click(lambda event, cid=c["id"]: self.place_terrain(cid, options.index(event.target.value)))
        return folder

    def place_terrain(self, cluster_id: int, place: int) -> None:
        with self._lock:
            self.review.set_place(cluster_id, place)
        self.show_review()

    def show_review(self) -> None:
        r, rep = self.review, self.review_report
        if r is None:
            return
        for c, label in self._place_labels.items():
            label.content = r.describe_place(c)
        needs_submit = r.changed or (rep["status"] == "needs_operator")
        self.review_submit.disabled = not needs_submit or bool(r.unplaced())
        self.approve_button.disabled = needs_submit or rep["status"] != "awaiting_approval"

    def submit_review(self) -> None:
        snap = self.review_snapshot
        try:
            ranking = self.review.to_ranking()
            job_id, new_etag = self.api.put_ranking(snap.model["id"], ranking, snap.etag)
        except (ValueError, ApiError) as err:
            status = getattr(err, "status", None)
            self.review_message.content = (f"**Not saved:** {getattr(err, 'detail', err)}"
                                           + (" (someone else changed it: reload)" if status == 412 else ""))
            return
        self.review_message.content = f"Ranking stored as {new_etag}; fitting the utility (job {job_id})."
        threading.Thread(target=self._follow_review_job, args=(snap.model["id"], job_id), daemon=True).start()

    def _follow_review_job(self, model_id: str, job_id: str) -> None:
        self.review_progress.visible = True
        job = self.api.job(job_id)
        while job["state"] not in ("succeeded", "failed", "cancelled"):
            self.review_progress.value = 100.0 * float(job.get("progress") or 0.0)
            time.sleep(0.3)
            job = self.api.job(job_id)
        self.review_progress.visible = False
        if job["state"] != "succeeded":
            self.review_message.content = f"**Utility job {job['state']}:** {job.get('message')}"
            return
        self.open_adaptation(model_id)
        self.review_message.content = "Your ranking is fitted. **Approve and deploy** when it looks right."

    def approve_adaptation(self) -> None:
        model_id = self.review_snapshot.model["id"]
        try:
            dep = self.api.deploy(model_id)
        except ApiError as err:
            self.review_message.content = f"**Not deployed:** {err.detail}"
            return
        self.review_message.content = (f"Approved: {model_id} deployed with ranking revision {dep['utility_revision']} "
                                       f"(deployment {dep['seq']}).")
        self.review_report = self.api.adaptation(model_id)
        self.review_md.content = self.review_md.content.replace("awaiting approval", "deployed")
        self.show_review()

    # ------------------------------------------------------------------ Robots tab
    def build_robots_tab(self) -> None:
        gui = self.server.gui
        self.world_menu = gui.add_dropdown("World", sorted(builtin_worlds()), initial_value="marble_detour")
        gui.add_button("Start robot", icon=viser.Icon.PLAYER_PLAY).on_click(lambda _: self.start_robot(self.world_menu.value))
        gui.add_button("Stop all robots", icon=viser.Icon.PLAYER_STOP).on_click(lambda _: self.stop_robots())
        with gui.add_folder("Goal"):
            self.goal_xy = gui.add_vector2("Goal (x, y) m", (11.0, 3.75), step=0.1,
                                           hint="world frame of the chosen world")
            gui.add_button("Send goal to the world's robots").on_click(
                lambda _: self.set_goal(self.world_menu.value, tuple(self.goal_xy.value)))
            gui.add_button("Pick goal: click the ground", icon=viser.Icon.CLICK).on_click(lambda _: self.arm_goal_pick())
            self.goal_md = gui.add_markdown("Robots drive to their world's goal and back.")
        self.robots_md = gui.add_markdown("No robots yet.")
        self.robots_folder = gui.add_folder("Live")

    def world_offset(self, world_name: str) -> tuple[float, float]:
        """Each world drawn once, side by side along x; its ground is drawn the first time it is used."""
        if world_name not in self.world_offsets:
            x = sum(load_world(w).size_m[0] + WORLD_GAP_M for w in self.world_offsets)
            self.world_offsets[world_name] = (x, 0.0)
            from alignav.sim.scene import draw_ground_texture
            world = load_world(world_name)
            texture = draw_ground_texture(world, np.random.default_rng(0), px_per_m=GROUND_PX_PER_M)
            self.world_textures[world_name] = texture
            draw.draw_ground(self.server, f"/worlds/{world_name}/ground", texture, world.size_m, (x, 0.0))
            self.server.scene.add_label(f"/worlds/{world_name}/label", world_name, position=(x, -0.5, 0.1))
            if len(self.world_offsets) == 1:
                self.look_at(x + world.size_m[0] / 2, world.size_m[1] / 2, max(world.size_m))
        return self.world_offsets[world_name]

    def look_at(self, x: float, y: float, span_m: float) -> None:
        """Point every browser's camera (and new ones') at a world seen from behind its start, above."""
        position, target = (x - 0.2 * span_m, y - 1.0 * span_m, 0.8 * span_m), (x, y, 0.0)
        self.server.initial_camera.position, self.server.initial_camera.look_at = position, target
        for client in self.server.get_clients().values():
            client.camera.position, client.camera.look_at = position, target

    def start_robot(self, world_name: str) -> str:
        with self._lock:
            i = len(self.robots)
            name = f"r{i}"
            offset = self.world_offset(world_name)
            cfg = LiveRobotConfig(name=name, world=world_name, seed=i,
                                  stream_url=self.api.stream_url(token=self.robot_token), renderer=self.renderer,
                                  physics_hz=self.physics_hz)
            commands = self._mp.Queue()
            proc = self._mp.Process(target=run_live_robot, args=(cfg, self.reports, commands), daemon=True,
                                    name=f"alignav-robot-{name}")
            proc.start()
            robot = LiveRobot(name, world_name, offset, ROBOT_COLOURS[i % len(ROBOT_COLOURS)], proc, commands)
            robot.frame = draw.draw_robot(self.server, f"/robots/{name}", robot.colour)
            robot.costmap_frame = self.server.scene.add_frame(f"/costmaps/{name}", show_axes=False)
            with self.robots_folder:
                robot.status = self.server.gui.add_markdown(f"**{name}** · {world_name} · starting")
            self.robots[name] = robot
        return name

    def stop_robots(self) -> None:
        with self._lock:
            for r in self.robots.values():
                r.commands.put({"stop": True})
            for r in self.robots.values():
                r.process.join(5)
                if r.process.is_alive():
                    r.process.terminate()
                self.server.scene.remove_by_name(f"/robots/{r.name}")
                self.server.scene.remove_by_name(f"/paths/{r.name}")
                self.server.scene.remove_by_name(f"/costmaps/{r.name}")
                if r.status is not None:
                    r.status.remove()
            self.robots.clear()
        self.robots_md.content = "No robots."

    def set_goal(self, world_name: str, goal_xy: tuple[float, float]) -> None:
        self.goal_md.content = f"Goal set to ({goal_xy[0]:.1f}, {goal_xy[1]:.1f}) m in {world_name}."
        for r in self.robots.values():
            if r.world == world_name:
                r.commands.put({"goal": goal_xy})

    def arm_goal_pick(self) -> None:
        self._goal_pick = True
        self.goal_md.content = "**Click the ground where the robots should go.**"

    def on_scene_click(self, event: viser.ScenePointerEvent) -> None:
        if not self._goal_pick or event.ray_origin is None:
            return
        o, d = np.asarray(event.ray_origin), np.asarray(event.ray_direction)
        if abs(d[2]) < 1e-6:
            return
        p = o + d * (-o[2] / d[2])  # the ray meets the ground plane z = 0
        for world_name, (ox, oy) in self.world_offsets.items():
            sx, sy = load_world(world_name).size_m
            if ox <= p[0] <= ox + sx and oy <= p[1] <= oy + sy:
                goal = (float(p[0] - ox), float(p[1] - oy))
                self.goal_xy.value = goal
                self._goal_pick = False
                self.set_goal(world_name, goal)
                return

    def _consume_reports(self) -> None:
        """Robot reports -> the view. Only each robot's newest report is drawn when several are waiting."""
        while not self._stop.is_set():
            try:
                first = self.reports.get(timeout=0.5)
            except queue.Empty:
                continue
            batch = [first]
            while True:
                try:
                    batch.append(self.reports.get_nowait())
                except queue.Empty:
                    break
            newest: dict[str, dict] = {}
            for msg in batch:
                robot = self.robots.get(msg["robot"])
                if robot is None:
                    continue
                if msg["kind"] == "plan":
                    robot.path.append(msg["pose"][:2])
                    newest[msg["robot"]] = msg
                else:
                    robot.last = msg | {"costmap": None}
                    if "goal" in msg:
                        robot.goal = tuple(msg["goal"])
                        draw.draw_goal(self.server, f"/paths/{robot.name}/goal", robot.goal, robot.offset)
            for name, msg in newest.items():
                self.draw_update(self.robots[name], msg)

    def draw_update(self, robot: LiveRobot, msg: dict) -> None:
        with self.server.atomic():
            draw.place(robot.frame, msg["pose"], robot.offset)
            if msg.get("costmap"):
                # The costmap belongs to the pose its frame was taken at, so it has its own frame there.
                draw.place(robot.costmap_frame, msg["pose"], robot.offset)
                texture = self.world_textures[robot.world]
                ground = draw.ground_under_costmap(msg["costmap"], msg["pose"], texture, GROUND_PX_PER_M, 16)
                image = draw.costmap_over_ground(msg["costmap"], ground, 16)
                robot.costmap = draw.draw_costmap(self.server, f"/costmaps/{robot.name}/plane", msg["costmap"],
                                                  image, robot.costmap)
                robot.updates.append(time.time())
            draw.draw_arcs(self.server, f"/robots/{robot.name}/arcs", msg["arcs"], msg["chosen"])
            if len(robot.path) % 5 == 1:  # the path grows slowly: redrawing it every fifth update is enough
                draw.draw_path(self.server, f"/paths/{robot.name}/path", np.asarray(robot.path[-2000:]),
                               robot.offset, robot.colour)
            if tuple(msg["goal"]) != robot.goal:
                robot.goal = tuple(msg["goal"])
                draw.draw_goal(self.server, f"/paths/{robot.name}/goal", robot.goal, robot.offset)
        robot.last = msg

    def _refresh_status(self) -> None:
        while not self._stop.wait(1.0):
            for r in list(self.robots.values()):
                if not r.last or r.status is None:
                    continue
                try:
                    r.status.content = status_line(r)
                except Exception:  # one odd report must not stop every robot's status line
                    log.warning("robot %s: status not updated", r.name, exc_info=True)
            n = len(self.robots)
            if n:
                self.robots_md.content = f"{n} robot{'s' if n > 1 else ''} driving by `/v1/stream`."

    def close(self) -> None:
        self._stop.set()
        self.stop_robots()
        self.server.stop()


def status_line(r: LiveRobot) -> str:
    """Markdown: what a robot is doing, from its newest report."""
    m, head = r.last, f"**{r.name}** · {r.world}"
    rate = f"**{r.rate_hz():.1f} costmap updates/s**"
    if m["kind"] == "plan":
        return (f"{head} · {rate} · plan {m['latency_ms']:.0f} ms (round trip {m['round_trip_ms']:.0f} ms) · "
                f"v {m['command']['v']:.2f} m/s · model v{m['model_version']} · on {m['terrain']}")
    if m["kind"] == "error":
        return f"{head} · waiting: {m['detail']} (HTTP {m['status']})"
    if m["kind"] == "reached":
        return f"{head} · reached the goal · {rate}"
    return f"{head} · {m['kind']}"


def utility_table(utility: dict) -> str:
    """Markdown: each cluster's rank and the mean terrain cost the planner will use (0 best, 1 worst)."""
    rank_costs = rank_costs_of(utility["calibration"])
    rows = ["| cluster | rank | planner cost |", "|---|---|---|"]
    for c in sorted(utility["clusters"], key=lambda c: (c["rank"], c["id"])):
        cost = float(rank_calibrated_cost(-np.log(max(c["mean_cost"], 1e-300)), rank_costs))
        rows.append(f"| {c['id']} | {c['rank'] + 1} | {cost:.2f} |")
    return (f"**Utility fitted** (revision {utility['revision']}): the mean cost of each cluster's terrain, "
            "0 = the best-ranked, 1 = the worst-ranked.\n\n" + "\n".join(rows))


def pybullet_remove(scene, robot) -> None:
    from alignav.sim.scene import pybullet
    pybullet.removeBody(robot.body, physicsClientId=scene.client)


def preview_image(jpeg: bytes, costmap: dict, height_px: int = 240) -> np.ndarray:
    """A camera frame beside its costmap (bird's-eye, robot at the bottom looking up), RGB."""
    frame = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)[:, :, ::-1]
    frame = cv2.resize(frame, (int(frame.shape[1] * height_px / frame.shape[0]), height_px))
    cells = draw.costmap_cells(costmap)  # rows along y (min y first), columns along x (ahead)
    rgba = draw.cost_colour(np.rot90(cells, 1))  # ahead up, left on the left
    rgba = cv2.resize(rgba, (height_px, height_px), interpolation=cv2.INTER_NEAREST)
    alpha = rgba[:, :, 3:4] / 255.0
    bev = (rgba[:, :, :3] * alpha + 235 * (1 - alpha)).astype(np.uint8)
    return np.ascontiguousarray(np.hstack([frame, np.full((height_px, 6, 3), 255, np.uint8), bev]))


def run(server_url: str, token: str, robot_token: str | None = None, host: str = "127.0.0.1", port: int = 8080,
        robots: list[str] = (), renderer: str = "auto", physics_hz: float = 200.0) -> int:
    """``alignav ui``: serve the UI until interrupted."""
    from alignav.models.errors import AlignavError, WorldSpecError
    try:
        for world in robots:
            load_world(world)
    except WorldSpecError as err:
        raise WorldSpecError(f"--robot: {err}") from None
    api = ApiClient(server_url, token)
    try:
        api.health()
        api.models()  # the token is checked here, not at the first click
    except ApiError as err:
        raise AlignavError(f"{server_url}: {err.detail}" + (" (is --token one of the server's tokens?)"
                                                            if err.status in (401, 403) else "")) from None
    ui = OperatorUI(api, robot_token or token, host, port, renderer, physics_hz)
    for world in robots:
        ui.start_robot(world)
    log.info("alignav UI at %s (API %s)", ui.url, server_url)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        ui.close()
    return 0
