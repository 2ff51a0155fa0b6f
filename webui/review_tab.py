"""The Review tab: what PATERN inferred for new terrain.

Per adaptation (a model adapted to recordings of new ground), each new terrain's sample patches beside the
known cluster it feels like, the distance and the preference it inherited, or that it needs the operator.
Approve and deploy it as inferred, or put a terrain elsewhere in the ranking (one click), or place one
PATERN could not, then submit and deploy.
"""

from __future__ import annotations

import threading
import time

import cv2
import numpy as np
import viser

from .api import ApiClient, ApiError, ModelSnapshot
from .review import ReviewDraft


def verdict(c: dict, threshold: float) -> str:
    """What PATERN made of a new terrain's feel, in words."""
    if not c["needs_operator"]:
        return f"feels like known cluster {c['nearest_known']} (distance {c['distance']:.2f} ≤ {threshold:g})"
    if c.get("ambiguous"):
        return (f"feels as much like known cluster {c['nearest_known']} ({c['distance']:.2f}) as like "
                f"cluster {c['runner_up']} ({c['runner_up_distance']:.2f}), which you ranked differently")
    return f"feels like nothing known (nearest: cluster {c['nearest_known']} at {c['distance']:.2f} > {threshold:g})"


class ReviewTab:
    def __init__(self, server: viser.ViserServer, api: ApiClient):
        self.server = server
        self.api = api
        self.review: ReviewDraft | None = None
        self.report: dict | None = None
        self.snapshot: ModelSnapshot | None = None
        self._lock = threading.RLock()
        self._folders: list = []
        self._place_labels: dict[int, viser.GuiMarkdownHandle] = {}
        self.draw_controls()
        self.reload_adaptations()

    def draw_controls(self) -> None:
        gui = self.server.gui
        self.adaptation_menu = gui.add_dropdown("Adaptation", ["(none)"], hint="models adapted by PATERN, newest first")
        self.adaptation_menu.on_update(lambda _: self.open_adaptation(self.adaptation_menu.value))
        gui.add_button("Reload adaptations", icon=viser.Icon.REFRESH).on_click(lambda _: self.reload_adaptations())
        self.summary_md = gui.add_markdown("No adaptation yet: POST /v1/models/{id}/adaptations with recordings of the "
                                           "new ground.")
        self.message_md = gui.add_markdown("")
        self.progress = gui.add_progress_bar(0.0, visible=False, animated=True)
        self.approve_button = gui.add_button("Approve and deploy", icon=viser.Icon.CHECK, color="green", disabled=True,
                                             hint="deploy the adapted model with the preferences shown")
        self.approve_button.on_click(lambda _: self.approve())
        self.submit_button = gui.add_button("Submit changes", icon=viser.Icon.SEND, disabled=True,
                                            hint="store the ranking with your changes and refit the utility")
        self.submit_button.on_click(lambda _: self.submit())
        self.terrains_folder = gui.add_folder("New terrains")

    def reload_adaptations(self) -> None:
        try:
            models = [m for m in self.api.models() if m["method"] == "patern"]
        except ApiError as err:
            self.message_md.content = f"**Cannot list models:** {err.detail}"
            return
        models.sort(key=lambda m: m["version"], reverse=True)
        options = [m["id"] for m in models] or ["(none)"]
        self.adaptation_menu.options = options
        if self.adaptation_menu.value not in options or self.review is None:
            self.adaptation_menu.value = options[0]
            self.open_adaptation(options[0])

    def _png(self, url: str) -> np.ndarray:
        return cv2.imdecode(np.frombuffer(self.api.cluster_png(url), np.uint8), cv2.IMREAD_COLOR)[:, :, ::-1]

    def open_adaptation(self, model_id: str) -> None:
        if model_id == "(none)":
            return
        try:
            rep = self.api.adaptation(model_id)
            if rep["status"] in ("training", "failed"):
                self.summary_md.content = f"**{model_id}** is {rep['status']} (job {rep['job_id']})."
                return
            snap = self.api.snapshot(model_id)
            by_id = {c["id"]: c for c in snap.clusters}
            images = {c["id"]: self._png(by_id[c["id"]]["samples_url"]) for c in rep["clusters"]}
            known = {c["nearest_known"] for c in rep["clusters"]}
            images |= {k: self._png(by_id[k]["samples_url"]) for k in known}
        except ApiError as err:
            self.message_md.content = f"**Cannot open {model_id}:** {err.detail}"
            return
        with self._lock:
            self.report, self.snapshot = rep, snap
            self.review = ReviewDraft(rep["base_ranking"], rep["clusters"])
            for handle in self._folders:
                handle.remove()
            self._folders, self._place_labels = [], {}
            with self.terrains_folder:
                for c in rep["clusters"]:
                    self._folders.append(self.draw_terrain(c, images, rep["threshold"]))
        self.summary_md.content = (
            f"**{model_id}** (version {snap.model['version']}) adapts {rep['base_model_id']} with "
            f"{rep['adaptation_samples']} samples of new ground: {len(rep['clusters'])} feel clusters, "
            f"{len(rep['needs_operator'])} need you. Status: **{rep['status'].replace('_', ' ')}**. "
            f"Threshold {rep['threshold']:g} (feel distance).")
        self.show_review()

    def draw_terrain(self, c: dict, images: dict, threshold: float) -> viser.GuiFolderHandle:
        """A new terrain's folder: the verdict, its patches beside the known ones it feels like, its place buttons."""
        gui = self.server.gui
        folder = gui.add_folder(f"New terrain {c['id']} · {c['size']} patches")
        with folder:
            gui.add_markdown(f"{verdict(c, threshold)}; looks {'new' if c['visually_novel'] else 'familiar'} "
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
        r, rep = self.review, self.report
        if r is None:
            return
        for c, label in self._place_labels.items():
            label.content = r.describe_place(c)
        needs_submit = r.changed or (rep["status"] == "needs_operator")
        self.submit_button.disabled = not needs_submit or bool(r.unplaced())
        self.approve_button.disabled = needs_submit or rep["status"] != "awaiting_approval"

    def submit(self) -> None:
        snap = self.snapshot
        try:
            ranking = self.review.to_ranking()
            job_id, new_etag = self.api.put_ranking(snap.model["id"], ranking, snap.etag)
        except (ValueError, ApiError) as err:
            status = getattr(err, "status", None)
            self.message_md.content = (f"**Not saved:** {getattr(err, 'detail', err)}"
                                       + (" (someone else changed it: reload)" if status == 412 else ""))
            return
        self.message_md.content = f"Ranking stored as {new_etag}; fitting the utility (job {job_id})."
        threading.Thread(target=self._follow_job, args=(snap.model["id"], job_id), daemon=True).start()

    def _follow_job(self, model_id: str, job_id: str) -> None:
        self.progress.visible = True
        job = self.api.job(job_id)
        while job["state"] not in ("succeeded", "failed", "cancelled"):
            self.progress.value = 100.0 * float(job.get("progress") or 0.0)
            time.sleep(0.3)
            job = self.api.job(job_id)
        self.progress.visible = False
        if job["state"] != "succeeded":
            self.message_md.content = f"**Utility job {job['state']}:** {job.get('message')}"
            return
        self.open_adaptation(model_id)
        self.message_md.content = "Your ranking is fitted. **Approve and deploy** when it looks right."

    def approve(self) -> None:
        model_id = self.snapshot.model["id"]
        try:
            dep = self.api.deploy(model_id)
        except ApiError as err:
            self.message_md.content = f"**Not deployed:** {err.detail}"
            return
        self.message_md.content = (f"Approved: {model_id} deployed with ranking revision {dep['utility_revision']} "
                                   f"(deployment {dep['seq']}).")
        self.report = self.api.adaptation(model_id)
        self.summary_md.content = self.summary_md.content.replace("awaiting approval", "deployed")
        self.show_review()
