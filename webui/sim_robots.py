"""The simulated robots this UI started: one ``alignav sim drive`` process each, streaming to the server like
any robot. The UI keeps their handles to stop them (and only them); what it draws of them comes from the
server's watch stream, as for every other robot.
"""

from __future__ import annotations

import logging
import signal
import subprocess
import sys
from dataclasses import dataclass

log = logging.getLogger(__name__)


@dataclass
class SimRobot:
    name: str
    world: str
    process: subprocess.Popen

    @property
    def exit_code(self) -> int | None:
        return self.process.poll()


class SimRobots:
    def __init__(self, server_url: str, robot_token: str, renderer: str = "auto", physics_hz: float = 200.0):
        self.server_url = server_url
        self.robot_token = robot_token
        self.renderer = renderer
        self.physics_hz = physics_hz
        self.started: dict[str, SimRobot] = {}

    def command(self, world: str, name: str, seed: int) -> list[str]:
        """The command line of one simulated robot (``alignav sim drive``); it stops by itself if the UI is gone."""
        return [sys.executable, "-m", "alignav", "sim", "drive", "--server", self.server_url, "--token",
                self.robot_token, "--world", world, "--name", name, "--seed", str(seed), "--physics-hz",
                f"{self.physics_hz:g}", "--renderer", self.renderer, "--stop-with-parent"]

    def start(self, world: str, name: str, seed: int) -> SimRobot:
        """Launch a robot process; its output goes to the UI's own (its log says what went wrong)."""
        proc = subprocess.Popen(self.command(world, name, seed), stdin=subprocess.DEVNULL)
        robot = SimRobot(name, world, proc)
        self.started[name] = robot
        log.info("started simulated robot %s in %s (pid %d)", name, world, proc.pid)
        return robot

    def stop_all(self, timeout_s: float = 10.0) -> list[str]:
        """SIGTERM every robot this UI started, then wait for each (killing one that does not stop in time)."""
        robots, self.started = list(self.started.values()), {}
        for r in robots:
            if r.process.poll() is None:
                r.process.send_signal(signal.SIGTERM)
        for r in robots:
            try:
                r.process.wait(timeout_s)
            except subprocess.TimeoutExpired:
                log.warning("robot %s did not stop in %g s: killed", r.name, timeout_s)
                r.process.kill()
                r.process.wait()
        return [r.name for r in robots]
