"""Which local features VOILA's reward should match with: match density against distance, measured.

    alignav bench voila-features --out bench/results/voila_features.json [--world hallway_patrol] [--spots 40]

At spots along a world's route, the walker's phone view (1.4 m up, with its gait; through an MP4, as a
demonstration reaches training) is paired with the
robot's view (VOILA's 0.3 m camera, a little off the route and turned, as a learner would be) from the
same spot and from 1, 2 and 5 m further along the route. Per detector (SIFT, ORB, AKAZE): the match
density d(robot view, phone view) at each distance (a good reward is high at 0 m and falls with
distance), the retrieval error (the robot view's nearest demo frame by linear search over a walker
demonstration of the whole route, in metres along the route) and the time one detection and one match take.

Then the reward as an episode sees it: a driver steered along the route by its true pose (evaluation
only), against the walker's demo and the robot's own, with the thesis's retrieval (the best of the
window) and with the earliest frame within 80 % of the best (``RewardSettings.advance_margin``): how far
the retrieved frame's place lies from the driver (median, and at the end), and how often a step has
fewer than 10 matches (what ends an episode).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from alignav.bench.report import save
from alignav.models.geometry import rotation_rpy, transform
from alignav.models.voila import DETECTORS, count_matches, detect, make_detector, match_density
from alignav.sim.demonstrate import demo_poses, phone_camera, render_demo, route_path, voila_camera
from alignav.sim.scene import Scene
from alignav.sim.worlds import load_world

log = logging.getLogger(__name__)
DISTANCES_M = (0.0, 1.0, 2.0, 5.0)


def robot_views(scene: Scene, path: np.ndarray, arc: np.ndarray, spots: np.ndarray, rng: np.random.Generator) -> dict:
    """The robot camera's views at each spot's route point moved on by each distance, off the route by up to
    0.3 m and turned by up to 10 degrees; and the arc length (m) each was taken at."""
    camera = voila_camera()
    views: dict[float, list[np.ndarray]] = {d: [] for d in DISTANCES_M}
    where: dict[float, list[float]] = {d: [] for d in DISTANCES_M}
    for s in spots:
        for d in DISTANCES_M:
            k = int(np.clip(np.searchsorted(arc, arc[s] + d), 0, len(path) - 2))
            tangent = path[k + 1] - path[k]
            yaw = float(np.arctan2(tangent[1], tangent[0]))
            normal = np.array([-np.sin(yaw), np.cos(yaw)])
            xy = path[k] + normal * rng.uniform(-0.3, 0.3)
            pose = transform(rotation_rpy(0, 0, yaw + np.radians(rng.uniform(-10, 10))), [xy[0], xy[1], 0.0])
            views[d].append(scene.render(camera, pose))
            where[d].append(float(arc[k]))
    return {"views": views, "arc": where}


def main(out: str, world: str = "hallway_patrol", spots: int = 40, seed: int = 0, renderer: str = "tiny") -> int:
    spec = load_world(world)
    rng = np.random.default_rng(seed)
    path = route_path(spec)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    poses = demo_poses(spec, "walker", seed)
    with Scene(spec, seed=seed, renderer=renderer) as scene:
        demo = through_video(list(render_demo(scene, "walker", poses, phone_camera())))
        # The demo frame nearest each spot stands for "the phone's view from the same spot".
        usable = np.flatnonzero(arc < arc[-1] - max(DISTANCES_M) - 0.5)
        chosen = np.sort(rng.choice(usable, size=min(spots, len(usable)), replace=False))
        robot = robot_views(scene, path, arc, chosen, rng)
    demo_arc = np.array([arc[np.argmin(np.linalg.norm(path - p[1:3], axis=1))] for p in poses])
    spot_frame = [int(np.argmin(np.abs(demo_arc - arc[s]))) for s in chosen]
    results = {"world": spec.name, "spots": len(chosen), "demo_frames": len(demo), "distances_m": list(DISTANCES_M),
               "detectors": {}}
    for name in DETECTORS:
        det = make_detector(name)
        t0 = time.perf_counter()
        demo_f = [detect(det, f) for f in demo]
        detect_ms = (time.perf_counter() - t0) / len(demo) * 1000
        entry: dict = {"keypoints_demo_median": float(np.median([len(f) for f in demo_f])), "density": {}}
        robot_f = {d: [detect(det, v) for v in robot["views"][d]] for d in DISTANCES_M}
        entry["keypoints_robot_median"] = float(np.median([len(f) for f in robot_f[0.0]]))
        for d in DISTANCES_M:
            dens = [match_density(robot_f[d][i], demo_f[spot_frame[i]]) for i in range(len(chosen))]
            entry["density"][str(d)] = {"mean": float(np.mean(dens)), "median": float(np.median(dens))}
        t0 = time.perf_counter()
        errors = []
        for i, f in enumerate(robot_f[0.0]):
            counts = [count_matches(f, g) for g in demo_f]
            errors.append(abs(float(demo_arc[int(np.argmax(counts))]) - robot["arc"][0.0][i]))
        match_ms = (time.perf_counter() - t0) / (len(chosen) * len(demo_f)) * 1000
        near, far = entry["density"]["0.0"]["mean"], entry["density"][str(max(DISTANCES_M))]["mean"]
        entry |= {"retrieval_error_m_median": float(np.median(errors)), "retrieval_within_1m": float(np.mean(np.array(errors) <= 1.0)),
                  "contrast_0_vs_5m": float(near / far) if far > 0 else float("inf"),
                  "detect_ms": detect_ms, "match_ms": match_ms}
        results["detectors"][name] = entry
        log.info("%-6s density %s  retrieval median %.2f m  %.1f ms detect, %.2f ms match", name,
                 " ".join(f"{d:g}m {entry['density'][str(d)]['mean']:.3f}" for d in DISTANCES_M),
                 entry["retrieval_error_m_median"], detect_ms, match_ms)
    best = max(results["detectors"], key=lambda n: (results["detectors"][n]["retrieval_within_1m"],
                                                    results["detectors"][n]["contrast_0_vs_5m"]))
    results["chosen"] = best
    results["driver"] = {f"{agent}, {retrieval_name(margin, tie_sd)}": drive_route(spec, agent, margin, seed, tie_sd)
                         for agent in ("walker", "robot") for margin, tie_sd in RETRIEVAL_RULES}
    plot_curves(results, Path(out).with_suffix(".png"))
    return save(out, results, markdown)


def through_video(frames: list[np.ndarray]) -> list[np.ndarray]:
    """The frames as a demonstration reaches training: written as an MP4 and read back, so the features are
    measured on what training matches against (compressed), not on the renderer's raw output."""
    import tempfile

    from alignav.store.demos import read_demo_frames, write_demo_video
    with tempfile.TemporaryDirectory() as tmp:
        return read_demo_frames(write_demo_video(Path(tmp) / "demo.mp4", frames))


RETRIEVAL_RULES = ((1.0, 0.0), (0.8, 0.0), (1.0, 1.0), (1.0, 2.0))  # (margin, tie_sd): the argmax, 80 %, 1 and 2 Poisson sd


def retrieval_name(margin: float, tie_sd: float) -> str:
    return f"margin {margin:g}" + (f", ties within {tie_sd:g} sd" if tie_sd else "")


def drive_route(spec, agent: str, margin: float, seed: int, tie_sd: float = 0.0) -> dict:
    """A driver steered along the route by its true pose through VOILA's environment, the reward's retrieval
    followed: the distance (m, along the route) between the retrieved demo frame's place and the driver's."""
    from alignav.models.voila import RewardSettings
    from alignav.sim.voila_env import VoilaEnv
    from alignav.workers.voila import demo_features
    path = route_path(spec)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    poses = demo_poses(spec, agent, seed)
    with Scene(spec, seed=seed, renderer="tiny") as scene:
        demo = through_video(list(render_demo(scene, agent, poses)))
    demo_arc = np.array([arc[np.argmin(np.linalg.norm(path - p[1:3], axis=1))] for p in poses])
    env = VoilaEnv(spec, demo_features(demo), reward=RewardSettings(min_matches=0, advance_margin=margin,
                                                                       advance_tie_sd=tie_sd), seed=seed)
    matches, lag = [], []
    try:
        _, info = env.reset(seed=seed)
        for _ in range(int(arc[-1] / 0.06) + 100):
            x, y, yaw = info["pose"]
            i = int(np.argmin(np.linalg.norm(path - [x, y], axis=1)))
            target = path[min(i + 40, len(path) - 1)]
            err = (np.arctan2(target[1] - y, target[0] - x) - yaw + np.pi) % (2 * np.pi) - np.pi
            action = [np.clip((np.clip(err / 0.6, -1, 1) - env.control.steer) / 0.25, -1, 1),
                      np.clip((0.75 - env.control.throttle) / 0.25, -1, 1)]
            _, _, done, truncated, info = env.step(action)
            matches.append(info["matches"])
            lag.append(float(demo_arc[info["frame"]] - arc[int(np.argmin(np.linalg.norm(path - info["pose"][:2], axis=1)))]))
            if done or truncated or i >= len(path) - 5:
                break
    finally:
        env.close()
    m = np.array(matches)
    return {"steps": len(m), "matches_p10": float(np.percentile(m, 10)), "matches_median": float(np.median(m)),
            "share_below_10": float(np.mean(m < 10)), "lead_m_median": float(np.median(lag)), "lead_m_end": lag[-1]}


def plot_curves(r: dict, out: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    for name, e in r["detectors"].items():
        ax.plot(r["distances_m"], [e["density"][str(d)]["mean"] for d in r["distances_m"]], marker="o", label=name)
    ax.set_xlabel("robot view's distance from the phone's spot along the route (m)")
    ax.set_ylabel("match density d(robot, phone)")
    ax.set_title(f"{r['world']}: {r['spots']} spots, walker demo vs robot camera", fontsize=9)
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)


def markdown(r: dict) -> str:
    ds = r["distances_m"]
    lines = [f"Match density between VOILA's robot camera (0.3 m) and the walker's phone (1.4 m, gait) in {r['world']}, "
             f"{r['spots']} spots; retrieval over a {r['demo_frames']}-frame walker demo of the route. Chosen: "
             f"**{r['chosen']}** (most retrievals within 1 m, then the largest fall of density from 0 to 5 m).", "",
             "| detector | " + " | ".join(f"d at {d:g} m" for d in ds) + " | 0 m / 5 m | retrieval error median (m) "
             "| retrieved within 1 m | keypoints (demo, robot) | detect ms | match ms |",
             "| --- | " + " | ".join("---" for _ in ds) + " | --- | --- | --- | --- | --- | --- |"]
    for n, e in r["detectors"].items():
        lines.append(f"| {n} | " + " | ".join(f"{e['density'][str(d)]['mean']:.3f}" for d in ds) +
                     f" | {e['contrast_0_vs_5m']:.2f} | {e['retrieval_error_m_median']:.2f} | {e['retrieval_within_1m']:.2f} | "
                     f"{e['keypoints_demo_median']:.0f}, {e['keypoints_robot_median']:.0f} | {e['detect_ms']:.1f} | {e['match_ms']:.2f} |")
    if "driver" in r:
        lines += ["", "A driver on the demonstrated route (true pose), the reward's retrieval followed: how far the retrieved "
                  "frame's place runs ahead of the driver (m along the route; negative: behind) and the matches per step.", "",
                  "| demo, retrieval margin | steps | retrieved lead median (m) | lead at the end (m) | matches p10 / median "
                  "| steps below 10 matches |", "| --- | --- | --- | --- | --- | --- |"]
        for name, d in r["driver"].items():
            lines.append(f"| {name} | {d['steps']} | {d['lead_m_median']:.2f} | {d['lead_m_end']:.2f} | "
                         f"{d['matches_p10']:.0f} / {d['matches_median']:.0f} | {d['share_below_10']:.2f} |")
    return "\n".join(lines) + "\n"
