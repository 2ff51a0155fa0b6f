"""Social navigation's benchmark (dissertation chapter 5): the classical planner against real human walkers.

    alignav bench social --out bench/results/social.json [--data DIR] [--test-data DIR]

- ``offline``: every walking person of the ETH/UCY scenes is a demonstrator. At each of their states (every
  ``stride``-th observation, 0.4 s apart) the planner is put in their place, with what a robot there would
  sense (a 2-D scan of the other people) and their own goal 8 to 10 m ahead; d = the Hausdorff distance
  between its global plan and the path the person walked to that goal, alpha(epsilon) = the share of states
  with d <= epsilon, and the L2 distance between its command and the person's next 2 s of (v, omega).
  Splits: ``in_distribution`` = tracks of the training scenes that start in their last fifth (held out by
  time), ``out_of_distribution`` = scenes held out whole (``--test-data`` names another folder instead);
  ``per_scene`` = every scene whole. The planner in a person's place has a person's size and speed.
- ``closed_loop``: the simulated Husky drives each scenario (``SCENARIOS``: SCAND's frontal approach,
  intersection, narrow doorway, overtaking, with and against traffic, a conversational group, a queue, a
  blind corner, and a replayed real crowd) ``--trials`` times per method with the people walking; each
  trial's measures are cached (keyed by the world file and the code), so a cut run resumes.
- ``crowd``: how many times a second 20 social-force people step beside the robot's simulation.

Plots: the alpha(epsilon) CDF per split (``*_alpha.png``) and a top-down picture of each scenario's first
trial per method (``*_SCENARIO.png``).
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from alignav.bench.report import save
from alignav.models.classical import ClassicalSettings
from alignav.models.drive import hausdorff_m
from alignav.models.social import SocialDemos, alpha, alpha_curve, demonstrations_from_tracks, densify
from alignav.models.social_bc import SocialPlanners
from alignav.models.social_config import BC_TRAINING, NetTraining
from alignav.models.social_features import PLAN_POINTS, resample_path
from alignav.models.social_training import PERSON_PLANNING, classical_in_place
from alignav.store.pedestrians import OBSERVATION_DT_S, read_scene, scene_files

log = logging.getLogger(__name__)

CLASSICAL_METHODS = ("classical", "classical_social")
# "straight" is a reference, not a planner: the straight line to the goal (the goal lies on the person's own
# track 8 to 10 m on, so this is how much of the score the protocol gives away).
METHODS = ("straight", *CLASSICAL_METHODS, "bc", "bc_dn", "hybrid", "medirl")
SCENARIOS = ("social_frontal", "social_intersection", "social_doorway", "social_overtaking", "social_with_traffic",
             "social_against_traffic", "social_group", "social_queue", "social_blind_corner", "social_replay_zara")
TRAIN_SCENES = ("biwi_hotel", "crowds_zara01", "crowds_zara02", "students001")  # the rest are held out whole
HELD_OUT_SHARE = 0.2  # of a training scene's time: its last fifth is the in-distribution test split
COMMAND_HORIZON = 5  # the person's next 2 s of (v, omega), 0.4 s apart


def scene_demos(path: Path, stride: int) -> tuple[SocialDemos, float]:
    """A scene file's demonstration states (every stride-th of each track) and the scene's duration (s)."""
    scene = read_scene(path)
    return demonstrations_from_tracks(scene.name, [(t.person, t.t_s, t.xy) for t in scene.tracks], OBSERVATION_DT_S,
                                      stride=stride), scene.duration_s


def evaluate_state(demos: SocialDemos, i: int, method: str, settings: ClassicalSettings = PERSON_PLANNING
                   ) -> tuple[float, float, np.ndarray, np.ndarray]:
    """(d, command L2, plan, command) of one demonstration state: the Hausdorff distance (m) between the
    planner's global plan and the demonstrated path to the goal, the mean L2 between its command held and the
    person's next 2 s of (v, omega), the plan resampled to PLAN_POINTS (the learned planners' prior) and the
    command."""
    if method == "straight":  # the reference: the line to the goal at the present velocity
        plan, command = np.array([[0.0, 0.0], demos.goal[i]]), np.asarray(demos.velocity[i], dtype=float)
        d = hausdorff_m(densify(plan), densify(demos.path_of(i)))
        plan = resample_path(plan, PLAN_POINTS)
    else:
        d, plan, command = classical_in_place(demos, i, settings, with_people=method == "classical_social")
    return d, command_l2(demos, i, np.repeat(np.asarray(command)[None], COMMAND_HORIZON, 0)), plan, command


def command_l2(demos: SocialDemos, i: int, commands: np.ndarray) -> float:
    """Mean L2 between ``commands`` ``[COMMAND_HORIZON, 2]`` and the person's next (v, omega) (NaN past its end)."""
    future = demos.commands[i, :COMMAND_HORIZON]
    known = np.isfinite(future[:, 0])
    return float(np.linalg.norm(future[known] - commands[known], axis=1).mean()) if known.any() else float("nan")


def classical_outputs(demos: SocialDemos, method: str, cache: Path, key: str) -> dict[str, np.ndarray]:
    """Per state: ``d``, ``l2``, ``plan`` ``[N, PLAN_POINTS, 2]`` (NaN where none) and ``command`` (cached)."""
    path = cache / "social" / f"offline-{key}-{method}.npz"
    if path.exists():
        with np.load(path) as f:
            return {k: f[k] for k in ("d", "l2", "plan", "command")}
    rows = [evaluate_state(demos, i, method) for i in tqdm(range(len(demos)), desc=f"{key} {method}", unit="state",
                                                           leave=False)]
    out = {"d": np.array([r[0] for r in rows], dtype=np.float64), "l2": np.array([r[1] for r in rows], dtype=np.float64),
           "plan": np.array([r[2] for r in rows]).reshape(len(rows), PLAN_POINTS, 2),
           "command": np.array([r[3] for r in rows]).reshape(len(rows), 2)}
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path.with_suffix(".partial.npz"), **out)
    path.with_suffix(".partial.npz").rename(path)
    return out


def summary_of(d: np.ndarray, l2: np.ndarray) -> dict:
    """n, alpha(epsilon) and the medians of per-state distances d and command errors l2."""
    d, l2 = np.asarray(d, dtype=np.float64), np.asarray(l2, dtype=np.float64)
    return {"n": len(d), "alpha": alpha(d), "median_hausdorff_m": float(np.median(d)) if len(d) else float("nan"),
            "median_command_l2": float(np.nanmedian(l2)) if np.isfinite(l2).any() else float("nan")}


def _split(demos: SocialDemos, duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows of people whose track starts before / in the scene's last HELD_OUT_SHARE of time."""
    first = {}
    for p, t in zip(demos.person, demos.t_s):
        first[p] = min(first.get(p, np.inf), t)
    late = np.array([first[p] >= (1 - HELD_OUT_SHARE) * duration_s for p in demos.person], bool)
    return np.flatnonzero(~late), np.flatnonzero(late)


# The code a cached per-state score or trial depends on: another planner or measure is not served old figures.
OFFLINE_SOURCES = ("models/classical.py", "models/social.py", "models/drive.py", "models/planner.py", "store/pedestrians.py",
                   "models/social_training.py")
TRIAL_SOURCES = (*OFFLINE_SOURCES, "models/social_step.py", "models/social_force.py", "sim")
# Simulator code a social trial never runs (another experiment's, or a tool's): a change there keeps the trials.
TRIAL_SOURCES_EXCLUDED = ("sim/t_junction.py", "sim/teleop.py", "sim/scand_bag.py")


def offline(data: Path, test_data: Path | None, methods: list[str], stride: int, cache: Path,
            learn_config: NetTraining = BC_TRAINING) -> tuple[dict, dict, dict, dict]:
    """The offline part: per split and per scene, each method's alpha and medians; the alpha curves; and, with
    learned methods, their training and the gate's figures (``bench.social_learned``)."""
    from alignav.bench.representation import source_digest
    from alignav.bench.social_learned import LEARNED_METHODS, gate_summary, learned_scores, trained_planners
    from alignav.models.social_features import state_set
    learned = [m for m in methods if m in LEARNED_METHODS]
    files = scene_files(data)
    digest = hashlib.sha1(b"".join(p.read_bytes() for p in files.values())).hexdigest()[:8] + source_digest(*OFFLINE_SOURCES)
    scenes: list[tuple[str, str, SocialDemos, np.ndarray]] = []  # (name, cache key, demos, held-out rows)
    for name, path in files.items():
        demos, duration = scene_demos(path, stride)
        rows = np.arange(len(demos))
        if name in TRAIN_SCENES:
            rows = _split(demos, duration)[1]
        elif test_data is not None:
            rows = np.zeros(0, np.int64)  # another folder is the out-of-distribution split
        scenes.append((name, f"{name}-{digest}-s{stride}", demos, rows))
    if test_data is not None:
        t_files = scene_files(test_data)
        t_digest = hashlib.sha1(b"".join(p.read_bytes() for p in t_files.values())).hexdigest()[:8] + digest[8:]
        for name, path in t_files.items():
            demos, _ = scene_demos(path, stride)
            scenes.append((f"test:{name}", f"test-{name}-{t_digest}-s{stride}", demos, np.arange(len(demos))))
    nets, learned_info = SocialPlanners(), {}
    if learned:
        nets, learned_info["training"] = trained_planners(data, cache, learn_config)
    per_scene: dict = {}
    scores: dict[str, dict[str, dict[str, np.ndarray]]] = {}
    for name, key, demos, rows in scenes:
        scores[name] = {m: classical_outputs(demos, m, cache, key) for m in methods if m not in LEARNED_METHODS}
        if learned:
            c_out = classical_outputs(demos, "classical", cache, key)
            scores[name] |= learned_scores(demos, rows, state_set(demos, c_out["plan"], c_out["d"], rows), c_out, nets)
        if not name.startswith("test:"):
            per_scene[name] = {}
            for m in methods:
                d, l2 = scores[name][m]["d"], scores[name][m]["l2"]
                keep = ~np.isnan(d)  # learned methods: only the states held out from their training
                per_scene[name][m] = summary_of(d[keep], l2[keep])
    splits = {"in_distribution": [(n, r) for n, _, _, r in scenes if n in TRAIN_SCENES],
              "out_of_distribution": [(n, r) for n, _, _, r in scenes if n not in TRAIN_SCENES and len(r)]}
    out: dict = {}
    curves = {}
    for split, members in splits.items():
        out[split] = {}
        for m in methods:
            d = np.concatenate([scores[n][m]["d"][r] for n, r in members]) if members else np.zeros(0)
            l2 = np.concatenate([scores[n][m]["l2"][r] for n, r in members]) if members else np.zeros(0)
            out[split][m] = summary_of(d, l2) | {"scenes": [n.removeprefix("test:") for n, _ in members]}
            curves[(split, m)] = alpha_curve(d)
        if "hybrid" in methods:
            learned_info.setdefault("gate", {})[split] = gate_summary([(r, scores[n]["hybrid"]) for n, r in members])
    if "hybrid" in methods:
        learned_info["gate"]["per_scene"] = {n.removeprefix("test:"): gate_summary([(r, scores[n]["hybrid"])])
                                             for n, _, _, r in scenes if len(r)}
    return out, per_scene, curves, learned_info


def closed_loop_trial(scenario: str, method: str, trial: int, cache: Path, timeout_s: float,
                      planners: SocialPlanners | None = None, planners_key: str = "") -> dict:
    """One trial's measures (cached by scenario, method, trial, the world file's fingerprint and, for a learned
    method, ``planners_key``: which trained networks drove)."""
    from alignav.bench.representation import source_digest
    from alignav.sim.people import Crowd
    from alignav.sim.robot import HuskyRobot
    from alignav.sim.scene import Scene
    from alignav.sim.social_drive import drive_among_people
    from alignav.sim.worlds import load_world
    spec = load_world(scenario)
    code = source_digest(*TRIAL_SOURCES, exclude=TRIAL_SOURCES_EXCLUDED)
    learned = f"-{planners_key}" if planners_key else ""
    path = cache / "social" / f"trial-{scenario}-{spec.fingerprint()}-{code}{learned}-{method}-{trial}.json"
    if path.exists():
        return json.loads(path.read_text())
    rng = np.random.default_rng(trial)
    with Scene(spec, seed=trial, renderer="tiny", photos=False) as scene:
        start = np.asarray(spec.start.center) + rng.uniform(-spec.start.radius_m, spec.start.radius_m, 2)
        robot = HuskyRobot(scene, tuple(start), np.radians(spec.start.yaw_deg), rng)
        crowd = Crowd(scene, rng)
        run = drive_among_people(scene, robot, crowd, spec.goal.center, spec.goal.radius_m, method, timeout_s=timeout_s,
                                 planners=planners)
    result = run.measures() | {"robot_path": run.path[:, :2].round(3).tolist(),
                               "people_paths": np.where(np.isfinite(run.people), run.people, -1.0).round(3).tolist(),
                               "wall_seconds": run.wall_seconds, "plan_ms_median": float(np.median(run.plan_ms))}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result))
    return result


def summarise(trials: list[dict]) -> dict:
    def mean(key):
        v = np.array([t[key] for t in trials], dtype=float)
        return float(np.nanmean(v)) if np.isfinite(v).any() else float("nan")
    return {"trials": len(trials), "successes": sum(bool(t["reached"]) and t["collisions"] == 0 for t in trials),
            "classical_share": mean("classical_share") if all("classical_share" in t for t in trials) else 1.0,
            "vetoed_share": mean("vetoed_share") if all("vetoed_share" in t for t in trials) else 0.0,
            "collisions": sum(int(t["collisions"]) for t in trials),
            "min_person_distance_m": float(min(t["min_person_distance_m"] for t in trials)),
            "personal_space_s": mean("personal_space_s"), "person_delay_s": mean("person_delay_s"),
            "person_extra_m": mean("person_extra_m"), "time_to_goal_s": mean("time_to_goal_s")}


def crowd_rate(people: int = 20, sim_s: float = 10.0, seed: int = 0) -> dict:
    """Crowd steps per wall second with ``people`` social-force walkers crossing an open 20 x 20 m square around
    the simulated robot (its physics running between the steps), and the whole loop's real-time factor."""
    from alignav.sim.base_control import BaseController
    from alignav.sim.people import PEOPLE_HZ, Crowd
    from alignav.sim.robot import HuskyRobot
    from alignav.sim.scene import Scene
    from alignav.sim.worlds import parse_world
    rng = np.random.default_rng(seed)
    ends = rng.uniform(1.0, 19.0, (people, 2, 2))
    spec = parse_world({"size_m": [20, 20], "ground": "cement", "fence": True, "start": {"center": [10, 10]},
                        "people": [{"start": a.tolist(), "goal": b.tolist(), "loop": True} for a, b in ends]}, "crowd")
    with Scene(spec, seed=seed, renderer="tiny", photos=False) as scene:
        robot = HuskyRobot(scene, (10.0, 10.0), 0.0, rng)
        crowd = Crowd(scene, rng)
        base = BaseController(robot)
        base.set(0.5, 0.3)
        every = int(round(1.0 / (PEOPLE_HZ * robot.dt)))
        crowd_s, wall0, steps = 0.0, time.perf_counter(), 0
        for k in range(int(sim_s / robot.dt)):
            if k % every == 0:
                t0 = time.perf_counter()
                crowd.step(every * robot.dt, np.array(robot.true_pose()[:2]))
                crowd_s += time.perf_counter() - t0
                steps += 1
            base.step()
        wall = time.perf_counter() - wall0
    return {"people": people, "people_hz": PEOPLE_HZ, "steps": steps, "steps_per_s": steps / crowd_s,
            "real_time_factor": sim_s / wall}


def main(out: str, data: str, test_data: str | None = None, methods: list[str] | None = None,
         scenarios: list[str] | None = None, trials: int = 10, stride: int = 5, cache: str = "runs/bench-cache",
         timeout_s: float = 60.0, parts: tuple[str, ...] = ("offline", "closed_loop", "t_junction", "crowd"),
         learn_config: NetTraining = BC_TRAINING, junction_trials: int = 20,
         closed_loop_methods: list[str] | None = None) -> int:
    methods = list(methods or METHODS)
    loop_methods = [m for m in (closed_loop_methods or methods) if m != "straight"]
    scenarios = list(scenarios or SCENARIOS)
    cache_dir = Path(cache)
    results: dict = {"methods": methods, "closed_loop_methods": loop_methods, "stride": stride,
                     "settings": {"person_planning": PERSON_PLANNING.__dict__}}
    if "offline" in parts:
        results["offline"], results["per_scene"], curves, learned = offline(
            Path(data), Path(test_data) if test_data else None, methods, stride, cache_dir, learn_config)
        if learned:
            results["learned"] = learned
        results["train_scenes"] = list(TRAIN_SCENES)
        from alignav.bench.plots import draw_alpha_curves
        draw_alpha_curves(curves, Path(out).with_name(Path(out).stem + "_alpha.png"))
    if "closed_loop" in parts:
        from alignav.bench.plots import draw_social_runs
        from alignav.sim.worlds import load_world
        results["closed_loop"] = {}
        from alignav.bench.social_learned import LEARNED_METHODS, trained_planners
        planners, planners_key = None, ""
        if any(m in LEARNED_METHODS for m in loop_methods):
            planners, trained = trained_planners(Path(data), cache_dir, learn_config)
            planners_key = trained["key"]
        for scenario in scenarios:
            results["closed_loop"][scenario] = {}
            firsts = {}
            for m in loop_methods:
                runs = [closed_loop_trial(scenario, m, t, cache_dir, timeout_s, planners,
                                          planners_key if m in LEARNED_METHODS else "")
                        for t in tqdm(range(trials), desc=f"{scenario} {m}", unit="trial")]
                results["closed_loop"][scenario][m] = summarise(runs)
                firsts[m] = runs[0]
            draw_social_runs(load_world(scenario), firsts, Path(out).with_name(f"{Path(out).stem}_{scenario.removeprefix('social_')}.png"))
    if "t_junction" in parts:
        from alignav.bench.plots import draw_junction_runs
        from alignav.bench.social_junction import t_junction
        results["t_junction"], runs = t_junction(cache_dir, junction_trials)
        draw_junction_runs(runs, Path(out).with_name(f"{Path(out).stem}_t_junction.png"))
    if "crowd" in parts:
        results["crowd"] = crowd_rate()
    return save(out, results, markdown)


def markdown(r: dict) -> str:
    lines = []
    if "offline" in r:
        lines += ["Social compliance on real walkers (ETH/UCY): the planner in each person's place, d = Hausdorff "
                  "distance of its plan from the path they walked, alpha(eps) = share of states with d <= eps.", "",
                  "| split / scene | method | states | alpha(0.5) | alpha(1.0) | alpha(2.0) | alpha(3.0) | median d (m) | "
                  "median (v, omega) L2 |", "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        rows = [(k, v) for k, v in r["offline"].items()] + [(f"scene {k}", v) for k, v in r["per_scene"].items()]
        for name, by_method in rows:
            for m, s in by_method.items():
                a = s["alpha"]
                lines.append(f"| {name} | {m} | {s['n']} | {a['0.5']:.2f} | {a['1.0']:.2f} | {a['2.0']:.2f} | "
                             f"{a['3.0']:.2f} | {s['median_hausdorff_m']:.2f} | {s.get('median_command_l2', float('nan')):.2f} |")
        lines.append("")
    if "closed_loop" in r:
        lines += ["Closed loop in the simulator (Husky, people by social force).", "",
                  "| scenario | method | successes | collisions | min distance (m) | personal space (s) | "
                  "person delay (s) | time to goal (s) | C planned | L vetoed |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for sc, by_method in r["closed_loop"].items():
            for m, s in by_method.items():
                lines.append(f"| {sc} | {m} | {s['successes']}/{s['trials']} | {s['collisions']} | "
                             f"{s['min_person_distance_m']:.2f} | {s['personal_space_s']:.2f} | {s['person_delay_s']:.2f} | "
                             f"{s['time_to_goal_s']:.1f} | {s.get('classical_share', 1.0):.2f} | {s.get('vetoed_share', 0.0):.2f} |")
        lines.append("")
    if "t_junction" in r:
        j = r["t_junction"]
        d = j["demonstrations"]
        lines += [f"T-junction (chapter 6): {d['runs']} scripted demonstrations ({d['modes']['yield']} yield, "
                  f"{d['modes']['pass']} pass; {d['states']} states); each policy drives the robot through it.", "",
                  "| method | yield | pass | none | collide | reached | trials | train (s) |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- |"]
        for m, s in j.items():
            if m != "demonstrations":
                lines.append(f"| {m} | {s['yield']} | {s['pass']} | {s['none']} | {s['collide']} | {s['reached']} | "
                             f"{s['trials']} | {s['training']['train_seconds']:.0f} |")
        lines.append("")
    if "learned" in r:
        t = r["learned"]["training"]
        lines += ["Learned planners: training on this CPU (epoch kept: the lowest validation loss).", "",
                  "| network | states | train (s) | loss first -> last | epoch kept | validation loss kept |",
                  "| --- | --- | --- | --- | --- | --- |"]
        for name in ("bc", "bc_dn", "gate", "medirl"):
            if name in t:
                val = t[name].get("validation_loss") or []
                kept = f"{t[name]['kept_epoch']}" if "kept_epoch" in t[name] else "last"
                lines.append(f"| {name} | {t[name]['states']} | {t[name]['train_seconds']:.0f} | "
                             f"{t[name].get('first_loss', float('nan')):.3f} -> {t[name]['final_loss']:.3f} | {kept} | "
                             f"{(min(val) if val else float('nan')):.3f} |")
        lines.append("")
        if "gate" in r["learned"]:
            gate_t = t.get("gate", {})
            chosen = (f" F takes C where M's probability reaches {gate_t['threshold']:.2f}, the threshold at which F "
                      f"was compliant on the most of {gate_t['validation_states']} validation states (training people "
                      f"held back): alpha(1.0) there {gate_t['validation_alpha']['hybrid']:.2f} (at 0.5: "
                      f"{gate_t['validation_alpha']['hybrid_at_0.5']:.2f}; C {gate_t['validation_alpha']['classical']:.2f}, "
                      f"bc_dn {gate_t['validation_alpha']['bc_dn']:.2f}).") if "validation_alpha" in gate_t else ""
            lines += ["The hybrid's gate M: accuracy against C's compliance (d <= 1 m) and the share of states each "
                      "branch planned." + chosen, "", "| split / scene | states | accuracy | C runs | L runs | C compliant |",
                      "| --- | --- | --- | --- | --- | --- |"]
            g = r["learned"]["gate"]
            rows = [(k, v) for k, v in g.items() if k != "per_scene"] + [(f"scene {k}", v) for k, v in
                                                                      g.get("per_scene", {}).items()]
            for name, v in rows:
                lines.append(f"| {name} | {v['n']} | {v['accuracy']:.2f} | {v['classical_share']:.2f} | "
                             f"{v['learned_share']:.2f} | {v['compliant_share']:.2f} |")
            lines.append("")
    if "crowd" in r:
        c = r["crowd"]
        lines.append(f"Crowd: {c['people']} social-force people step {c['steps_per_s']:.0f} times per wall second beside "
                     f"the robot's physics (the whole loop {c['real_time_factor']:.2f} x real time).")
    return "\n".join(lines) + "\n"
