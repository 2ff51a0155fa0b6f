"""The operator UI: rank a model's terrain clusters, see what the ranking costs, deploy it, review what
PATERN inferred for new terrain, watch every robot that streams to the server drive on its live costmap, and
teach a route with one video (VOILA), and demonstrate driving among people by hand.

A viser app and a client of the alignav HTTP/WebSocket API only (``api.py``), so it runs on any machine that
can reach the server; it imports neither the models nor the simulator's physics. One tab each, in its own
module: ``rank_tab.RankTab``, ``robots_tab.RobotsTab``, ``review_tab.ReviewTab``, ``teach_tab.TeachTab``,
``demonstrate_tab.DemonstrateTab`` (teleoperation among people). ``OperatorUI`` builds them
on one viser server with the control panel docked at the right, so the 3-D view beside it is never
covered: the Rank tab's board of cluster patches and the Robots tab's grounds both live in it.
"""

from __future__ import annotations

import logging
import signal
import time
from pathlib import Path

import viser

from .api import ApiClient, ApiError
from .demonstrate_tab import DemonstrateTab
from .rank_tab import RankTab
from .review_tab import ReviewTab
from .robots_tab import RobotsTab
from .sim_robots import SimRobots
from .teach_tab import TeachTab
from .watch import RobotWatch

log = logging.getLogger(__name__)


class OperatorUI:
    def __init__(self, api: ApiClient, robot_token: str, host: str = "127.0.0.1", port: int = 8080,
                 renderer: str = "auto", physics_hz: float = 200.0, social_dir: Path = Path("runs/social-demos")):
        self.api = api
        self.server = viser.ViserServer(host=host, port=port, label="alignav")
        self.server.gui.configure_theme(control_width="large", dark_mode=False)
        self.server.gui.main_panel.dock_right()
        self.url = f"http://{host}:{port}"
        self.sim = SimRobots(api.base_url, robot_token, renderer, physics_hz)
        tabs = self.server.gui.add_tab_group()
        with tabs.add_tab("Rank", viser.Icon.LIST_NUMBERS):
            self.rank = RankTab(self.server, api)
        with tabs.add_tab("Robots", viser.Icon.ROBOT):
            self.robots = RobotsTab(self.server, api, self.sim)
        with tabs.add_tab("Review", viser.Icon.CHECKLIST):
            self.review = ReviewTab(self.server, api)
        with tabs.add_tab("Teach", viser.Icon.ROUTE):
            self.teach = TeachTab(self.server, api, robot_token or api.token)
        with tabs.add_tab("Demonstrate", viser.Icon.WALK):
            self.demonstrate = DemonstrateTab(self.server, social_dir)
        self.server.scene.add_grid("/grid", width=60, height=60, cell_size=1.0, position=(20, 20, -0.02),
                                   plane="xy")  # 1 m cells: the scale of the grounds
        self.server.scene.on_click()(self.robots.on_scene_click)
        self.watch = RobotWatch(api.watch_url(), self.robots.on_watch, self.robots.watch_state).start()

    def close(self) -> None:
        self.watch.stop()
        self.rank.close()
        self.robots.close()
        self.teach.close()
        self.demonstrate.close()
        self.server.stop()


def _interrupt(signum: int, frame) -> None:
    raise KeyboardInterrupt


def run(server_url: str, token: str, robot_token: str | None = None, host: str = "127.0.0.1", port: int = 8080,
        robots: list[str] = (), renderer: str = "auto", physics_hz: float = 200.0,
        social_dir: str | Path = "runs/social-demos") -> int:
    """``alignav ui``: serve the UI until interrupted (Ctrl-C or SIGTERM), then stop the robots it started."""
    from alignav.models.errors import AlignavError, WorldSpecError
    from alignav.sim.worlds import load_world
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
    previous = signal.signal(signal.SIGTERM, _interrupt)  # the robots' processes are stopped in ``close``
    ui = OperatorUI(api, robot_token or token, host, port, renderer, physics_hz, Path(social_dir))
    try:
        for world in robots:
            ui.robots.start_robot(world)
        log.info("alignav UI at %s (API %s)", ui.url, server_url)
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        ui.close()
        signal.signal(signal.SIGTERM, previous)
    return 0
