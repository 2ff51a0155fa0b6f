"""Live view: how often each simulated robot's costmap updates in the browser, with several robots.

    alignav bench live-view --out bench/results/live_view.json [--robots 2] [--seconds 30]

Everything real and on this machine: ``alignav serve`` with a model deployed through the API (a 30 s
simulated collection run, 5 epochs), N simulated robots (``alignav sim drive``, one process each)
streaming to ``/v1/stream``, ``alignav ui`` drawing them from the server's watch stream
(``/v1/robots/watch``), and Debian's chromium rendering the 3-D view in software WebGL on the same cores.
The count is taken in the browser: every viser WebSocket frame the page receives is decoded and the
costmap node's updates counted per robot (``bench.browser.SceneMessages``). Each configuration is run
after a warm-up; per robot the mean rate and the median and minimum over one-second bins are kept.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from alignav.bench.browser import SceneMessages, browser_page, dismiss_software_webgl_notice, screenshot
from alignav.bench.live import UI, Server, SimRobot, run_pipeline
from alignav.bench.report import save

WORLDS = ("marble_detour", "trail_narrow", "grass_bush", "sidewalk_lawn")


def measure(server: Server, work: Path, robots: int, physics_hz: float, seconds: float, warmup_s: float,
            shot: Path | None, rendered: bool = True, viewport: tuple[int, int] = (1600, 1000)) -> dict:
    """rendered False: the page's ``requestAnimationFrame`` is a no-op, so it receives and applies every update
    but draws no frame: the stand-in for a browser whose rendering happens on another machine (the
    operator's laptop with a GPU), which headless chromium cannot be here."""
    worlds = tuple(WORLDS[i % len(WORLDS)] for i in range(robots))
    sims = [SimRobot(server, work / f"robot-r{i}-{physics_hz:g}.log", world, f"r{i}", seed=i,
                     extra_args=("--physics-hz", str(physics_hz))) for i, world in enumerate(worlds)]
    ui = UI(server, work / f"ui-{physics_hz:g}.log")
    names = [f"/costmaps/r{i}" for i in range(robots)]
    try:
        with browser_page(*viewport) as page:
            counter = SceneMessages(page, {n: "SetPositionMessage" for n in names})
            if not rendered:
                page.add_init_script("window.requestAnimationFrame = () => 0;")
            page.goto(ui.url)
            if rendered:  # (the panel's own animations need requestAnimationFrame too)
                page.get_by_role("tab", name="Robots").click()
                page.get_by_text("costmap updates/s").first.wait_for(timeout=120_000)  # the robots stream
                page.get_by_role("button", name="Look at the robots").click()
                dismiss_software_webgl_notice(page, timeout_ms=2000)
            page.wait_for_timeout(int(warmup_s * 1000))
            start = time.monotonic()
            page.wait_for_timeout(int(seconds * 1000))
            end = time.monotonic()
            if shot is not None and rendered:
                screenshot(page, shot)
            per_robot = {}
            for i, name in enumerate(names):
                times = np.array([t for t in counter.times[name] if start <= t <= end])
                bins = np.histogram(times, bins=int(seconds), range=(start, start + int(seconds)))[0]
                per_robot[f"r{i}"] = {"world": worlds[i], "updates": int(len(times)),
                                      "rate_hz": float(len(times) / (end - start)),
                                      "median_per_second": float(np.median(bins)), "min_per_second": int(bins.min())}
    finally:
        ui.kill()
        for sim in sims:
            sim.kill()
    return {"robots": robots, "physics_hz": physics_hz, "rendered": rendered, "viewport": list(viewport),
            "seconds": seconds, "per_robot": per_robot,
            "min_rate_hz": min(r["rate_hz"] for r in per_robot.values())}


def main(out: str, robots: int = 2, seconds: float = 30.0, warmup_s: float = 10.0,
         physics_rates: tuple[float, ...] = (200.0,)) -> int:
    from alignav.sim.record import record
    from alignav.sim.worlds import load_world
    with tempfile.TemporaryDirectory(prefix="alignav-live-view-") as tmp:
        tmp = Path(tmp)
        record(load_world("collection"), 30.0, 3, tmp / "run.mcap")
        server = Server(tmp / "data", workers=1)
        try:
            print("deploying a model through the API (upload, dataset, 5 epochs, ranking, deployment)")
            run_pipeline(server, tmp / "run.mcap", epochs=5)
            runs = []
            configs = [(hz, True, (1600, 1000)) for hz in physics_rates] + [(physics_rates[0], True, (1280, 720)),
                                                                           (physics_rates[0], False, (1600, 1000))]
            for hz, rendered, viewport in configs:
                shot = Path(out).with_name(f"live_view_{robots}robots_{viewport[0]}x{viewport[1]}.png")
                runs.append(measure(server, tmp, robots, hz, seconds, warmup_s, shot, rendered, viewport))
                print(f"physics {hz:g} Hz, {viewport[0]}x{viewport[1]}, view {'drawn here' if rendered else 'not drawn'}: "
                      + ", ".join(f"{k} {v['rate_hz']:.1f}/s" for k, v in runs[-1]["per_robot"].items()))
        finally:
            server.stop()
    result = {"browser": "Debian chromium, headless, software WebGL (SwiftShader), on the same 2 cores",
              "target_hz": 5.0, "runs": runs}
    return save(out, result, markdown)


def markdown(r: dict) -> str:
    lines = [f"Browser: {r['browser']}. Costmap updates counted in the page, per robot. 'not drawn': the page's "
             "requestAnimationFrame disabled (it receives every update and draws no frame), standing in for a "
             "browser that renders on another machine.", "",
             "| robots | physics | view | window | robot | world | updates/s (mean) | median per 1 s | min per 1 s |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for run in r["runs"]:
        for name, v in run["per_robot"].items():
            view = "drawn here" if run["rendered"] else "not drawn"
            size = "x".join(map(str, run["viewport"]))
            lines.append(f"| {run['robots']} | {run['physics_hz']:g} Hz | {view} | {size} | {name} | {v['world']} | "
                         f"{v['rate_hz']:.1f} | "
                         f"{v['median_per_second']:.0f} | {v['min_per_second']} |")
    return "\n".join(lines) + "\n"
