"""The Teach tab: VOILA. Show the robot a route with one video, and watch it learn to drive it.

Upload a person's video of the route (or a bag with a camera topic), or have the simulator film one (a walker
with a phone, or the robot's own camera) in a built-in world; see its frames as a strip; train a policy on it
in a world (a job on the server) and watch the reward curve while it trains; deploy it (or roll back); and
watch VOILA's simulated robot drive with the deployed policy: an ``alignav sim drive-policy`` process that asks
the server for every command (``POST /v1/act``), as a real robot would, its path drawn beside the
demonstration's true path (known for simulated demonstrations only) on the world's ground in the 3-D view.
"""

from __future__ import annotations

import json
import logging
import subprocess
import sys
import threading
import time
from collections.abc import Callable

import cv2
import numpy as np
import viser

from alignav.sim.worlds import builtin_worlds, load_world

from . import draw
from .api import ApiClient, ApiError

log = logging.getLogger(__name__)

TEACH_ORIGIN = (0.0, -40.0)  # the taught world's min corner in the scene: apart from the Robots tab's grounds (y >= 0)
DEMO_RGB = (240, 150, 30)
ROLLOUT_RGB = (40, 110, 240)
WALL_RGB = (150, 150, 160)
ROBOT_NAME = "ui-voila"
CAMERAS = {"320x240 (VOILA's)": [320, 240], "160x120 (fast, for trying it out)": [160, 120]}


def route_worlds() -> list[str]:
    """Built-in worlds with a route to demonstrate, the taught worlds first."""
    names = [n for n in builtin_worlds() if load_world(n).route]
    first = [n for n in ("hallway_patrol", "road_track_01", "road_track_02") if n in names]
    return first + [n for n in names if n not in first]


class TeachTab:
    def __init__(self, server: viser.ViserServer, api: ApiClient, robot_token: str):
        self.server, self.api, self.robot_token = server, api, robot_token
        self._lock = threading.Lock()
        self._drive: subprocess.Popen | None = None
        self._drawn_world: str | None = None
        self._world_nodes: list = []  # the drawn world's scene nodes, removed when another world is drawn
        self._training: str | None = None  # the policy being trained, whose curve the plot follows
        self.worlds = route_worlds()
        self.draw_controls()
        self.reload()

    # ------------------------------------------------------------------ the panel
    def draw_controls(self) -> None:
        gui = self.server.gui
        with gui.add_folder("Demonstration"):
            self.demo_menu = gui.add_dropdown("Demonstration", ["(none)"], hint="uploaded or filmed, newest first")
            self.demo_menu.on_update(lambda _: self.show_demonstration())
            self.upload_button = gui.add_upload_button("Upload a video", icon=viser.Icon.UPLOAD, mime_type="video/*,.bag,.mcap",
                                                       hint="MP4, MOV, AVI or MKV of the route (or a bag with a camera topic)")
            self.upload_button.on_upload(lambda _: self.upload())
            self.film_world = gui.add_dropdown("World", self.worlds, hint="a built-in world's route")
            self.film_agent = gui.add_dropdown("Filmed by", ["walker", "robot"],
                                               hint="walker: a person with a phone at 1.4 m; robot: its own camera at 0.3 m")
            gui.add_button("Film in the simulator", icon=viser.Icon.MOVIE).on_click(lambda _: self.film())
            self.demo_md = gui.add_markdown("No demonstration yet: upload a video of the route, or film one.")
            self.strip = gui.add_image(np.full((60, 640, 3), 235, np.uint8), label="its frames", format="jpeg")
        with gui.add_folder("Training"):
            self.train_world = gui.add_dropdown("Learn in", self.worlds, hint="the simulated world the policy learns in")
            self.method = gui.add_dropdown("State", ["voila", "voila_lidar"],
                                           hint="voila: the camera's autoencoded views; voila_lidar: the laser scan")
            self.steps = gui.add_number("Steps", 30000, min=1, max=1_000_000, step=1, hint="SAC's environment steps")
            with gui.add_folder("Advanced", expand_by_default=False):
                self.random_frames = gui.add_number("Random frames", 3000, min=1, max=100_000, step=1,
                                                    hint="random-rollout frames the autoencoder learns from")
                self.rae_epochs = gui.add_number("Autoencoder epochs", 20, min=1, max=1000, step=1)
                self.learning_starts = gui.add_number("Learning starts", 1000, min=1, max=100_000, step=1)
                self.camera = gui.add_dropdown("Camera", list(CAMERAS))
            self.train_button = gui.add_button("Train", icon=viser.Icon.PLAYER_PLAY, disabled=True)
            self.train_button.on_click(lambda _: self.train())
            self.progress = gui.add_progress_bar(0.0, visible=False, animated=True)
            self.train_md = gui.add_markdown("")
            self.curve = gui.add_uplot((np.zeros(1), np.zeros(1)), (viser.uplot.Series(label="step"),
                                       viser.uplot.Series(label="episode reward", stroke="blue", width=2)),
                                       title="Reward per episode", aspect=1.6, visible=False,
                                       scales={"x": viser.uplot.Scale(time=False, auto=True)})
        with gui.add_folder("Policy"):
            self.policy_menu = gui.add_dropdown("Policy", ["(none)"], hint="trained policies, newest first")
            self.policy_menu.on_update(lambda _: self.show_policy())
            with gui.add_folder("Deploy", expand_by_default=True):
                gui.add_button("Deploy", icon=viser.Icon.ROCKET, color="green").on_click(lambda _: self.deploy())
                gui.add_button("Roll back", icon=viser.Icon.ARROW_BACK_UP).on_click(lambda _: self.rollback())
            self.drive_steps = gui.add_number("Drive steps", 1500, min=1, max=100_000, step=1,
                                              hint="the drive's most control steps (10 a second)")
            self.drive_button = gui.add_button("Drive in the simulator", icon=viser.Icon.CAR,
                                               hint="VOILA's robot asks the server for each command (POST /v1/act)")
            self.drive_button.on_click(lambda _: self.drive(int(self.drive_steps.value)))
            self.policy_md = gui.add_markdown("")
        gui.add_button("Reload", icon=viser.Icon.REFRESH).on_click(lambda _: self.reload())

    def _say(self, handle, text: str) -> None:
        handle.content = text

    def reload(self) -> None:
        try:
            demos = sorted(self.api.demonstrations(), key=lambda d: d["created_at"], reverse=True)
            policies = sorted(self.api.policies(), key=lambda p: p["version"], reverse=True)
        except ApiError as err:
            self._say(self.demo_md, f"**Cannot list demonstrations:** {err.detail}")
            return
        self._labels = {f"{d['name']} ({d['id']})": d for d in demos}
        self.demo_menu.options = list(self._labels) or ["(none)"]
        self._policies = {f"v{p['version']} {p['method']} in {p['world']} · {p['state']} ({p['id']})": p for p in policies}
        self.policy_menu.options = list(self._policies) or ["(none)"]
        self.train_button.disabled = not demos
        self.show_demonstration()
        self.show_policy()

    def _demo(self) -> dict | None:
        return getattr(self, "_labels", {}).get(self.demo_menu.value)

    def _policy(self) -> dict | None:
        return getattr(self, "_policies", {}).get(self.policy_menu.value)

    # ------------------------------------------------------------------ demonstrations
    def show_demonstration(self) -> None:
        demo = self._demo()
        if demo is None:
            return
        where = f"filmed in {demo['world']}" if demo["world"] else "a video of your own"
        self._say(self.demo_md, f"**{demo['name']}**: {demo['frames']} frames of {demo['width']}x{demo['height']}, {where}.")
        try:
            png = self.api.png(demo["strip_url"])
        except ApiError as err:
            self._say(self.demo_md, f"**Cannot show its frames:** {err.detail}")
            return
        self.strip.image = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)[:, :, ::-1]
        if demo["world"] in self.worlds:
            self.train_world.value = demo["world"]
            self.draw_world(demo["world"])
            self.draw_demo_path(demo)

    def upload(self) -> None:
        file = self.upload_button.value
        try:
            demo = self.api.upload_demonstration(file.name, file.content)
        except ApiError as err:
            self._say(self.demo_md, f"**Not stored:** {err.detail}")
            return
        self.reload()
        self.demo_menu.value = next(k for k, d in self._labels.items() if d["id"] == demo["id"])
        self._say(self.demo_md, f"Stored **{demo['id']}**: {demo['frames']} frames.")

    def film(self) -> None:
        try:
            accepted = self.api.film_demonstration(self.film_world.value, self.film_agent.value)
        except ApiError as err:
            self._say(self.demo_md, f"**Not filmed:** {err.detail}")
            return
        self._say(self.demo_md, f"Filming the {self.film_agent.value} in {self.film_world.value} (job {accepted['job_id']}) ...")
        threading.Thread(target=self._follow_film, args=(accepted,), daemon=True).start()

    def _follow_film(self, accepted: dict) -> None:
        job = self._wait(accepted["job_id"], self.demo_md)
        if job is None:
            return
        self.reload()
        self.demo_menu.value = next(k for k, d in self._labels.items() if d["id"] == accepted["id"])
        self.show_demonstration()

    def _wait(self, job_id: str, say, progress: viser.GuiProgressBarHandle | None = None,
              every: Callable[[dict], None] | None = None) -> dict | None:
        """Follow a job to its end; the job, or None (and why said) if it did not succeed."""
        while True:
            try:
                job = self.api.job(job_id)
            except ApiError as err:
                self._say(say, f"**Lost the job:** {err.detail}")
                return None
            if progress is not None:
                progress.value = 100.0 * float(job.get("progress") or 0.0)
            if every is not None:
                every(job)
            if job["state"] in ("succeeded", "failed", "cancelled"):
                break
            time.sleep(1.0)
        if job["state"] != "succeeded":
            self._say(say, f"**Job {job['state']}:** {job.get('message')}")
            return None
        return job

    # ------------------------------------------------------------------ training
    def config(self) -> dict:
        return {"steps": int(self.steps.value), "random_frames": int(self.random_frames.value),
                "learning_starts": int(self.learning_starts.value), "rae_epochs": int(self.rae_epochs.value),
                "camera": CAMERAS[self.camera.value]}

    def train(self) -> None:
        demo = self._demo()
        if demo is None:
            return
        try:
            accepted = self.api.create_policy(demo["id"], self.train_world.value, self.method.value, self.config())
        except ApiError as err:
            self._say(self.train_md, f"**Not started:** {err.detail}")
            return
        self._training = accepted["id"]
        self._say(self.train_md, f"Training **{accepted['id']}** in {self.train_world.value} (job {accepted['job_id']}) ...")
        self.progress.visible, self.curve.visible = True, True
        threading.Thread(target=self._follow_training, args=(accepted,), daemon=True).start()

    def _follow_training(self, accepted: dict) -> None:
        def show(job: dict) -> None:
            self._say(self.train_md, f"Training **{accepted['id']}**: {job.get('message')}")
            self.draw_curve(accepted["id"])
        job = self._wait(accepted["job_id"], self.train_md, self.progress, show)
        self.progress.visible = False
        if job is None:
            return
        self.draw_curve(accepted["id"])
        policy = self.api.policy(accepted["id"])
        self._say(self.train_md, f"**{policy['id']}** trained: {policy['metrics']['env_steps']} steps, "
                                 f"{policy['metrics']['episodes']} episodes in {policy['metrics']['train_minutes']:.1f} min. "
                                 "Deploy it to drive with it.")
        self.reload()
        self.policy_menu.value = next(k for k, p in self._policies.items() if p["id"] == policy["id"])

    def draw_curve(self, policy_id: str) -> None:
        try:
            episodes = self.api.episodes(policy_id)
        except ApiError:
            return
        if episodes:
            self.curve.data = (np.array([e["step"] for e in episodes], float), np.array([e["reward"] for e in episodes], float))

    # ------------------------------------------------------------------ deploying and driving
    def show_policy(self) -> None:
        policy = self._policy()
        if policy is None:
            return
        active = self.api.active_policy()
        deployed = " **Deployed.**" if active and active["policy_id"] == policy["id"] else ""
        m = policy.get("metrics") or {}
        trained = f" {m['env_steps']} steps, {m['episodes']} episodes." if m else ""
        self._say(self.policy_md, f"**{policy['id']}** ({policy['method']}, learned in {policy['world']} from "
                                  f"{policy['demonstration_id']}): {policy['state']}.{trained}{deployed}")
        self.draw_curve(policy["id"])
        self.curve.visible = True

    def deploy(self) -> None:
        policy = self._policy()
        if policy is None:
            return
        try:
            dep = self.api.deploy_policy(policy["id"])
        except ApiError as err:
            self._say(self.policy_md, f"**Not deployed:** {err.detail}")
            return
        self.show_policy()
        self._say(self.policy_md, self.policy_md.content + f" (deployment {dep['seq']})")

    def rollback(self) -> None:
        try:
            dep = self.api.rollback_policy()
        except ApiError as err:
            self._say(self.policy_md, f"**Not rolled back:** {err.detail}")
            return
        self._say(self.policy_md, f"Rolled back: robots drive with **{dep['policy_id']}** again (deployment {dep['seq']}).")

    def drive(self, steps: int = 1500) -> None:
        active = self.api.active_policy()
        if active is None:
            self._say(self.policy_md, "**Nothing deployed:** deploy a policy first.")
            return
        policy = self.api.policy(active["policy_id"])
        world = policy["world"]
        with self._lock:
            if self._drive is not None and self._drive.poll() is None:
                self._drive.terminate()
            self._drive = subprocess.Popen(
                [sys.executable, "-m", "alignav", "sim", "drive-policy", "--server", self.api.base_url, "--token",
                 self.robot_token, "--world", world, "--robot", ROBOT_NAME, "--steps", str(steps), "--json-lines"],
                stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, text=True)
        self.draw_world(world)
        demo = next((d for d in getattr(self, "_labels", {}).values() if d["id"] == policy["demonstration_id"]), None)
        if demo is not None:
            self.draw_demo_path(demo)
        self._say(self.policy_md, f"VOILA's robot drives in {world} with **{active['policy_id']}** ...")
        threading.Thread(target=self._follow_drive, args=(self._drive,), daemon=True).start()

    def _follow_drive(self, proc: subprocess.Popen) -> None:
        path: list[list[float]] = []
        robot = self.server.scene.add_frame("/teach/robot", axes_length=0.5, axes_radius=0.04)
        last_draw = 0.0
        assert proc.stdout is not None
        for line in proc.stdout:
            msg = json.loads(line)
            if "summary" in msg:
                s = msg["summary"]
                ended = "reached the route's end" if s["reached_end"] else "collided" if s["collided"] else "stopped"
                fit = f", {s['hausdorff_m']:.2f} m Hausdorff from the route" if "hausdorff_m" in s else ""
                self._say(self.policy_md, f"The robot {ended} after {s['steps']} steps{fit}.")
                draw.draw_path(self.server, "/teach/rollout", np.array(s["path"]), TEACH_ORIGIN, ROLLOUT_RGB)
                break
            x, y, yaw = msg["pose"]
            path.append([x, y])
            robot.position = (x + TEACH_ORIGIN[0], y + TEACH_ORIGIN[1], 0.3)
            robot.wxyz = draw.yaw_wxyz(yaw)
            if time.monotonic() - last_draw > 0.3:  # a few path updates a second are enough to watch
                draw.draw_path(self.server, "/teach/rollout", np.array(path), TEACH_ORIGIN, ROLLOUT_RGB)
                last_draw = time.monotonic()
        if proc.wait() != 0:
            self._say(self.policy_md, f"**The drive stopped** (exit {proc.returncode}): the UI's log has why.")

    # ------------------------------------------------------------------ the 3-D view
    def draw_world(self, world: str) -> None:
        """The world's ground, walls and boxes at ``TEACH_ORIGIN`` (once per world)."""
        if self._drawn_world == world:
            return
        self._drawn_world = world
        spec = load_world(world)
        for node in self._world_nodes:
            node.remove()
        ox, oy = TEACH_ORIGIN
        nodes = draw.draw_world_layout(self.server, "/teach", spec, TEACH_ORIGIN, f"Teach: {world}", WALL_RGB)
        self._world_nodes = nodes
        draw.look_at(self.server, ox + spec.size_m[0] / 2, oy + spec.size_m[1] / 2, max(spec.size_m))

    def draw_demo_path(self, demo: dict) -> None:
        path = self.api.demonstration_path(demo["id"]) if demo["has_path"] else None
        if path:
            draw.draw_path(self.server, "/teach/demo_path", np.array(path)[:, 1:3], TEACH_ORIGIN, DEMO_RGB)

    def close(self) -> None:
        with self._lock:
            if self._drive is not None and self._drive.poll() is None:
                self._drive.terminate()
                try:
                    self._drive.wait(10)
                except subprocess.TimeoutExpired:
                    self._drive.kill()
