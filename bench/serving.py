"""Serving latency over loopback: ``/v1/plan`` for one client and for four clients at 10 Hz, and WebSocket plans/s.

    alignav bench serving --out bench/results/serving.json

A real ``alignav serve`` process (uvicorn) gets a deployed model the way users make one, through the
API: a 16 s simulated collection run is uploaded, built, trained for a few epochs, ranked and deployed
(latency does not depend on how well the model was trained, only on its architecture). Frames are
real 640x480 simulator JPEGs. End-to-end times are measured by the client: request sent to answer
parsed.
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
from alignav.bench.planning import sample_frames
from alignav.bench.report import save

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


def concurrent_clients(server: Server, frames: list[bytes], clients: int, rate_hz: float, seconds: float) -> dict:
    """Each client sends at its own fixed rate (a frame every 1/rate s; a late request is sent at once)."""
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
            try:
                r = c.post(PLAN, content=frames[(i + k) % len(frames)], headers=HEADERS)
                ok = r.status_code == 200
                msg = f"HTTP {r.status_code}"
            except httpx.HTTPError as err:
                ok, msg = False, err.__class__.__name__
            with lock:
                (times if ok else errors).append((time.perf_counter() - t0) * 1000 if ok else msg)
        c.close()
    threads = [threading.Thread(target=client, args=(k,)) for k in range(clients)]
    for t in threads:
        t.start()
    for t in tqdm(threads, desc=f"{clients} clients x {rate_hz:g} Hz x {seconds:g} s"):
        t.join()
    return {"clients": clients, "rate_hz": rate_hz, "seconds": seconds, "requests": len(times) + len(errors),
            "p50_ms": float(np.median(times)), "p99_ms": float(np.percentile(times, 99)), "errors": len(errors),
            "error_kinds": sorted(set(errors))}


def websocket_fps(server: Server, frames: list[bytes], seconds: float) -> float:
    """Plans per second for one robot that sends its next frame as soon as the last plan arrives."""
    url = server.url.replace("http", "ws") + f"/v1/stream?token={auth('robot')['Authorization'][7:]}"
    with connect(url, max_size=None) as ws:
        ws.send(json.dumps({"goal_x": 5.0, "goal_y": 0.5, "stamp": 0.0}))
        ws.send(frames[0])
        ws.recv(30)
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            ws.send(frames[n % len(frames)])
            msg = json.loads(ws.recv(30))
            if msg["type"] != "plan":
                raise RuntimeError(f"stream answered {msg}")
            n += 1
        return n / (time.perf_counter() - t0)


def main(out: str, seconds: float = 60.0, clients: int = 4, rate_hz: float = 10.0, requests: int = 300) -> int:
    from alignav.sim.record import record
    from alignav.sim.worlds import load_world
    with tempfile.TemporaryDirectory(prefix="alignav-serving-") as tmp:
        tmp = Path(tmp)
        record(load_world("collection"), 16.0, 3, tmp / "run.mcap")
        frames = sample_frames(40)[0]
        server = Server(tmp / "data", workers=1)
        try:
            print("deploying a model through the API (upload, dataset, 3 epochs, ranking, deployment)")
            run_pipeline(server, tmp / "run.mcap", epochs=3)
            result = {"single": single_client(server, frames, requests),
                      "concurrent": concurrent_clients(server, frames, clients, rate_hz, seconds),
                      "ws_fps": websocket_fps(server, frames, 15.0),
                      "frame": {"width": 640, "height": 480, "mean_jpeg_bytes": int(np.mean([len(f) for f in frames]))}}
        finally:
            server.stop()
    return save(out, result, markdown)


def markdown(r: dict) -> str:
    s, c = r["single"], r["concurrent"]
    return ("| figure | value |\n| --- | --- |\n"
            f"| `/v1/plan`, 1 client: p50 / p99 end to end | {s['p50_ms']:.1f} / {s['p99_ms']:.1f} ms "
            f"({s['requests']} requests; server-side p50 {s['server_p50_ms']:.1f} ms) |\n"
            f"| `/v1/plan`, {c['clients']} clients x {c['rate_hz']:g} Hz x {c['seconds']:g} s: p50 / p99 | "
            f"{c['p50_ms']:.1f} / {c['p99_ms']:.1f} ms ({c['requests']} requests, {c['errors']} errors) |\n"
            f"| WebSocket plans per second (1 robot, closed loop) | {r['ws_fps']:.1f} |\n")
