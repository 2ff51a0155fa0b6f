"""The Demonstrate tab: drive the simulated robot among people by hand, recorded as a social demonstration.

Pick a scenario with people, start it, and steer with the on-screen stick (speed and turn sliders, a stop
button); tick the scene's tags (SCAND's) as they happen; stop and save. The run is an ``alignav sim teleop``
process in real time, fed the commands as JSON lines; its bag (SCAND's topics) lands in the UI's
``--social-dir``, and ``alignav social import`` turns it into the demonstration file beside it. The 3-D
view shows the world, the robot and the people as they walk.
"""

from __future__ import annotations

import json
import logging
import subprocess
import sys
import threading
import time
from pathlib import Path

import viser

from alignav.sim.worlds import builtin_worlds, load_world

from . import draw

log = logging.getLogger(__name__)

DEMONSTRATE_ORIGIN = (-40.0, 0.0)  # the scenario's min corner in the scene: apart from the other tabs' grounds
ROBOT_RGB = (240, 190, 40)
SCAND_TAGS = ("with_traffic", "against_traffic", "sidewalk", "street_crossing", "crowd", "conversational_group",
              "narrow_doorway", "overtaking", "blind_corner", "crossing_a_queue", "stairs", "vehicles")


def people_worlds() -> list[str]:
    """Built-in worlds with people (their own or a replayed crowd), the doorway first."""
    names = [n for n in builtin_worlds() if load_world(n).has_people]
    return sorted(names, key=lambda n: (n != "social_doorway", n))


class DemonstrateTab:
    def __init__(self, server: viser.ViserServer, social_dir: Path):
        self.server, self.social_dir = server, Path(social_dir)
        self._proc: subprocess.Popen | None = None
        self._lock = threading.Lock()
        self._world_nodes: list = []
        self._people: list = []
        self._bag: Path | None = None
        self.worlds = people_worlds()
        self.draw_controls()

    def draw_controls(self) -> None:
        gui = self.server.gui
        with gui.add_folder("Scenario"):
            self.world = gui.add_dropdown("Scenario", self.worlds, hint="a world with people")
            self.start_button = gui.add_button("Start driving", icon=viser.Icon.PLAYER_PLAY)
            self.start_button.on_click(lambda _: self.start())
            self.status = gui.add_markdown("Pick a scenario and start: the people walk in real time.")
        with gui.add_folder("Drive"):
            self.speed = gui.add_slider("Speed", min=-0.5, max=1.0, step=0.05, initial_value=0.0,
                                        hint="m/s; negative reverses")
            self.speed.on_update(lambda _: self.send_command())
            self.turn = gui.add_slider("Turn", min=-1.5, max=1.5, step=0.05, initial_value=0.0,
                                       hint="rad/s; positive turns left")
            self.turn.on_update(lambda _: self.send_command())
            gui.add_button("Halt", icon=viser.Icon.PLAYER_STOP, color="red").on_click(lambda _: self.halt())
        with gui.add_folder("Tags", expand_by_default=False):
            self.tags = {t: gui.add_checkbox(t.replace("_", " "), False) for t in SCAND_TAGS}
            for name, box in self.tags.items():
                box.on_update(lambda _, name=name: self.tag(name))
        self.save_button = gui.add_button("Stop and save", icon=viser.Icon.DEVICE_FLOPPY, disabled=True)
        self.save_button.on_click(lambda _: self.stop())
        self.result = gui.add_markdown("")

    def _send(self, msg: dict) -> None:
        with self._lock:
            proc = self._proc
        if proc is None or proc.poll() is not None or proc.stdin is None:
            return
        try:
            proc.stdin.write(json.dumps(msg) + "\n")
            proc.stdin.flush()
        except (BrokenPipeError, ValueError):  # it ended meanwhile: its reader thread says why
            log.warning("the teleoperated run ended before a command reached it")

    def send_command(self) -> None:
        self._send({"v": float(self.speed.value), "omega": float(self.turn.value)})

    def halt(self) -> None:
        self.speed.value, self.turn.value = 0.0, 0.0
        self.send_command()

    def tag(self, name: str) -> None:
        if self.tags[name].value:
            self._send({"tag": name})

    def start(self) -> None:
        world = self.world.value
        self.stop_process()
        self.social_dir.mkdir(parents=True, exist_ok=True)
        self._bag = self.social_dir / f"teleop-{world}-{time.strftime('%Y%m%d-%H%M%S')}.bag"
        self.speed.value, self.turn.value = 0.0, 0.0
        for box in self.tags.values():
            box.value = False
        with self._lock:
            self._proc = subprocess.Popen([sys.executable, "-m", "alignav", "sim", "teleop", "--world", world,
                                           "--out", str(self._bag)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                          text=True)
        self.draw_world(world)
        self.save_button.disabled = False
        self.status.content = f"Driving in **{world}**: steer with the sliders; **Stop and save** ends the run."
        threading.Thread(target=self._follow, args=(self._proc,), daemon=True).start()

    def stop(self) -> None:
        """End the run (its bag is written), then import it into a demonstration file beside it."""
        self._send({"stop": True})
        self.save_button.disabled = True

    def _follow(self, proc: subprocess.Popen) -> None:
        robot = draw.draw_robot(self.server, "/demonstrate/robot", ROBOT_RGB)
        assert proc.stdout is not None
        summary = None
        for line in proc.stdout:
            msg = json.loads(line)
            if "summary" in msg:
                summary = msg["summary"]
                break
            draw.place(robot, tuple(msg["pose"]), DEMONSTRATE_ORIGIN)
            self.draw_people(msg["people"])
        if proc.wait() != 0 or summary is None:
            self.status.content = f"**The run stopped** (exit {proc.returncode}): the UI's log has why."
            return
        self.status.content = (f"Saved **{Path(summary['bag']).name}**: {summary['sim_seconds']:.0f} s, "
                               f"{summary['distance_m']:.1f} m driven, tags {', '.join(summary['tags']) or 'none'}.")
        self._import(Path(summary["bag"]))

    def _import(self, bag: Path) -> None:
        out = bag.with_suffix(".npz")
        r = subprocess.run([sys.executable, "-m", "alignav", "social", "import", str(bag), "--out", str(out),
                            "--goal-beyond", "5"], capture_output=True, text=True, timeout=300)
        if r.returncode != 0:
            self.result.content = f"**Not imported:** {r.stderr.strip().splitlines()[-1] if r.stderr.strip() else r.returncode}"
            return
        self.result.content = f"Demonstration **{out.name}**: {r.stdout.strip().splitlines()[0].split(': ', 1)[1]}"

    # ------------------------------------------------------------------ the 3-D view
    def draw_world(self, world: str) -> None:
        for node in self._world_nodes:
            node.remove()
        spec = load_world(world)
        self._world_nodes = draw.draw_world_layout(self.server, "/demonstrate", spec, DEMONSTRATE_ORIGIN,
                                                   f"Demonstrate: {world}")
        ox, oy = DEMONSTRATE_ORIGIN
        draw.look_at(self.server, ox + spec.size_m[0] / 2, oy + spec.size_m[1] / 2, max(spec.size_m))

    def draw_people(self, people: list[list[float]]) -> None:
        draw.draw_people(self.server, "/demonstrate/people", people, self._people, DEMONSTRATE_ORIGIN)

    def stop_process(self) -> None:
        with self._lock:
            proc, self._proc = self._proc, None
        if proc is not None and proc.poll() is None:
            try:
                proc.stdin.write(json.dumps({"stop": True}) + "\n")  # type: ignore[union-attr]
                proc.stdin.flush()  # type: ignore[union-attr]
                proc.wait(30)
            except (BrokenPipeError, ValueError, subprocess.TimeoutExpired):
                proc.kill()

    def close(self) -> None:
        self.stop_process()
