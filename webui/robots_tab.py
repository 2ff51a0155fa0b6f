"""The Robots tab: every robot that streams to the server, drawn where it drives, as the server reports it.

What the view shows comes from the server's watch stream (``/v1/robots/watch``), for a real robot and a
simulated one alike: each robot at its pose, its path, its live costmap under it, the candidate arcs
coloured by cost with the chosen one in blue, its goal, and a status line (costmap updates per second as
they reach this view, the server's rate, plan latency, model version, what the robot says of itself).

A robot whose ``info.world`` names a built-in world is drawn on that world's terrain (its odometry starts
at its true start pose, so its odometry frame is the world's frame); each world is drawn once, side by
side along x. Any other robot gets a plain ground of its own, its odometry origin at the centre.

*Start robot* launches a simulated robot (an ``alignav sim drive`` process) that streams like any robot;
*Stop all robots* stops the ones this UI started, and only those. A goal set by clicking the ground (or
typed) goes to the robots on that ground by ``POST /v1/robots/{name}/goal``, in each robot's odometry frame.
"""

from __future__ import annotations

import logging
import re
import threading
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np
import viser

from alignav.sim.worlds import builtin_worlds, load_world

from . import draw
from .api import ApiClient, ApiError
from .sim_robots import SimRobots

log = logging.getLogger(__name__)

ROBOT_COLOURS = [(250, 190, 30), (40, 200, 240), (240, 90, 60), (150, 230, 90)]
WORLD_GAP_M = 3.0
GROUND_PX_PER_M = 48  # the ground texture the view shows (the simulator's own is 128 px/m)
PLAIN_SIZE_M = (16.0, 16.0)  # the ground of a robot that names no world, its odometry origin at the centre
COSTMAP_PX_PER_CELL = 16


@dataclass
class Ground:
    """One ground of the view: a built-in world's terrain, or a plain square for one robot."""
    key: str  # the world's name, or "robot NAME"
    label: str
    corner: tuple[float, float]  # scene position of the ground's min-x, min-y corner
    size_m: tuple[float, float]
    origin: tuple[float, float]  # scene position of its robots' odometry origin
    texture: np.ndarray  # RGB, row 0 at min y, GROUND_PX_PER_M
    world: str | None = None

    def contains(self, x: float, y: float) -> bool:
        return (self.corner[0] <= x <= self.corner[0] + self.size_m[0]
                and self.corner[1] <= y <= self.corner[1] + self.size_m[1])

    def local(self, x: float, y: float) -> tuple[float, float]:
        """A scene point in the odometry frame of this ground's robots."""
        return x - self.origin[0], y - self.origin[1]

    def texture_pose(self, pose) -> tuple[float, float, float]:
        """An odometry pose in the texture's frame (its min corner at 0, 0)."""
        return (pose[0] + self.origin[0] - self.corner[0], pose[1] + self.origin[1] - self.corner[1], pose[2])


@dataclass
class RobotView:
    name: str
    ground: Ground
    colour: tuple[int, int, int]
    started_here: bool = False
    frame: viser.FrameHandle | None = None
    costmap_frame: viser.FrameHandle | None = None
    costmap: viser.ImageHandle | None = None
    goal_marker: viser.IcosphereHandle | None = None
    status: viser.GuiMarkdownHandle | None = None
    path: list = field(default_factory=list)
    updates: deque = field(default_factory=lambda: deque(maxlen=40))  # wall times of the costmaps drawn
    last: dict = field(default_factory=dict)  # the newest watch message
    plan_key: tuple | None = None
    goal: tuple[float, float] | None = None
    people: list = field(default_factory=list)  # the bodies drawn for the people its last plan went round
    social: bool = False  # its last plan carried the social planner's answer (drawn under /robots/NODE/social)

    @property
    def node(self) -> str:
        return node_name(self.name)

    def rate_hz(self, window_s: float = 5.0) -> float:
        now = time.time()
        # A copy first: the drawing thread appends while this runs, and iterating a deque that changes raises.
        recent = [t for t in tuple(self.updates) if now - t <= window_s]
        return (len(recent) - 1) / (recent[-1] - recent[0]) if len(recent) >= 2 and recent[-1] > recent[0] else 0.0


def node_name(robot: str) -> str:
    """A robot's name as a scene-node path component."""
    return re.sub(r"[^A-Za-z0-9_.-]", "_", robot)


def robot_world(msg: dict) -> str | None:
    """The built-in world a robot says it drives in (``info.world``), or None."""
    world = (msg.get("info") or {}).get("world")
    return world if isinstance(world, str) and world in builtin_worlds() else None


def status_line(r: RobotView, exit_code: int | None = None, now: float | None = None) -> str:
    """Markdown: what a robot is doing, from its newest watch message."""
    m = r.last
    info = dict(m.get("info") or {})
    world = info.pop("world", None) or (r.ground.world if r.started_here else None)
    terrain = info.pop("terrain", None)
    head = f"**{r.name}**" + (f" · {world}" if world else "") + (" · started here" if r.started_here else "")
    if exit_code is not None:
        return f"{head} · its process exited ({exit_code}); the UI's log says why"
    if not m:
        return f"{head} · starting"
    if not m.get("connected", True):
        ago = (now or time.time()) - float(m.get("last_seen") or 0.0)
        return f"{head} · disconnected (last seen {ago:.0f} s ago)"
    if m.get("error"):
        return f"{head} · waiting: {m['error']['detail']} (HTTP {m['error']['status']})"
    plan = m.get("plan")
    if not plan:
        return f"{head} · connected, no plan yet"
    parts = [head, f"**{r.rate_hz():.1f} costmap updates/s** here ({float(m.get('rate_hz') or 0):.1f}/s at the server)",
             f"plan {float(plan.get('latency_ms') or 0):.0f} ms"]
    if plan.get("command"):
        parts.append(f"v {plan['command']['v']:.2f} m/s")
    if plan.get("model_version") is not None:
        parts.append(f"model v{plan['model_version']}")
    if terrain:
        parts.append(f"on {terrain}")
    parts += [f"{k} {v}" for k, v in info.items()]
    return " · ".join(parts)


class RobotsTab:
    def __init__(self, server: viser.ViserServer, api: ApiClient, sim: SimRobots, world: str = "marble_detour"):
        self.server = server
        self.api = api
        self.sim = sim
        self.views: dict[str, RobotView] = {}
        self.grounds: dict[str, Ground] = {}
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._goal_pick = False
        self._watch_state = "connecting to the server's robot watch"
        self.draw_controls(world)
        threading.Thread(target=self._refresh_status, daemon=True, name="robot-status").start()

    # ------------------------------------------------------------------ GUI
    def draw_controls(self, world: str) -> None:
        gui = self.server.gui
        self.world_menu = gui.add_dropdown("World", sorted(builtin_worlds()), initial_value=world)
        gui.add_button("Start robot", icon=viser.Icon.PLAYER_PLAY,
                       hint="a simulated robot (alignav sim drive) that streams to the server like any robot"
                       ).on_click(lambda _: self.start_robot(self.world_menu.value))
        gui.add_button("Stop all robots", icon=viser.Icon.PLAYER_STOP,
                       hint="the simulated robots this UI started (and no others)").on_click(lambda _: self.stop_robots())
        gui.add_button("Look at the robots", icon=viser.Icon.EYE).on_click(lambda _: self.look_at_robots())
        self.message_md = gui.add_markdown("")
        with gui.add_folder("Goal"):
            self.goal_xy = gui.add_vector2("Goal (x, y) m", (11.0, 3.75), step=0.1,
                                           hint="in the world's frame (a simulated robot) or the robot's odometry frame")
            self.goal_target = gui.add_dropdown("Send to", ["(no robot yet)"], hint="a world's robots, or one robot")
            gui.add_button("Send goal").on_click(lambda _: self.set_goal(self.goal_target.value, tuple(self.goal_xy.value)))
            gui.add_button("Pick goal: click the ground", icon=viser.Icon.CLICK).on_click(lambda _: self.arm_goal_pick())
            self.goal_md = gui.add_markdown("Simulated robots drive to their world's goal and back.")
        self.robots_md = gui.add_markdown("No robots yet.")
        self.live_folder = gui.add_folder("Live")

    # ------------------------------------------------------------------ grounds
    def ground_for(self, world: str | None, robot: str) -> Ground:
        """A world's ground (drawn the first time it is used), or a new plain ground for ``robot``."""
        key = world if world is not None else f"robot {robot}"
        if key not in self.grounds:
            x = sum(g.size_m[0] + WORLD_GAP_M for g in self.grounds.values())
            if world is not None:
                spec = load_world(world)
                from alignav.sim.ground import draw_ground_texture
                texture = draw_ground_texture(spec, np.random.default_rng(0), px_per_m=GROUND_PX_PER_M)
                ground = Ground(key, world, (x, 0.0), spec.size_m, (x, 0.0), texture, world)
            else:
                sx, sy = PLAIN_SIZE_M
                ground = Ground(key, robot, (x, 0.0), PLAIN_SIZE_M, (x + sx / 2, sy / 2),
                                draw.plain_ground(PLAIN_SIZE_M, GROUND_PX_PER_M))
            self.draw_ground(ground)
            self.grounds[key] = ground
            self.goal_target.options = list(self.grounds)
            if self.goal_target.value not in self.grounds:
                self.goal_target.value = key
        return self.grounds[key]

    def draw_ground(self, g: Ground) -> None:
        node = f"/grounds/{node_name(g.key)}"
        draw.draw_ground(self.server, f"{node}/ground", g.texture, g.size_m, g.corner)
        self.server.scene.add_label(f"{node}/label", g.label if g.world else f"{g.label} (odometry frame)",
                                    position=(g.corner[0], g.corner[1] - 0.5, 0.1))

    def remove_ground(self, g: Ground) -> None:
        self.server.scene.remove_by_name(f"/grounds/{node_name(g.key)}")
        del self.grounds[g.key]
        self.goal_target.options = list(self.grounds) or ["(no robot yet)"]

    def look_at(self, x: float, y: float, span_m: float) -> None:
        draw.look_at(self.server, x, y, span_m)

    def look_at_robots(self) -> None:
        if not self.grounds:
            self.message_md.content = "No robot to look at yet."
            return
        g = next(iter(self.grounds.values()))
        self.look_at(g.corner[0] + g.size_m[0] / 2, g.corner[1] + g.size_m[1] / 2, max(g.size_m))

    # ------------------------------------------------------------------ robots
    def view_for(self, name: str, world: str | None, started_here: bool = False) -> RobotView:
        with self._lock:
            view = self.views.get(name)
            if view is not None and world is not None and view.ground.world is None:
                self.remove_view(name)  # it named its world after all: drawn there from now on
                view = None
            if view is None:
                colour = ROBOT_COLOURS[len(self.views) % len(ROBOT_COLOURS)]
                view = RobotView(name, self.ground_for(world, name), colour, started_here)
                view.frame = draw.draw_robot(self.server, f"/robots/{view.node}", colour)
                view.frame.visible = False  # until it reports a pose
                view.costmap_frame = self.server.scene.add_frame(f"/costmaps/{view.node}", show_axes=False)
                with self.live_folder:
                    view.status = self.server.gui.add_markdown(status_line(view))
                self.views[name] = view
            return view

    def remove_view(self, name: str) -> None:
        with self._lock:
            view = self.views.pop(name, None)
            if view is None:
                return
            for prefix in ("/robots", "/costmaps", "/paths"):
                self.server.scene.remove_by_name(f"{prefix}/{view.node}")
            if view.status is not None:
                view.status.remove()
            if view.ground.world is None:
                self.remove_ground(view.ground)

    def on_watch(self, msg: dict) -> None:
        """One robot's newest state from the server's watch stream (or that it is gone)."""
        name = msg["name"]
        if msg.get("type") == "gone":
            self.remove_view(name)
            return
        if msg.get("type") != "robot":
            return
        world = robot_world(msg)
        with self._lock:
            known = self.views.get(name)
            if known is None and msg.get("pose") is None and not msg.get("error"):
                return  # connected, but nothing to draw or say yet (its first control message names its world)
            view = self.view_for(name, world, known.started_here if known else False)
        self.draw_update(view, msg)

    def draw_update(self, view: RobotView, msg: dict) -> None:
        g, pose, plan, costmap = view.ground, msg.get("pose"), msg.get("plan"), msg.get("costmap")
        with self.server.atomic():
            if pose is not None:
                draw.place(view.frame, pose, g.origin)
                view.frame.visible = True
                view.path.append(pose[:2])
            key = (plan.get("seq"), plan.get("t")) if plan else None
            if plan and key != view.plan_key:
                view.plan_key = key
                seen_from = plan.get("pose") or pose  # the pose the frame was taken at
                if costmap and seen_from is not None:
                    # The costmap belongs to the pose its frame was taken at, so it has its own frame there.
                    draw.place(view.costmap_frame, seen_from, g.origin)
                    ground = draw.ground_under_costmap(costmap, g.texture_pose(seen_from), g.texture, GROUND_PX_PER_M,
                                                       COSTMAP_PX_PER_CELL)
                    image = draw.costmap_over_ground(costmap, ground, COSTMAP_PX_PER_CELL)
                    view.costmap = draw.draw_costmap(self.server, f"/costmaps/{view.node}/plane", costmap, image,
                                                     view.costmap)
                    view.updates.append(time.time())
                if plan.get("arcs"):
                    draw.draw_arcs(self.server, f"/robots/{view.node}/arcs", plan["arcs"], plan.get("chosen", -1))
                if plan.get("people") is not None or view.people:  # the robot's tracked people, in its base frame
                    draw.draw_people(self.server, f"/robots/{view.node}/people", plan.get("people") or [], view.people)
                if plan.get("social") is not None:  # the social planner's plan and the gate's choice, beside it
                    draw.draw_social_plan(self.server, f"/robots/{view.node}/social", plan["social"])
                    view.social = True
                elif view.social:
                    self.server.scene.remove_by_name(f"/robots/{view.node}/social")
                    view.social = False
            if pose is not None and len(view.path) % 5 == 1:  # the path grows slowly: every fifth update is enough
                draw.draw_path(self.server, f"/paths/{view.node}/path", np.asarray(view.path[-2000:]), g.origin,
                               view.colour)
            goal = msg.get("goal")
            if goal is not None and (view.goal is None or np.hypot(goal[0] - view.goal[0], goal[1] - view.goal[1]) > 0.01):
                view.goal = tuple(goal)  # (recomputed from each control message, so it jitters by 1e-15: not redrawn)
                view.goal_marker = draw.draw_goal(self.server, f"/paths/{view.node}/goal", view.goal, g.origin,
                                                  view.goal_marker)
        view.last = msg

    def free_name(self) -> str:
        """``r0``, ``r1``, ...: the first that neither the server nor this UI knows."""
        try:
            known = {r["name"] for r in self.api.robots()}
        except ApiError:
            known = set()
        known |= set(self.views) | set(self.sim.started)
        return next(f"r{i}" for i in range(len(known) + 1) if f"r{i}" not in known)

    def start_robot(self, world: str) -> str:
        with self._lock:
            name = self.free_name()
            first = world not in self.grounds
            self.sim.start(world, name, seed=int(name[1:]))
            view = self.view_for(name, world, started_here=True)
            if first:
                g = view.ground
                self.look_at(g.corner[0] + g.size_m[0] / 2, g.corner[1] + g.size_m[1] / 2, max(g.size_m))
        self.message_md.content = f"Started **{name}** in {world}; it shows up here once it streams."
        return name

    def stop_robots(self) -> None:
        with self._lock:
            stopped = self.sim.stop_all()
            for name in stopped:
                view = self.views.get(name)
                if view is not None:
                    view.started_here = False
        self.message_md.content = (f"Stopped {', '.join(stopped)}: the robots this UI started." if stopped
                                   else "This UI started no robot.")

    # ------------------------------------------------------------------ goals
    def set_goal(self, ground_key: str, goal_xy: tuple[float, float]) -> None:
        """Send ``goal_xy`` (the ground's frame) to every robot on that ground, in its odometry frame."""
        g = self.grounds.get(ground_key)
        if g is None:
            self.goal_md.content = "No robot to send a goal to yet."
            return
        names = [v.name for v in list(self.views.values()) if v.ground is g]
        failed = []
        for name in names:
            try:
                self.api.set_goal(name, float(goal_xy[0]), float(goal_xy[1]))
            except ApiError as err:
                failed.append(f"{name}: {err.detail} (HTTP {err.status})")
        self.goal_md.content = (f"Goal set to ({goal_xy[0]:.1f}, {goal_xy[1]:.1f}) m in {g.label} for "
                                f"{', '.join(names) or 'no robot'}." + (f" **Not taken:** {'; '.join(failed)}" if failed else ""))

    def arm_goal_pick(self) -> None:
        self._goal_pick = True
        self.goal_md.content = "**Click the ground where the robots should go.**"

    def on_scene_click(self, event: viser.SceneClickEvent) -> None:
        if not self._goal_pick:
            return
        o, d = np.asarray(event.ray_origin), np.asarray(event.ray_direction)
        if abs(d[2]) < 1e-6:
            return
        p = o + d * (-o[2] / d[2])  # the ray meets the ground plane z = 0
        for g in list(self.grounds.values()):
            if g.contains(p[0], p[1]):
                goal = g.local(float(p[0]), float(p[1]))
                self.goal_xy.value = goal
                self.goal_target.value = g.key
                self._goal_pick = False
                self.set_goal(g.key, goal)
                return

    # ------------------------------------------------------------------ status
    def watch_state(self, text: str) -> None:
        self._watch_state = text

    def _refresh_status(self) -> None:
        while not self._stop.wait(1.0):
            views = list(self.views.values())
            for v in views:
                started = self.sim.started.get(v.name)
                try:
                    line = status_line(v, started.exit_code if started else None)
                    if v.status is not None and v.status.content != line:
                        v.status.content = line
                except Exception:  # one odd message must not stop every robot's status line
                    log.warning("robot %s: status not updated", v.name, exc_info=True)
            connected = sum(1 for v in views if v.last.get("connected"))
            here = len(self.sim.started)
            summary = (f"{len(views)} robot{'s' if len(views) != 1 else ''}, {connected} streaming"
                       + (f" ({here} started here)" if here else "") + f" · {self._watch_state}")
            if views and self.robots_md.content != summary:
                self.robots_md.content = summary

    def close(self) -> None:
        self._stop.set()
        self.sim.stop_all()
