"""The Rank tab: rank a model's terrain clusters, see what the ranking costs, deploy it.

The clusters' patch grids are shown large where the operator looks: on a board standing in the 3-D view,
laid out to fill it, each captioned with its cluster id and current rank (the camera looks at the board
when a model opens; *Look at the clusters* brings it back). The side panel holds one row per cluster:
its size, its rank and a row of rank buttons. One click sets a cluster's rank (1 = most preferred; the
same rank twice is a tie). The current order is always shown; Undo reverts the last click; Submit sends
the ranking with the revision it was based on, so a ranking someone else stored meanwhile is reported
(412) and never overwritten. Then the utility job's progress, the planner's cost per cluster (as the
server reports it), costmaps of a few of the model's own training frames under the new ranking, and Deploy.
"""

from __future__ import annotations

import math
import threading
import time

import cv2
import numpy as np
import viser

from . import draw
from .api import ApiClient, ApiError, ModelSnapshot
from .ranking import RankingDraft

BOARD_X = -40.0  # the board stands here, away from the robots' grounds (x >= 0)
BOARD_Z = 0.5  # its lowest row's bottom edge above the ground
CELL_M = 2.0  # each cluster's grid is this square on the board
GAP_M = 0.3
CAPTION_M = 0.4  # room above each grid for its caption
VIEW_ASPECT = 1.22  # the 3-D view's width / height beside a docked control panel at 1600 x 1000
STANDING = (math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0)  # image plane turned up to face -y
PREVIEW_FRAMES = 4


def board_layout(k: int, aspect: float = VIEW_ASPECT) -> tuple[int, int]:
    """(columns, rows) that show ``k`` square grids largest in a view of this width / height."""
    best = (0.0, 1, k)
    for cols in range(1, k + 1):
        rows = math.ceil(k / cols)
        scale = min(aspect / (cols * (CELL_M + GAP_M)), 1.0 / (rows * (CELL_M + CAPTION_M + GAP_M)))
        if scale > best[0] + 1e-9:
            best = (scale, cols, rows)
    return best[1], best[2]


def board_cell(i: int, cols: int, rows: int) -> tuple[float, float]:
    """Centre (x, z) of grid ``i`` on the board, row by row from the top left; the board is centred on x = 0."""
    r, c = divmod(i, cols)
    x = (c - (cols - 1) / 2) * (CELL_M + GAP_M)
    z = BOARD_Z + (rows - 1 - r) * (CELL_M + CAPTION_M + GAP_M) + CELL_M / 2
    return x, z


def board_camera(cols: int, rows: int, fov_rad: float = math.radians(75.0),
                 aspect: float = VIEW_ASPECT) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Camera position and target that frame the whole board, looking at it square on."""
    w, h = cols * (CELL_M + GAP_M), rows * (CELL_M + CAPTION_M + GAP_M)
    zc = BOARD_Z + h / 2
    d = 1.04 * max(h / 2, w / (2 * aspect)) / math.tan(fov_rad / 2)
    return (BOARD_X, -d, zc), (BOARD_X, 0.0, zc)


def rank_text(draft: RankingDraft, cluster_id: int) -> str:
    """``rank 2 (tied with 5)``, or ``unranked``."""
    r = draft.ranks[cluster_id]
    if r is None:
        return "unranked"
    ties = [o for o in draft.cluster_ids if o != cluster_id and draft.ranks[o] == r]
    return f"rank {r}" + (f" (tied with {', '.join(map(str, ties))})" if ties else "")


def utility_table(utility: dict) -> str:
    """Markdown: each cluster's rank and the terrain cost the planner will use (0 best, 1 worst), as reported."""
    rows = ["| cluster | rank | planner cost |", "|---|---|---|"]
    for c in sorted(utility["clusters"], key=lambda c: (c["rank"], c["id"])):
        cost = c.get("planner_cost")
        rows.append(f"| {c['id']} | {c['rank'] + 1} | {'–' if cost is None else f'{cost:.2f}'} |")
    return (f"**Utility fitted** (revision {utility['revision']}): the mean cost of each cluster's terrain, "
            "0 = the best-ranked, 1 = the worst-ranked.\n\n" + "\n".join(rows))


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


class RankTab:
    def __init__(self, server: viser.ViserServer, api: ApiClient):
        self.server = server
        self.api = api
        self.snapshot: ModelSnapshot | None = None
        self.draft: RankingDraft | None = None
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._rows: list = []
        self._rank_labels: dict[int, viser.GuiMarkdownHandle] = {}
        self._captions: dict[int, viser.LabelHandle] = {}
        self._sizes: dict[int, int] = {}
        self._camera: tuple | None = None
        self._frames: dict[str, tuple[list[bytes], str]] = {}  # dataset id -> (JPEG frames, profile)
        self.preview_handles: list = []
        self.draw_controls()
        threading.Thread(target=self._watch_revision, daemon=True, name="revision-watch").start()
        self.reload_models()

    # ------------------------------------------------------------------ GUI
    def draw_controls(self) -> None:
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
            gui.add_button("Look at the clusters", icon=viser.Icon.EYE,
                           hint="the 3-D view shows every cluster's patches on a board").on_click(lambda _: self.look_at_board())
        self.result_folder = gui.add_folder("Result")
        with self.result_folder:
            self.progress = gui.add_progress_bar(0.0, visible=False, animated=True)
            self.result_md = gui.add_markdown("")
            self.deploy_button = gui.add_button("Deploy this ranking", icon=viser.Icon.ROCKET, disabled=True)
            self.deploy_button.on_click(lambda _: self.deploy())
        self.clusters_folder = gui.add_folder("Clusters")

    def say(self, text: str) -> None:
        self.message_md.content = text

    def draw_cluster_row(self, c: dict, k: int) -> viser.GuiMarkdownHandle:
        """A cluster's line in the panel: its size and rank, and one button per rank."""
        gui = self.server.gui
        label = gui.add_markdown("")
        group = gui.add_button_group(f"Rank of {c['id']}", [str(r) for r in range(1, k + 1)],
                                     hint="1 = most preferred; the same rank twice is a tie")
        group.on_click(lambda event, cid=c["id"]: self.set_rank(cid, int(event.target.value)))
        self._rows += [label, group]
        return label

    def draw_board(self, clusters: list[dict], images: list[np.ndarray]) -> None:
        """Every cluster's patch grid on a board in the 3-D view, captioned, and the camera in front of it."""
        self.server.scene.remove_by_name("/rank")
        cols, rows = board_layout(len(clusters))
        self.server.scene.add_frame("/rank", show_axes=False, position=(BOARD_X, 0.0, 0.0))
        self._captions = {}
        for i, (c, img) in enumerate(zip(clusters, images)):
            x, z = board_cell(i, cols, rows)
            self.server.scene.add_image(f"/rank/c{c['id']}/grid", img, CELL_M, CELL_M, format="jpeg", wxyz=STANDING,
                                        position=(x, 0.0, z), cast_shadow=False, receive_shadow=False)
            self._captions[c["id"]] = self.server.scene.add_label(
                f"/rank/c{c['id']}/caption", f"Cluster {c['id']}", position=(x - CELL_M / 2, -0.02, z + CELL_M / 2 + 0.06),
                font_size_mode="scene", font_scene_height=0.17, anchor="bottom-left")
        self._camera = board_camera(cols, rows)
        self.look_at_board()

    def look_at_board(self) -> None:
        if self._camera is None:
            return
        draw.set_camera(self.server, *self._camera)

    # ------------------------------------------------------------------ models
    def reload_models(self) -> None:
        try:
            models = [m for m in self.api.models() if m.get("clusters")]
        except ApiError as err:
            self.say(f"**Cannot list models:** {err.detail}")
            return
        # Trained models first, newest first: an adaptation (PATERN) is reviewed in the Review tab, and opens
        # here only when chosen.
        models.sort(key=lambda m: (m["method"] != "patern", m["version"]), reverse=True)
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
                      [:, :, ::-1] for c in snap.clusters]
        except ApiError as err:
            self.say(f"**Cannot open {model_id}:** {err.detail}")
            return
        with self._lock:
            self.snapshot = snap
            self.draft = RankingDraft([c["id"] for c in snap.clusters], snap.model.get("ranking"))
            for handle in self._rows:
                handle.remove()
            self._rows, self._rank_labels = [], {}
            self._sizes = {c["id"]: c["size"] for c in snap.clusters}
            with self.clusters_folder:
                for c in snap.clusters:
                    self._rank_labels[c["id"]] = self.draw_cluster_row(c, len(snap.clusters))
            self.draw_board(snap.clusters, images)
        self.say(f"Opened **{model_id}** (version {snap.model['version']}, revision {snap.etag}): its clusters' "
                 "patches are on the board in the 3-D view.")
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

    # ------------------------------------------------------------------ ranking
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
            text = rank_text(d, c)
            label.content = f"**Cluster {c}** · {self._sizes[c]} patches · " + (f"**{text}**" if d.ranks[c] else text)
            if c in self._captions:
                self._captions[c].text = f"Cluster {c} · {text}"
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
        self.draw_previews(model)
        self.deploy_button.disabled = False

    def preview_frames(self, model: dict) -> tuple[list[bytes], str]:
        """A few camera frames of the recordings the model was trained on (spread through them), and their profile."""
        ds_id = model["dataset_id"]
        if ds_id not in self._frames:
            ds = self.api.dataset(ds_id)
            recs = ds["recording_ids"]
            frames = [self.api.frame(recs[i % len(recs)], (i + 0.5) / PREVIEW_FRAMES, ds["profile"])
                      for i in range(PREVIEW_FRAMES)]
            self._frames[ds_id] = (frames, ds["profile"])
        return self._frames[ds_id]

    def draw_previews(self, model: dict) -> None:
        """Costmaps of the model's own frames under its new ranking (not yet deployed)."""
        for handle in self.preview_handles:
            handle.remove()
        self.preview_handles = []
        try:
            frames, profile = self.preview_frames(model)
            with self.result_folder, self.server.gui.add_folder("Costmaps of sample frames") as folder:
                self.preview_handles.append(folder)
                for jpeg in frames:
                    costmap = self.api.preview_costmap(model["id"], jpeg, profile)
                    self.server.gui.add_image(preview_image(jpeg, costmap), format="jpeg")
        except ApiError as err:
            self.say(f"**No costmap preview:** {err.detail}")

    def deploy(self) -> None:
        try:
            dep = self.api.deploy(self.snapshot.model["id"])
        except ApiError as err:
            self.say(f"**Not deployed:** {err.detail}")
            return
        self.say(f"Deployed {dep['model_id']} with ranking revision {dep['utility_revision']} "
                 f"(deployment {dep['seq']}); robots use it from their next frame.")

    def close(self) -> None:
        self._stop.set()
