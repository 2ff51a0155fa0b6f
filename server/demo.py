"""The main job, ``alignav demo``: the whole system on this machine, on embedded defaults.

It starts the API server (with its job workers), and on the first run makes a first model through that
API with the project's own pipeline: a simulated data-collection run is recorded, uploaded as a robot
would, turned into a STERLING dataset, trained on and clustered. A scripted operator then ranks the
clusters once (the collection world's preference order applied to each cluster's majority terrain
tag, the same operator the benchmarks use) and deploys the result, so the robot has something to
drive by. Then simulated robots start, each its own ``alignav sim drive`` process streaming to
``/v1/stream`` like a real robot, and the operator UI, which shows them as the server reports them; re-rank
the clusters in the browser, deploy, and watch the robots change their paths. Later runs reuse the model.

Nothing is fetched and nothing pre-trained is shipped: the data directory (default ``runs/demo``)
holds everything, ``--fresh`` starts it over.
"""

from __future__ import annotations

import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

from tqdm import tqdm

from alignav.sim.record import record
from alignav.sim.worlds import load_world
from alignav.webui.api import ApiClient, ApiError

REPO = Path(__file__).resolve().parents[1]


def load_or_make_tokens(path: Path) -> dict[str, str]:
    """role -> token, made once per data directory (kept in ``tokens.env``, readable by its owner only)."""
    if path.exists():
        pairs = dict(line.split("=", 1) for line in path.read_text().split() if "=" in line)
        return {r: pairs[f"ALIGNAV_{r.upper()}_TOKEN"] for r in ("admin", "operator", "robot")}
    tokens = {r: secrets.token_hex(16) for r in ("admin", "operator", "robot")}
    path.write_text("".join(f"ALIGNAV_{r.upper()}_TOKEN={t}\n" for r, t in tokens.items()))
    path.chmod(0o600)
    return tokens


def port_is_free(host: str, port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex((host, port)) != 0


def _start(args: list[str], env: dict, log: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "alignav", *args], cwd=REPO, env=env, start_new_session=True,
                            stdout=open(log, "ab"), stderr=subprocess.STDOUT)


def _wait_healthy(api: ApiClient, proc: subprocess.Popen, log: Path, timeout_s: float = 60) -> None:
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            api.health()
            return
        except ApiError:
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"the server did not start; see {log}:\n{log.read_text()[-2000:]}") from None
            time.sleep(0.3)


def follow_job(api: ApiClient, job_id: str, what: str) -> dict:
    """Wait for a job with a progress bar; raise if it does not succeed."""
    with tqdm(total=100, desc=what, unit="%", bar_format="{desc}: {percentage:3.0f}%|{bar}| {postfix}") as bar:
        while True:
            job = api.job(job_id)
            bar.n = round(100 * float(job.get("progress") or 0.0))
            bar.set_postfix_str((job.get("message") or "")[:60])
            if job["state"] in ("succeeded", "failed", "cancelled"):
                break
            time.sleep(0.5)
        if job["state"] == "succeeded":
            bar.n = 100
            bar.refresh()
    if job["state"] != "succeeded":
        raise RuntimeError(f"{what} {job['state']}: {job.get('message')}")
    return job


def scripted_ranking(clusters: list[dict], preference: tuple[tuple[str, ...], ...]) -> list[list[int]]:
    """Clusters ordered by the preference of their majority tag; tags outside it tie with the worst."""
    rank = {t: i for i, group in enumerate(preference) for t in group}
    worst = len(preference)
    of = {c["id"]: rank.get(Counter(c.get("tags") or {"?": 1}).most_common(1)[0][0], worst) for c in clusters}
    return [sorted(c for c in of if of[c] == r) for r in sorted(set(of.values()))]


def first_model(api: ApiClient, work: Path, duration_s: float, epochs: int, seed: int) -> str:
    """Record, upload, build, train, cluster, rank (scripted) and deploy; returns the model id."""
    world = load_world("collection")
    bag = work / "collection.mcap"
    shutil.rmtree(bag, ignore_errors=True) if bag.is_dir() else bag.unlink(missing_ok=True)
    summary = record(world, duration_s, seed, bag)
    print(f"recorded {summary.sim_seconds:.0f} s of simulated driving in {summary.wall_seconds:.0f} s: {bag}")
    mcap = bag
    rec = api.upload_recording(f"demo-{seed}", mcap.read_bytes())
    ds = api.create_dataset([rec["id"]])
    follow_job(api, ds["job_id"], "dataset")
    # The trained encoder serves: a demo's few epochs distil short of the 0.98 cosine a kept student needs
    # (15 epochs: 0.62, measured), so distilling would cost it 8 epochs for a student it then drops.
    model = api.create_model(ds["id"], {"epochs": epochs, "seed": seed, "serve_arch": None})
    follow_job(api, model["job_id"], f"STERLING training ({epochs} epochs) + clustering")
    snap = api.snapshot(model["id"])
    ranking = scripted_ranking(snap.clusters, world.preference)
    print(f"{len(snap.clusters)} terrain clusters; first ranking by the scripted operator: {ranking}")
    job_id, _ = api.put_ranking(model["id"], ranking, snap.etag)
    follow_job(api, job_id, "utility fit")
    api.deploy(model["id"])
    return model["id"]


def warm_up(api: ApiClient, model_id: str) -> None:
    """One costmap of a frame the model was trained on: the server loads the model and measures how to serve
    its encoder now (a few seconds, once per machine), not when the robot's first frame comes."""
    model = api.snapshot(model_id).model
    recordings = api.dataset(model["lineage"]["dataset_id"])["recording_ids"]
    t0 = time.monotonic()
    api.preview_costmap(model_id, api.frame(recordings[0], 0.5))
    print(f"the server loaded the model and chose how to serve its encoder in {time.monotonic() - t0:.1f} s")


def _interrupt(signum: int, frame) -> None:
    raise KeyboardInterrupt


def run_demo(data_dir: Path, port: int = 8000, ui_port: int = 8080, world: str = "marble_detour", robots: int = 1,
             duration_s: float = 60.0, epochs: int = 15, seed: int = 1, fresh: bool = False,
             exit_after_s: float | None = None) -> int:
    load_world(world)  # a bad world name stops here, before anything starts
    for p, what in ((port, "--port"), (ui_port, "--ui-port")):
        if not port_is_free("127.0.0.1", p):
            print(f"error: port {p} is in use; pass another {what}", file=sys.stderr)
            return 2
    if fresh:
        shutil.rmtree(data_dir, ignore_errors=True)
    data_dir.mkdir(parents=True, exist_ok=True)
    tokens = load_or_make_tokens(data_dir / "tokens.env")
    env = dict(os.environ, ALIGNAV_TOKENS=",".join(f"{r}:{t}" for r, t in tokens.items()))
    url, ui_url = f"http://127.0.0.1:{port}", f"http://127.0.0.1:{ui_port}"
    procs: list[subprocess.Popen] = []
    # SIGTERM (a service manager, `timeout`, `kill`) must stop the children too: they run in sessions of
    # their own, so only the ``finally`` below reaches them, and by default SIGTERM skips it.
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        server_log = data_dir / "server.log"
        procs.append(_start(["serve", "--port", str(port), "--data-dir", str(data_dir / "server")], env, server_log))
        admin = ApiClient(url, tokens["admin"], timeout_s=300)
        _wait_healthy(admin, procs[0], server_log)
        print(f"API server at {url} (docs {url}/docs; log {server_log})")
        active = admin.active_deployment()
        if active is None:
            print("first run: making a first model through the API (later runs reuse it)")
            first_model(admin, data_dir, duration_s, epochs, seed)
            active = admin.active_deployment()
        print(f"deployed: model {active['model_id']} with ranking revision {active['utility_revision']}")
        warm_up(admin, active["model_id"])
        robot_env = env | {"ALIGNAV_ROBOT_TOKEN": tokens["robot"]}  # in the environment, not on the command line
        for i in range(robots):
            procs.append(_start(["sim", "drive", "--server", url, "--world", world, "--name", f"r{i}", "--seed", str(i),
                                 "--stop-with-parent"], robot_env, data_dir / f"robot-r{i}.log"))
        ui_log = data_dir / "ui.log"
        ui = _start(["ui", "--server", url, "--token", tokens["operator"], "--robot-token", tokens["robot"],
                     "--port", str(ui_port)], env, ui_log)
        procs.append(ui)
        deadline = time.monotonic() + 60
        while port_is_free("127.0.0.1", ui_port):
            if ui.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"the UI did not start; see {ui_log}:\n{ui_log.read_text()[-2000:]}")
            time.sleep(0.3)
        print(f"\n  operator UI:  {ui_url}   (Rank tab: rank the clusters, submit, deploy; Robots tab: the robot)\n"
              f"  API:          {url}/docs\n  tokens:       {data_dir / 'tokens.env'}\n"
              f"  {robots} simulated robot(s) driving in {world} by {url}/v1/stream (logs {data_dir}/robot-*.log)\n\n"
              "Ctrl-C stops everything.",
              flush=True)
        end = None if exit_after_s is None else time.monotonic() + exit_after_s
        while end is None or time.monotonic() < end:
            for p in procs:
                if p.poll() is not None:
                    raise RuntimeError(f"a demo process stopped (exit {p.returncode}); see {data_dir}/*.log")
            time.sleep(0.5)
        return 0
    except KeyboardInterrupt:
        return 0
    except (ApiError, RuntimeError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    finally:
        signal.signal(signal.SIGTERM, previous)
        for p in reversed(procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
                try:
                    p.wait(15)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, signal.SIGKILL)
