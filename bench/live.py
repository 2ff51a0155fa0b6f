"""Real processes for HTTP-level tests and the serving benchmark: ``alignav serve`` under uvicorn on a free
loopback port, ``alignav worker``, ``alignav sim drive`` (a simulated robot), ``alignav ui``, and a
throwaway ``redis-server``."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
TOKENS = {"admin": "admin-token-0001", "robot": "robot-token-0001", "operator": "operator-token-0001"}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def auth(role: str) -> dict:
    return {"Authorization": f"Bearer {TOKENS[role]}"}


def _env(extra: dict) -> dict:
    env = dict(os.environ)
    env["ALIGNAV_TOKENS"] = ",".join(f"{r}:{t}" for r, t in TOKENS.items())
    env.update({k: str(v) for k, v in extra.items()})
    return env


class Process:
    def __init__(self, args: list[str], env: dict, log: Path):
        self.log = log
        self._f = open(log, "wb")
        self.proc = subprocess.Popen([sys.executable, "-m", "alignav", *args], cwd=REPO, env=env,
                                     stdout=self._f, stderr=subprocess.STDOUT, start_new_session=True)

    def wait_until_up(self, url: str, what: str, timeout_s: float = 60) -> None:
        """Until ``url`` answers 200; the process's log in the error if it exits or the time is up first."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                if httpx.get(url, timeout=2).status_code == 200:
                    return
            except httpx.TransportError:
                pass
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"{what} did not start:\n{self.output()}")
            time.sleep(0.2)

    def output(self) -> str:
        return self.log.read_text(errors="replace")

    def kill(self, sig: int = signal.SIGTERM, timeout: float = 20) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._f.close()


class Server(Process):
    """``alignav serve`` on a free loopback port; ``client`` speaks to it."""

    def __init__(self, data_dir: Path, workers: int = 1, **env):
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.data_dir = data_dir
        super().__init__(["serve", "--port", str(self.port), "--data-dir", str(data_dir), "--workers", str(workers)],
                         _env(env), data_dir.parent / f"{data_dir.name}-server.log")
        self.client = httpx.Client(base_url=self.url, timeout=120)
        self.wait_until_up(f"{self.url}/healthz", "server")

    def wait_job(self, job_id: str, timeout: float = 300, states=("succeeded", "failed", "cancelled")) -> dict:
        deadline = time.monotonic() + timeout
        while True:
            job = self.client.get(f"/v1/jobs/{job_id}", headers=auth("admin")).json()
            if job["state"] in states:
                return job
            if time.monotonic() > deadline:
                raise TimeoutError(f"job {job_id} still {job['state']}: {job['message']}")
            time.sleep(0.3)

    def stop(self) -> None:
        self.client.close()
        self.kill()


class Worker(Process):
    def __init__(self, data_dir: Path, log: Path, **env):
        super().__init__(["worker", "--data-dir", str(data_dir)], _env(env), log)


class Redis:
    """A throwaway redis-server on a free port (no persistence)."""

    def __init__(self, workdir: Path):
        exe = shutil.which("redis-server")
        if exe is None:
            raise RuntimeError("redis-server is not installed (scripts/setup.sh installs it)")
        self.port = free_port()
        self.url = f"redis://127.0.0.1:{self.port}/0"
        self.proc = subprocess.Popen([exe, "--port", str(self.port), "--bind", "127.0.0.1", "--save", "",
                                      "--appendonly", "no", "--dir", str(workdir)],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 20
        while True:
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=1):
                    break
            except OSError:
                if time.monotonic() > deadline:
                    raise RuntimeError("redis-server did not start") from None
                time.sleep(0.1)

    def stop(self) -> None:
        self.proc.terminate()
        self.proc.wait(10)


def _expect(r: httpx.Response, status: int, what: str) -> dict:
    if r.status_code != status:
        raise RuntimeError(f"{what}: HTTP {r.status_code} (expected {status}): {r.text[:500]}")
    return r.json()


def run_pipeline(server: Server, bag_file: Path, epochs: int = 3, config: dict | None = None) -> dict:
    """Everything through the API, as its users do it: upload a bag (robot), build its dataset and train and
    cluster a model (admin), rank the clusters in id order (operator) and deploy. Returns every answer."""
    c, out = server.client, {}
    out["recording"] = _expect(c.post(f"/v1/recordings?name={bag_file.name}", content=bag_file.read_bytes(),
                                      headers=auth("robot") | {"content-type": "application/octet-stream"}),
                               201, "upload")
    r = _expect(c.post("/v1/datasets", json={"recording_ids": [out["recording"]["id"]], "profile": "husky-sim"},
                       headers=auth("admin")), 202, "dataset")
    out["dataset_job"] = server.wait_job(r["job_id"])
    out["dataset"] = _expect(c.get(f"/v1/datasets/{r['id']}", headers=auth("admin")), 200, "dataset")
    r = _expect(c.post("/v1/models", json={"dataset_id": r["id"], "method": "sterling", "config": {"epochs": epochs} | (config or {})},
                       headers=auth("admin")), 202, "model")
    out["model_job"] = server.wait_job(r["job_id"])
    model_id = r["id"]
    out["etag_before"] = c.get(f"/v1/models/{model_id}", headers=auth("operator")).headers["etag"]
    out["clusters"] = _expect(c.get(f"/v1/models/{model_id}/clusters", headers=auth("operator")), 200, "clusters")
    out["ranking"] = [[cl["id"]] for cl in out["clusters"]]
    r = _expect(c.put(f"/v1/models/{model_id}/ranking", json={"ranking": out["ranking"]},
                      headers=auth("operator") | {"If-Match": out["etag_before"]}), 202, "ranking")
    out["utility_job"] = server.wait_job(r["job_id"])
    out["deployment"] = _expect(c.post("/v1/deployments", json={"model_id": model_id}, headers=auth("operator")),
                                201, "deploy")
    out["model"] = _expect(c.get(f"/v1/models/{model_id}", headers=auth("operator")), 200, "model")
    return out


class SimRobot(Process):
    """``alignav sim drive``: a simulated robot named ``name`` streaming to ``server`` with the robot token."""

    def __init__(self, server: Server, log: Path, world: str, name: str, seed: int = 0,
                 extra_args: tuple[str, ...] = ()):
        self.name = name
        super().__init__(["sim", "drive", "--server", server.url, "--world", world, "--name", name, "--seed", str(seed),
                          *extra_args], _env({"ALIGNAV_ROBOT_TOKEN": TOKENS["robot"]}), log)


class UI(Process):
    """``alignav ui`` on a free loopback port, a client of ``server`` with an operator token."""

    def __init__(self, server: Server, log: Path, robots: tuple[str, ...] = (), token_role: str = "operator",
                 extra_args: tuple[str, ...] = ()):
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        args = ["ui", "--server", server.url, "--token", TOKENS[token_role], "--robot-token", TOKENS["robot"],
                "--port", str(self.port)]
        for world in robots:
            args += ["--robot", world]
        super().__init__([*args, *extra_args], _env({}), log)
        self.wait_until_up(self.url, "UI")
