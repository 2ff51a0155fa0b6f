"""Planning-step speed: one step from a 640x480 JPEG to a command, beside this CPU's limit.

    alignav bench planning --out bench/results/planning.json

A step = JPEG decode, bird's-eye view and patch slicing, visual encoder (int8, as served; float32 beside it)
and utility on every seen costmap cell in one batch, 31 arcs scored against the costs and a laser scan,
and the command: ``models.costmodel.plan_frame``, the function the server and the simulator call. Frames
are real simulator JPEGs from a drive through ``trail_narrow``. Reports p50 and p99 over the frames,
the step's floating-point operations (counted by torch's FlopCounterMode for the networks, plus the
arc scoring), and the machine's measured 2048 x 2048 float32 matrix-product rate.
"""

from __future__ import annotations

import time

import cv2
import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from alignav.bench.report import save
from alignav.models.costmap import CostmapProjector, CostmapSpec
from alignav.models.costmodel import TerrainCostModel, plan_frame
from alignav.models.encoders import VISUAL_ARCH, VisualEncoder, count_parameters, prepare_patches
from alignav.models.planner import PlannerSettings, scan_to_points
from alignav.models.utility import UtilityMLP
from alignav.sim.robot import HuskyRobot, laser_angles
from alignav.sim.scene import Scene
from alignav.sim.worlds import load_world


def matmul_gflops(n: int = 2048, repeats: int = 10) -> float:
    a, b = torch.randn(n, n), torch.randn(n, n)
    a @ b
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        a @ b
        times.append(time.perf_counter() - t0)
    return float(2 * n ** 3 / np.median(times) / 1e9)


def sample_frames(n: int = 40) -> tuple[list[bytes], list[np.ndarray]]:
    spec = load_world("trail_narrow")
    jpegs, scans = [], []
    with Scene(spec, seed=0, renderer="auto") as scene:
        robot = HuskyRobot(scene, (1.2, 2.1), 0.0, np.random.default_rng(0))
        robot.command(0.6, 0.1)
        for _ in range(n):
            for _ in range(40):
                robot.step()
            ok, buf = cv2.imencode(".jpg", cv2.cvtColor(robot.render(), cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 90])
            jpegs.append(buf.tobytes())
            scans.append(robot.scan())
    return jpegs, scans


def main(out: str, frames: int = 40) -> int:
    torch.set_num_threads(2)
    from alignav.sim.robot import husky_camera
    camera = husky_camera()
    spec = CostmapSpec()
    projector = CostmapProjector(camera, spec)
    settings = PlannerSettings()
    angles = laser_angles()
    jpegs, scans = sample_frames(frames)
    images = [cv2.cvtColor(cv2.imdecode(np.frombuffer(j, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
              for j in jpegs[:3]]
    calibration = np.concatenate([projector.patches(im)[0] for im in images])
    # Untrained weights: the step's cost does not depend on what the networks learned.
    torch.manual_seed(0)
    visual, utility = VisualEncoder().eval(), UtilityMLP().eval()
    models = {"int8": TerrainCostModel(visual, utility, (0.2, 1.0), calibration),
              "float32": TerrainCostModel(visual, utility, (0.2, 1.0))}

    def step(jpeg: bytes, scan: np.ndarray, model: TerrainCostModel):
        img = cv2.cvtColor(cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        return plan_frame(img, np.array([6.0, 0.0]), scan_to_points(scan, angles), model, projector, settings)

    timings = {}
    for name, model in models.items():
        for j, s in zip(jpegs[:3], scans[:3]):
            step(j, s, model)  # warm-up
        times = []
        for j, s in zip(jpegs, scans):
            t0 = time.perf_counter()
            step(j, s, model)
            times.append((time.perf_counter() - t0) * 1000)
        timings[name] = times
    times = timings["int8"]
    patches = projector.patches(np.zeros((camera.height, camera.width, 3), np.uint8))[0]
    with FlopCounterMode(display=False) as counter, torch.no_grad():
        utility(visual(prepare_patches(patches)))  # float32-equivalent operations (int8 runs the same ones)
    net_flops = counter.get_total_flops()
    k, n, m = settings.n_arcs, settings.n_points, len(angles)
    arc_flops = 3 * k * n * m * 3  # point-to-obstacle distances (sub, square, add) per arc point and beam
    result = {"p50_ms": float(np.median(times)), "p99_ms": float(np.percentile(times, 99)),
              "float32_p50_ms": float(np.median(timings["float32"])),
              "float32_p99_ms": float(np.percentile(timings["float32"], 99)),
              "flops_per_step": int(net_flops + arc_flops), "network_flops": int(net_flops), "patches": int(len(patches)),
              "arcs": k, "frames": len(times), "cpu_gflops": matmul_gflops(),
              "visual_encoder": {"arch": VISUAL_ARCH, "parameters": count_parameters(visual), "served_as": "int8"},
              "costmap": {"resolution_m": spec.resolution_m, "x_range_m": spec.x_range_m, "y_range_m": spec.y_range_m}}
    result["limit_ms_at_matmul_rate"] = result["flops_per_step"] / (result["cpu_gflops"] * 1e9) * 1000
    return save(out, result, markdown)


def markdown(r: dict) -> str:
    return ("| figure | value |\n| --- | --- |\n"
            f"| planning step p50 / p99 | {r['p50_ms']:.1f} / {r['p99_ms']:.1f} ms ({r['frames']} JPEG frames, {r['arcs']} arcs, "
            f"{r['patches']} patches) |\n"
            f"| same step, encoder in float32 (BatchNorm folded) | {r['float32_p50_ms']:.1f} / {r['float32_p99_ms']:.1f} ms |\n"
            f"| visual encoder | {r['visual_encoder']['arch']}, {r['visual_encoder']['parameters'] / 1e3:.0f} k parameters, "
            f"served as int8 |\n"
            f"| operations per step (float32-equivalent) | {r['flops_per_step'] / 1e9:.2f} GFLOP |\n"
            f"| 2048x2048 matmul rate | {r['cpu_gflops']:.0f} GFLOP/s |\n"
            f"| step at the float32 matmul rate | {r['limit_ms_at_matmul_rate']:.1f} ms |\n")
