"""``alignav bench fence``: how often the closed loop gets out from against the fence on marble rocks.

Each start is a pose pressed against the fence of a 10 x 6 m marble-rock world (or, at (3.5, 5.08), where
a 2-core AMD machine's run stuck) and a scene seed, i.e. a rock field of its own; the goal is (8, 3),
0.5 m, within 25 s of sim time, geometric planning (no camera): what the fence test drives, over more
starts. The first ten were looked at while stall recovery was tuned; the last twelve were not.
``--no-recovery`` drives the same starts with the planner's command held whatever happens, as before the
recovery existed.
"""

from __future__ import annotations

import numpy as np
from tqdm import tqdm

from alignav.sim.navigate import navigate
from alignav.sim.robot import HuskyRobot
from alignav.sim.scene import Scene
from alignav.sim.worlds import parse_world

from .report import save

GOAL_XY, GOAL_RADIUS_M, TIMEOUT_S = (8.0, 3.0), 0.5, 25.0
TUNED = [((2.0, 5.62, -0.08), 0), ((2.0, 5.62, -0.08), 1), ((2.0, 5.62, -0.08), 2), ((2.0, 5.62, -0.08), 3),
         ((2.0, 5.60, 0.0), 0), ((3.0, 5.62, -0.15), 0), ((1.5, 5.58, 0.05), 1), ((2.5, 5.65, -0.05), 2),
         ((3.5, 5.08, 0.0), 0), ((3.5, 5.08, 0.3), 1)]
HELD_OUT = [((2.0, 5.62, -0.08), 4), ((2.0, 5.62, -0.08), 5), ((2.0, 5.62, -0.08), 6), ((2.0, 5.62, -0.08), 7),
            ((1.2, 5.60, 0.0), 8), ((2.8, 5.63, -0.1), 9), ((4.0, 5.61, 0.05), 10), ((1.8, 5.64, -0.02), 11),
            ((2.2, 5.59, -0.2), 12), ((3.2, 5.62, 0.1), 13), ((2.6, 5.60, 0.0), 14), ((1.5, 5.62, -0.12), 15)]


def run_start(start: tuple[float, float, float], seed: int, recovery: bool) -> dict:
    x, y, yaw = start
    world = parse_world({"size_m": [10, 6], "ground": "marble_rocks", "fence": True, "start": {"center": [x, y]},
                         "goal": {"center": list(GOAL_XY), "radius_m": GOAL_RADIUS_M}})
    with Scene(world, seed=seed, renderer="tiny", photos=False) as scene:
        robot = HuskyRobot(scene, (x, y), yaw, np.random.default_rng(seed))
        kwargs = {} if recovery else {"recovery": None}
        r = navigate(scene, robot, GOAL_XY, GOAL_RADIUS_M, None, timeout_s=TIMEOUT_S, **kwargs)
    return {"start": list(start), "seed": seed, "reached": r.reached, "sim_s": r.sim_seconds,
            "end": [round(float(v), 3) for v in r.path[-1]], "stall_recoveries": r.stall_recoveries}


def markdown(results: dict) -> str:
    rows = ["| starts | reached the goal in 25 s |", "| --- | --- |"]
    for name in ("tuned", "held_out"):
        runs = results[name]
        rows.append(f"| {name.replace('_', ' ')} | {sum(r['reached'] for r in runs)}/{len(runs)} |")
    label = "with stall recovery" if results["recovery"] else "without stall recovery"
    return f"Fence escape on marble rocks, {label}.\n\n" + "\n".join(rows) + "\n"


def main(out: str, recovery: bool = True) -> int:
    starts = [("tuned", s) for s in TUNED] + [("held_out", s) for s in HELD_OUT]
    results: dict = {"recovery": recovery, "goal": list(GOAL_XY), "timeout_s": TIMEOUT_S, "tuned": [], "held_out": []}
    for name, (start, seed) in tqdm(starts, desc="fence starts", unit="start"):
        results[name].append(run_start(start, seed, recovery))
    return save(out, results, markdown)
