"""Serving latency over loopback: ``/v1/plan`` for one client and for eight robots at 10 Hz, and a
robot's WebSocket stream with poses (cells reused), on the serving path the server chose at load.

    alignav bench serving --out bench/results/serving.json [--clients 8 --rate 10]

A real ``alignav serve`` process (uvicorn) gets a deployed model the way users make one, through the
API: a 16 s simulated collection run is uploaded, built, trained for a few epochs, ranked and deployed
(latency does not depend on how well the model was trained, only on its architecture). Frames are
real 640x480 simulator JPEGs. End-to-end times are measured by the client: request sent to answer
parsed. Each concurrent client is a robot (``robot=client-K``) that sends a frame every 1/rate s, or at once
when its last answer came late; ``/metrics`` is read every half second for the queue of waiting queries.
"""

from __future__ import annotations

import json
import tempfile
import threading
import time
from pathlib import Path

import httpx
import numpy as np
from tqdm import tqdm
from websockets.sync.client import connect

from alignav.bench.live import Server, auth, run_pipeline
from alignav.bench.planning import sample_drive
from alignav.bench.report import save
from alignav.store.machine import describe_machine

PLAN = "/v1/plan?goal_x=5.0&goal_y=0.5"
HEADERS = auth("robot") | {"content-type": "image/jpeg"}


def single_client(server: Server, frames: list[bytes], requests: int) -> dict:
    c = httpx.Client(base_url=server.url, timeout=30)
    for f in frames[:5]:
        c.post(PLAN, content=f, headers=HEADERS)  # warm-up
    times, server_ms = [], []
    for i in tqdm(range(requests), desc="1 client", unit="req"):
        t0 = time.perf_counter()
        r = c.post(PLAN, content=frames[i % len(frames)], headers=HEADERS)
        body = r.json()
        times.append((time.perf_counter() - t0) * 1000)
        server_ms.append(body["latency_ms"])
    c.close()
    return {"requests": requests, "p50_ms": float(np.median(times)), "p99_ms": float(np.percentile(times, 99)),
            "server_p50_ms": float(np.median(server_ms))}


def concurrent_clients(server: Server, frames: list[bytes], clients: int, rate_hz: float, seconds: float,
                       poses: list[tuple] | None = None) -> dict:
    """Each client sends at its own fixed rate (a frame every 1/rate s; a late request is sent at once).
    With ``poses``, each is a robot driving: the drive's consecutive frames from its own starting point,
    each with its odometry pose (``x``, ``y``, ``yaw``), so the server encodes only the ground it has not
    costed for that robot (back at the drive's start the pose jumps and it starts afresh). Without, every
    frame is encoded in full: the server's raw capacity."""
    times: list[float] = []
    errors: list[str] = []
    lock = threading.Lock()
    start = time.perf_counter() + 0.5

    def client(k: int) -> None:
        c = httpx.Client(base_url=server.url, timeout=30)
        n = int(seconds * rate_hz)
        for i in range(n):
            due = start + (i + k / clients) / rate_hz
            time.sleep(max(0.0, due - time.perf_counter()))
            t0 = time.perf_counter()
            j = (i + k * len(frames) // clients) % len(frames)
            query = f"{PLAN}&robot=client-{k}"
            if poses is not None:
                query += "&x={}&y={}&yaw={}".format(*poses[j])
            try:
                r = c.post(query, content=frames[j], headers=HEADERS)
                ok = r.status_code == 200
                msg = f"HTTP {r.status_code}"
            except httpx.HTTPError as err:
                ok, msg = False, err.__class__.__name__
            with lock:
                (times if ok else errors).append((time.perf_counter() - t0) * 1000 if ok else msg)
        c.close()
    threads = [threading.Thread(target=client, args=(k,)) for k in range(clients)]
    done = threading.Event()
    waiting: list[float] = []

    def watch_queue() -> None:
        with httpx.Client(base_url=server.url, timeout=10) as c:
            while not done.wait(0.5):
                waiting.append(metric(c.get("/metrics").text, "alignav_inference_waiting"))
    watcher = threading.Thread(target=watch_queue)
    watcher.start()
    for t in threads:
        t.start()
    for t in tqdm(threads, desc=f"{clients} clients x {rate_hz:g} Hz x {seconds:g} s"):
        t.join()
    done.set()
    watcher.join()
    return {"clients": clients, "rate_hz": rate_hz, "seconds": seconds, "requests": len(times) + len(errors),
            "p50_ms": float(np.median(times)), "p99_ms": float(np.percentile(times, 99)), "errors": len(errors),
            "error_kinds": sorted(set(errors)),
            "queue": {"max_waiting": max(waiting, default=0.0), "mean_waiting": float(np.mean(waiting or [0.0]))}}


def metric(text: str, name: str, labels: str = "") -> float:
    """One sample of a Prometheus text page, e.g. ``metric(page, "x_total", 'reason="a"')`` (0 when absent)."""
    key = f"{name}{{{labels}}}" if labels else name
    for line in text.splitlines():
        if line.startswith(key + " "):
            return float(line.rsplit(" ", 1)[1])
    return 0.0


def websocket_stream(server: Server, frames: list[bytes], poses: list[tuple]) -> dict:
    """A robot streaming a drive's frames with their poses once through, its next frame as soon as the last
    plan arrives: plans per second, the server's time per plan and the cells encoded (the rest reused)."""
    url = server.url.replace("http", "ws") + f"/v1/stream?robot=bench&token={auth('robot')['Authorization'][7:]}"
    server_ms, encoded = [], []
    with connect(url, max_size=None) as ws:
        def plan(i: int) -> dict:
            ws.send(json.dumps({"goal_x": 5.0, "goal_y": 0.5, "stamp": float(i), "pose": list(poses[i])}))
            ws.send(frames[i])
            msg = json.loads(ws.recv(30))
            if msg["type"] != "plan":
                raise RuntimeError(f"stream answered {msg}")
            return msg
        t0 = time.perf_counter()
        for i in range(len(frames)):
            msg = plan(i)
            server_ms.append(msg["latency_ms"])
            encoded.append(msg["cells_encoded"])
        fps = len(frames) / (time.perf_counter() - t0)
    return {"frames": len(frames), "plans_per_s": fps, "server_p50_ms": float(np.median(server_ms)),
            "server_p99_ms": float(np.percentile(server_ms, 99)), "mean_cells_encoded": float(np.mean(encoded)),
            "cells_in_view": int(msg["cells_in_view"])}


def main(out: str, seconds: float = 60.0, clients: int = 8, rate_hz: float = 10.0, requests: int = 300) -> int:
    from alignav.sim.record import record
    from alignav.sim.worlds import load_world
    with tempfile.TemporaryDirectory(prefix="alignav-serving-") as tmp:
        tmp = Path(tmp)
        record(load_world("collection"), 16.0, 3, tmp / "run.mcap")
        frames, _, poses = sample_drive(150)  # 15 s of driving at 10 Hz
        server = Server(tmp / "data", workers=1)
        try:
            print("deploying a model through the API (upload, dataset, 3 epochs, ranking, deployment)")
            # The distilled encoder serves, as after a full training: 3 epochs distil short of the 0.98 cosine
            # a kept student needs, and the model would serve the 3.5 times dearer trained encoder instead.
            # (Speed does not depend on what the weights learned.)
            run_pipeline(server, tmp / "run.mcap", epochs=3, config={"distill_min_cosine": -1.0})
            result = {"single": single_client(server, frames, requests),
                      "concurrent": concurrent_clients(server, frames, clients, rate_hz, seconds, poses),
                      "concurrent_without_pose": concurrent_clients(server, frames, clients, rate_hz, seconds),
                      "stream": websocket_stream(server, frames, poses)}
            page = server.client.get("/metrics").text
            result["served_path"] = next((line.split('path="')[1].split('"')[0] for line in page.splitlines()
                                          if line.startswith("alignav_encoder_serving{")), None)
            result["dropped"] = {reason: metric(page, "alignav_inference_dropped_total", f'reason="{reason}"')
                                 for reason in ("superseded", "overloaded")}
            result |= {"machine": describe_machine(),
                      "frame": {"width": 640, "height": 480, "mean_jpeg_bytes": int(np.mean([len(f) for f in frames]))}}
        finally:
            server.stop()
    return save(out, result, markdown)


def _concurrent_row(c: dict, what: str) -> str:
    return (f"| `/v1/plan`, {c['clients']} robots x {c['rate_hz']:g} Hz x {c['seconds']:g} s, {what}: p50 / p99 | "
            f"{c['p50_ms']:.1f} / {c['p99_ms']:.1f} ms ({c['requests']} requests, {c['errors']} errors; "
            f"at most {c['queue']['max_waiting']:.0f} queries waiting) |\n")


def markdown(r: dict) -> str:
    s, w, m = r["single"], r["stream"], r["machine"]
    rows = _concurrent_row(r["concurrent"], "each with its pose (cells reused)")
    if r.get("concurrent_without_pose"):
        rows += _concurrent_row(r["concurrent_without_pose"], "no pose (every cell encoded)")
    return (f"Machine: {m['cpu_model']}, {m['cores']} cores, {' '.join(m['vector_extensions'])}; the encoder served as "
            f"{r['served_path']} (chosen by the server at load).\n\n"
            "| figure | value |\n| --- | --- |\n"
            f"| `/v1/plan`, 1 client, no pose: p50 / p99 end to end | {s['p50_ms']:.1f} / {s['p99_ms']:.1f} ms "
            f"({s['requests']} requests; server-side p50 {s['server_p50_ms']:.1f} ms) |\n" + rows +
            f"| WebSocket stream with poses (1 robot, closed loop, a {w['frames']}-frame drive once) | "
            f"{w['plans_per_s']:.1f} plans/s; server-side p50 / p99 {w['server_p50_ms']:.1f} / {w['server_p99_ms']:.1f} ms; "
            f"{w['mean_cells_encoded']:.1f} of {w['cells_in_view']} cells encoded a frame on average |\n"
            f"| queries dropped (superseded / refused) | {r['dropped']['superseded']:.0f} / "
            f"{r['dropped']['overloaded']:.0f} |\n")
