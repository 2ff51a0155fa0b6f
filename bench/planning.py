"""Planning-step speed on this machine: every way of serving the encoder side by side, the path the server
would choose, a single frame against a stream of consecutive frames, beside this CPU's limit.

    alignav bench planning --out bench/results/planning.json [--arch A] [--compare-arch B]

A step = JPEG decode, bird's-eye view and patch slicing, visual encoder and utility on the costmap cells
in one batch, 31 arcs scored against the costs and a laser scan, and the command:
``models.costmodel.plan_frame``, the function the server and the simulator call. Frames are real
simulator JPEGs of a drive through ``trail_narrow`` at 10 Hz, with the odometry pose of each.

- ``paths``: the single-frame step (all 86 cells in view encoded) for each serving path this machine
  offers (float32, int8 per torch engine, ONNX Runtime), with the encoder alone on 86 patches and its
  median cosine to float32; ``served_path`` is the one ``choose_serving`` picks, as the server does at load,
  and ``p50_ms`` / ``p99_ms`` are its step.
- ``streamed``: the served path on the same frames in order, as ``/v1/stream`` plans them when the robot
  sends its pose: only cells newly in view, or seen much nearer, are encoded (``models.costmap.StreamCellCosts``).
- ``undistilled``: the single-frame step with the encoder training makes before it is distilled into the
  served one (``models/distill.py``), on that encoder's own fastest path: what distillation buys.
- ``machine``: the CPU, its vector extensions, torch's CPU capability and quantised engines.
- the step's floating-point operations in the networks (torch's FlopCounterMode; the arc scoring, a k-d tree
  query, is a few hundred thousand more)
  and the machine's 2048 x 2048 float32 matrix-product rate.
"""

from __future__ import annotations

import logging
import time

import cv2
import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from alignav.bench.report import save
from alignav.models.config import SERVE_ARCH, VISUAL_ARCH
from alignav.models.costmap import CostmapProjector, CostmapSpec, StreamCellCosts
from alignav.models.costmodel import TerrainCostModel, plan_frame
from alignav.models.encoders import VisualEncoder, count_parameters, prepare_patches
from alignav.models.planner import PlannerSettings, scan_to_points
from alignav.models.serving import available_paths, choose_serving
from alignav.models.utility import UtilityMLP
from alignav.sim.robot import HuskyRobot, laser_angles
from alignav.sim.scene import Scene
from alignav.sim.worlds import load_world
from alignav.store.machine import describe_machine

log = logging.getLogger(__name__)


def matmul_gflops(n: int = 2048, repeats: int = 10) -> float:
    a, b = torch.randn(n, n), torch.randn(n, n)
    a @ b
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        a @ b
        times.append(time.perf_counter() - t0)
    return float(2 * n ** 3 / np.median(times) / 1e9)


def sample_drive(n: int = 40) -> tuple[list[bytes], list[np.ndarray], list[tuple[float, float, float]]]:
    """``n`` consecutive frames of a drive at 10 Hz (0.6 m/s on a gentle left curve): JPEGs, laser scans and
    the odometry pose each was taken at."""
    spec = load_world("trail_narrow")
    jpegs, scans, poses = [], [], []
    with Scene(spec, seed=0, renderer="auto") as scene:
        robot = HuskyRobot(scene, (1.2, 2.1), 0.0, np.random.default_rng(0))
        robot.command(0.6, 0.1)
        steps = int(round(0.1 / robot.dt))
        for _ in range(n):
            for _ in range(steps):
                robot.step()
            ok, buf = cv2.imencode(".jpg", cv2.cvtColor(robot.render(), cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 90])
            jpegs.append(buf.tobytes())
            scans.append(robot.scan())
            poses.append(tuple(float(v) for v in robot.odom_pose))
    return jpegs, scans, poses


def sample_frames(n: int = 40) -> tuple[list[bytes], list[np.ndarray]]:
    """The JPEGs and laser scans of ``sample_drive``."""
    jpegs, scans, _ = sample_drive(n)
    return jpegs, scans


def _stats(times_ms: list[float]) -> dict:
    return {"p50_ms": float(np.median(times_ms)), "p99_ms": float(np.percentile(times_ms, 99))}


def main(out: str, frames: int = 40, arch: str = SERVE_ARCH, compare_arch: str | None = VISUAL_ARCH) -> int:
    """``arch``: the encoder timed on every serving path (the one a trained model serves); ``compare_arch``:
    one timed on its chosen path only, beside it (the encoder training makes before distillation)."""
    torch.set_num_threads(2)
    from alignav.sim.robot import husky_camera
    camera = husky_camera()
    spec = CostmapSpec()
    projector = CostmapProjector(camera, spec)
    settings = PlannerSettings()
    angles = laser_angles()
    jpegs, scans, poses = sample_drive(frames)
    images = [cv2.cvtColor(cv2.imdecode(np.frombuffer(j, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
              for j in jpegs[::max(1, len(jpegs) // 4)]]
    calibration = np.concatenate([projector.patches(im)[0] for im in images])
    # Untrained weights: the step's time does not depend on what the networks learned.
    torch.manual_seed(0)
    utility = UtilityMLP().eval()

    def step(i: int, model: TerrainCostModel, stream: StreamCellCosts | None = None) -> int:
        """The step on frame i; returns how many cells it encoded."""
        img = cv2.cvtColor(cv2.imdecode(np.frombuffer(jpegs[i], np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        return plan_frame(img, np.array([6.0, 0.0]), scan_to_points(scans[i], angles), model, projector, settings,
                   stream, poses[i] if stream is not None else None, owner="bench")[2]

    def single_frame(visual: VisualEncoder, names: list[str]) -> dict[str, dict]:
        """The single-frame step (every cell encoded) on each of the serving paths ``names``."""
        paths: dict[str, dict] = {}
        for name in names:
            try:
                model = TerrainCostModel(visual, utility, (0.2, 1.0), calibration, serving=name)
            except Exception as err:  # a path this machine lists but cannot build: reported, not fatal
                paths[name] = {"error": f"{type(err).__name__}: {err}"}
                continue
            for i in range(3):
                step(i, model)  # warm-up
            times = []
            for i in range(len(jpegs)):
                t0 = time.perf_counter()
                step(i, model)
                times.append((time.perf_counter() - t0) * 1000)
            paths[name] = _stats(times)
        return paths

    visual = VisualEncoder(arch=arch).eval()
    log.info("measuring the serving paths as the server does at load")
    _, report = choose_serving(visual, calibration, check_all=True)
    log.info("served: %s (%s)", report.chosen, report.reason)
    paths = single_frame(visual, available_paths())
    for m in report.paths:
        if "error" not in paths[m.name]:
            paths[m.name] |= {"encoder_p50_ms": m.p50_ms, "cosine": m.cosine, "note": m.note}
            log.info("%-20s step p50 %.1f ms (encoder %.1f ms on %d patches)", m.name, paths[m.name]["p50_ms"],
                     m.p50_ms or float("nan"), report.batch)
    compared = None
    if compare_arch is not None and compare_arch != arch:
        other = VisualEncoder(arch=compare_arch).eval()
        _, other_report = choose_serving(other, calibration)
        compared = {"arch": compare_arch, "served_path": other_report.chosen,
                    "mflop_per_patch": network_flops(other, utility, projector, camera) / len(projector.visible_index) / 1e6}
        compared |= single_frame(other, [other_report.chosen])[other_report.chosen]
    served = TerrainCostModel(visual, utility, (0.2, 1.0), calibration, serving=report.chosen)
    stream, streamed, encoded = StreamCellCosts(), [], []
    for i in range(len(jpegs)):
        t0 = time.perf_counter()
        n = step(i, served, stream)
        streamed.append((time.perf_counter() - t0) * 1000)
        encoded.append(n)
    net_flops = network_flops(visual, utility, projector, camera)
    patches = len(projector.visible_index)
    k = settings.n_arcs
    result = {**{key: paths[report.chosen][key] for key in ("p50_ms", "p99_ms")}, "served_path": report.chosen,
              "served_reason": report.reason, "paths": paths,
              "float32_p50_ms": paths["float32"]["p50_ms"], "float32_p99_ms": paths["float32"]["p99_ms"],
              "streamed": _stats(streamed) | {"mean_cells_encoded": float(np.mean(encoded)),
                                              "median_cells_encoded": float(np.median(encoded)),
                                              "cells_in_view": int(patches), "frames": len(streamed)},
              "machine": describe_machine(),
              "flops_per_step": int(net_flops), "network_flops": int(net_flops), "patches": int(patches),
              "arcs": k, "frames": len(jpegs), "cpu_gflops": matmul_gflops(),
              "visual_encoder": {"arch": arch, "parameters": count_parameters(visual), "served_as": report.chosen,
                                 "mflop_per_patch": net_flops / patches / 1e6},
              "undistilled": compared}
    result["limit_ms_at_matmul_rate"] = result["flops_per_step"] / (result["cpu_gflops"] * 1e9) * 1000
    return save(out, result, markdown)


def network_flops(visual: VisualEncoder, utility: UtilityMLP, projector: CostmapProjector, camera) -> int:
    """Float32-equivalent operations of the encoder and utility on one frame's cells (int8 runs the same ones)."""
    patches = projector.patches(np.zeros((camera.height, camera.width, 3), np.uint8))[0]
    with FlopCounterMode(display=False) as counter, torch.no_grad():
        utility(visual(prepare_patches(patches)))
    return int(counter.get_total_flops())


def markdown(r: dict) -> str:
    mach = r["machine"]
    s = r["streamed"]
    lines = [f"Machine: {mach['cpu_model']}, {mach['cores']} cores, {' '.join(mach['vector_extensions'])}; "
             f"torch CPU capability {mach.get('torch_cpu_capability')}, 2048x2048 matmul {r['cpu_gflops']:.0f} GFLOP/s.",
             f"Visual encoder {r['visual_encoder']['arch']} ({r['visual_encoder']['parameters'] / 1e3:.0f} k parameters, "
             f"{r['visual_encoder']['mflop_per_patch']:.0f} MFLOP a patch); {r['frames']} frames of a 10 Hz drive, "
             f"{r['arcs']} arcs, {r['patches']} cells in view.", "",
             "| serving path | step p50 / p99 (ms) | encoder on 86 patches p50 (ms) | median cosine to float32 | serves? |",
             "| --- | --- | --- | --- | --- |"]
    for name, p in r["paths"].items():
        if "error" in p:
            lines.append(f"| {name} | - | - | - | cannot build: {p['error'][:80]} |")
            continue
        serves = "**chosen**" if name == r["served_path"] else (p["note"] or "slower")
        cosine = f"{p['cosine']:.5f}" if p["cosine"] is not None else "-"
        lines.append(f"| {name} | {p['p50_ms']:.1f} / {p['p99_ms']:.1f} | {p['encoder_p50_ms']:.1f} | {cosine} | {serves} |")
    lines += ["", "| figure | value |", "| --- | --- |",
              f"| planning step, single frame, served path ({r['served_path']}) p50 / p99 | "
              f"{r['p50_ms']:.1f} / {r['p99_ms']:.1f} ms |",
              f"| planning step, streamed (cells reused) p50 / p99 | {s['p50_ms']:.1f} / {s['p99_ms']:.1f} ms "
              f"({s['median_cells_encoded']:.0f} cells encoded at the median frame, {s['mean_cells_encoded']:.1f} on "
              f"average, of {s['cells_in_view']}) |",
              *([f"| the same step with the encoder before distillation ({u['arch']}, {u['mflop_per_patch']:.0f} MFLOP "
                 f"a patch, {u['served_path']}) p50 / p99 | {u['p50_ms']:.1f} / {u['p99_ms']:.1f} ms |"]
                if (u := r.get("undistilled")) else []),
              f"| operations per step in the networks (float32-equivalent) | {r['flops_per_step'] / 1e9:.2f} GFLOP |",
              f"| step at the float32 matmul rate | {r['limit_ms_at_matmul_rate']:.1f} ms |"]
    return "\n".join(lines) + "\n"
