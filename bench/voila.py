"""VOILA's tables (dissertation chapter 3) in simulation: Hausdorff distance from the demonstrated path.

    alignav bench voila --out bench/results/voila.json [--world hallway road] [--methods voila random ...]

``hallway``: one demonstration of ``hallway_patrol`` per method's demonstrator; each method's policy is
driven from 5 randomised starts and scored by the Hausdorff distance (m) between the demo's true path
and the rollout (mean of the rollouts) and its collisions. Methods: ``voila`` (the walker's video, the
viewpoint mismatch), ``voila_no_mismatch`` (the robot's own camera), ``voila_lidar`` (the laser as the
state, the robot's demo, as in the thesis's table), ``suboptimal`` (a zig-zag route 0.5 m from the
walls: a path, not a policy), ``random`` (uniformly random actions: an untrained policy) and the
thesis's baseline GAIfO (``gaifo`` from the walker's video, ``gaifo_no_mismatch`` from the robot's; the
same autoencoder state, PPO, 3 times VOILA's environment steps).
``road``: a policy trained on road tracks 1 and 2 (walker demos) driven on all 12, per track the
Hausdorff distance and collisions; a track is passed when a rollout reaches the end within 1 m
Hausdorff without a collision.

Demonstrations and policies are cached under ``--cache`` (keyed by the world, the demonstrator, the
training settings and the code that makes them), so a cut run resumes: a policy's training resumes from
its last checkpoint, and a method or world can be run alone.
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from pathlib import Path

import numpy as np

from alignav.bench.report import save
from alignav.bench.representation import source_digest
from alignav.models.drive import hausdorff_m
from alignav.sim.demonstrate import route_path
from alignav.sim.roads import HELD_OUT_TRACKS, TRAINING_TRACKS
from alignav.sim.worlds import WorldSpec, load_world
from alignav.store.demos import path_file, read_demo_frames, read_demo_path
from alignav.workers.demonstrations import film_demonstration
from alignav.workers.gaifo import GaifoConfig, train_gaifo
from alignav.workers.voila import VoilaConfig, rollouts, train_voila

log = logging.getLogger(__name__)
METHODS = ("voila", "voila_no_mismatch", "voila_lidar", "gaifo", "gaifo_no_mismatch", "suboptimal", "random")
DEMONSTRATOR = {"voila": "walker", "voila_no_mismatch": "robot", "voila_lidar": "robot", "gaifo": "walker",
                "gaifo_no_mismatch": "robot"}
GAIFO_STEP_FACTOR = 3  # GAIfO gets this many times VOILA's environment steps (the thesis gave it 10)
DEMO_SOURCES = ("workers/demonstrations.py", "sim/demonstrate.py", "sim/scene.py", "sim/ground.py", "sim/terrains.py", "sim/textures.py",
                "sim/worlds.py", "store/demos.py")
POLICY_SOURCES = ("workers/voila.py", "models/voila.py", "models/voila_config.py", "models/rae.py", "models/drive.py",
                  "models/actor.py",
                  "sim/voila_env.py", "workers/gaifo.py", "models/gaifo.py")


def demonstration(spec: WorldSpec, agent: str, cache: Path, seed: int = 0) -> Path:
    """The demo video of ``spec``'s route by ``agent``, filmed once per world, agent and code."""
    key = hashlib.sha1(f"{spec.fingerprint()}-{source_digest(*DEMO_SOURCES)}-{seed}".encode()).hexdigest()[:10]
    video = cache / "voila" / "demos" / f"{spec.name}-{agent}-{key}.mp4"
    if not video.exists():
        tmp = video.with_name("tmp-" + video.name)
        made = film_demonstration(spec, agent, tmp, seed)
        made["path"].rename(path_file(video))
        tmp.rename(video)
    return video


def method_config(method: str, config: VoilaConfig) -> VoilaConfig | GaifoConfig:
    """The training settings of ``method``: VOILA's with its state, or GAIfO's with the same autoencoder."""
    if method.startswith("gaifo"):
        return GaifoConfig(steps=config.steps * GAIFO_STEP_FACTOR, random_frames=config.random_frames, seed=config.seed,
                           start_along_route=config.start_along_route, rae=config.rae)
    return VoilaConfig(**{**config.to_dict(), "method": "voila_lidar" if method == "voila_lidar" else "voila",
                          "rae": config.rae})


def policy(method: str, tasks: list[tuple[WorldSpec, Path]], config: VoilaConfig | GaifoConfig, cache: Path) -> Path:
    """The policy trained for ``method`` on (world, demo video) pairs, once per settings and code (resumed if cut)."""
    parts = [method, json.dumps(config.to_dict(), sort_keys=True), source_digest(*POLICY_SOURCES),
             *(f"{spec.fingerprint()}:{video.name}" for spec, video in tasks)]
    key = hashlib.sha1("\n".join(parts).encode()).hexdigest()[:10]
    out = cache / "voila" / "policies" / f"{'+'.join(s.name for s, _ in tasks)}-{method}-{key}"
    if not out.exists():
        log.info("training %s on %s (%d steps)", method, ", ".join(s.name for s, _ in tasks), config.steps)
        train = train_gaifo if isinstance(config, GaifoConfig) else train_voila
        train([(spec, read_demo_frames(video)) for spec, video in tasks], out, config,  # type: ignore[arg-type]
              lineage={"demo": [str(v) for _, v in tasks]})
    return out


def zigzag_path(spec: WorldSpec, offset_m: float = 0.7, period_m: float = 3.0) -> np.ndarray:
    """The suboptimal demonstrator: the route weaving ``offset_m`` to each side every half ``period_m`` (in a
    2.4 m corridor, 0.5 m from the walls)."""
    path = route_path(spec)
    tangent = np.gradient(path, axis=0)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]]) / (np.linalg.norm(tangent, axis=1, keepdims=True) + 1e-9)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    weave = offset_m * (2 * np.abs(((arc / period_m) % 1.0) - 0.5) * 2 - 1)  # a triangle wave in [-offset, offset]
    return path + normal * weave[:, None]


def random_rollouts(spec: WorldSpec, video: Path, count: int, seed: int, max_steps: int = 300) -> dict:
    """Uniformly random actions (an untrained policy) from randomised starts, scored like the policies."""
    from alignav.models.voila import RewardSettings
    from alignav.sim.voila_env import VoilaEnv
    true_path = read_demo_path(video)
    env = VoilaEnv(spec, [], reward=RewardSettings(), seed=seed, score=False)
    rng = np.random.default_rng(seed)
    out = []
    try:
        for k in range(count):
            _, info = env.reset(seed=seed + k)
            path = [info["pose"][:2].copy()]
            for _ in range(max_steps):
                _, _, done, truncated, info = env.step(rng.uniform(-1, 1, 2))
                path.append(info["pose"][:2].copy())
                if done or truncated:
                    break
            out.append({"hausdorff_m": hausdorff_m(np.array(path), true_path), "collided": bool(info["collided"]),
                        "steps": len(path) - 1, "path": np.round(path, 3).tolist()})
    finally:
        env.close()
    return {"hausdorff_m": float(np.mean([r["hausdorff_m"] for r in out])), "collisions": sum(r["collided"] for r in out),
            "rollouts": count, "per_rollout": out}


def hallway(methods: list[str], config: VoilaConfig, count: int, cache: Path, out: Path) -> dict:
    spec = load_world("hallway_patrol")
    results: dict = {}
    paths: dict[str, np.ndarray] = {}
    walker = demonstration(spec, "walker", cache)
    true_path = read_demo_path(walker)
    paths["demo (walker)"] = true_path
    for method in methods:
        t0 = time.perf_counter()
        if method == "suboptimal":
            zz = zigzag_path(spec)
            results[method] = {"hausdorff_m": hausdorff_m(zz, true_path), "collisions": 0, "rollouts": 1,
                               "env_steps": 0, "train_minutes": 0.0}
            paths[method] = zz
            continue
        if method == "random":
            r = random_rollouts(spec, walker, count, seed=100)
            results[method] = {k: r[k] for k in ("hausdorff_m", "collisions", "rollouts")} | {"env_steps": 0, "train_minutes": 0.0}
            paths[method] = np.array(r["per_rollout"][0]["path"])
            continue
        video = demonstration(spec, DEMONSTRATOR[method], cache)
        artifact = policy(method, [(spec, video)], method_config(method, config), cache)
        r = rollouts(artifact, spec, read_demo_path(video), count=count, seed=100)
        metrics = json.loads((artifact / "metrics.json").read_text())
        results[method] = {k: r[k] for k in ("hausdorff_m", "collisions", "rollouts", "reached_end")} | {
            "env_steps": metrics["env_steps"], "train_minutes": metrics["train_minutes"],
            "per_rollout": [{k: v for k, v in p.items() if k != "path"} for p in r["per_rollout"]]}
        paths[method] = np.array(r["per_rollout"][0]["path"])
        log.info("hallway %-18s hausdorff %.2f m, %d collisions in %d rollouts (%.0f s)", method,
                 results[method]["hausdorff_m"], results[method]["collisions"], count, time.perf_counter() - t0)
    from alignav.bench.plots import draw_world_map
    draw_world_map(spec, out.with_name(out.stem + "_hallway.png"), paths)
    return results


def road(methods: list[str], config: VoilaConfig, count: int, cache: Path) -> dict:
    tracks: dict = {}
    specs = {t: load_world(f"road_track_{t:02d}") for t in (*TRAINING_TRACKS, *HELD_OUT_TRACKS)}
    trained = {}
    for method in [m for m in methods if m in DEMONSTRATOR]:
        tasks = [(specs[t], demonstration(specs[t], DEMONSTRATOR[method], cache)) for t in TRAINING_TRACKS]
        trained[method] = policy(method, tasks, method_config(method, config), cache)
    for t, spec in specs.items():
        entry: dict = {"held_out": t in HELD_OUT_TRACKS}
        walker = demonstration(spec, "walker", cache)
        for method, artifact in trained.items():
            r = rollouts(artifact, spec, read_demo_path(walker), count=count, seed=100)
            passed = sum(1 for p in r["per_rollout"] if p["reached_end"] and not p["collided"] and p["hausdorff_m"] <= 1.0)
            entry[method] = {"hausdorff_m": r["hausdorff_m"], "collisions": r["collisions"], "passed": passed,
                             "rollouts": count}
        if "random" in methods:
            r = random_rollouts(spec, walker, count, seed=100)
            entry["random"] = {"hausdorff_m": r["hausdorff_m"], "collisions": r["collisions"], "passed": 0, "rollouts": count}
        tracks[f"{t:02d}"] = entry
        log.info("road track %02d: %s", t, "  ".join(f"{m} {e['hausdorff_m']:.2f} m" for m, e in entry.items()
                                                     if isinstance(e, dict)))
    return {"tracks": tracks, "training_tracks": list(TRAINING_TRACKS)}


def main(out: str, worlds: list[str], methods: list[str], steps: int, rollouts_per: int, cache: str, seed: int = 0,
         start_along_route: float = 0.0) -> int:
    unknown = set(methods) - set(METHODS)
    if unknown:
        raise ValueError(f"unknown methods {sorted(unknown)}; known: {', '.join(METHODS)}")
    cache_dir, out_path = Path(cache), Path(out)
    config = VoilaConfig(steps=steps, seed=seed, learning_starts=min(1000, max(1, steps // 10)),
                         start_along_route=start_along_route)
    results: dict = {"steps": steps, "start_along_route": start_along_route, "gaifo_steps": steps * GAIFO_STEP_FACTOR,
                     "rollouts": rollouts_per, "methods": methods}
    if "hallway" in worlds:
        results["hallway"] = hallway(methods, config, rollouts_per, cache_dir, out_path)
    if "road" in worlds:
        results["road"] = road(methods, config, rollouts_per, cache_dir)
    return save(out, results, markdown)


def markdown(r: dict) -> str:
    lines = [f"VOILA in simulation: Hausdorff distance (m) from the demonstrated path, mean of {r['rollouts']} rollouts from "
             f"randomised starts; VOILA: SAC for {r['steps']} environment steps; GAIfO: PPO for {r['gaifo_steps']}.", ""]
    expert = {"voila": "walker's phone (1.4 m)", "voila_no_mismatch": "robot camera", "voila_lidar": "robot camera",
              "gaifo": "walker's phone (1.4 m)", "gaifo_no_mismatch": "robot camera",
              "suboptimal": "zig-zag route", "random": "uniform random actions"}
    thesis = {"voila": "0.783", "voila_no_mismatch": "0.665", "voila_lidar": "0.487", "suboptimal": "0.806", "random": "1.192",
              "gaifo": "-", "gaifo_no_mismatch": "-"}
    if "hallway" in r:
        lines += ["Hallway patrol:", "", "| demonstration | policy | Hausdorff (m) | thesis (real hallway) | collisions | "
                  "reached the end | env steps | train min |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
        for m, e in r["hallway"].items():
            lines.append(f"| {expert[m]} | {m} | {e['hausdorff_m']:.3f} | {thesis[m]} | {e['collisions']}/{e['rollouts']} | "
                         f"{e.get('reached_end', '-')} | {e['env_steps']} | {e['train_minutes']:.1f} |")
    if "road" in r:
        methods = [m for m in r["methods"] if m in next(iter(r["road"]["tracks"].values()))]
        lines += ["", "Road tracks (1 and 2 trained on; Hausdorff m, collisions, rollouts passed):", "",
                  "| track | held out | " + " | ".join(methods) + " |", "| --- | --- | " + " | ".join("---" for _ in methods) + " |"]
        for t, e in r["road"]["tracks"].items():
            lines.append(f"| {t} | {'yes' if e['held_out'] else 'no'} | " + " | ".join(
                f"{e[m]['hausdorff_m']:.2f} ({e[m]['collisions']} coll., {e[m]['passed']}/{e[m]['rollouts']})" for m in methods) + " |")
    return "\n".join(lines) + "\n"
