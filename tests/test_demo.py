"""``alignav demo``, the README's run command, on small settings: it starts the server, makes a first model
through the API, deploys it, starts the UI with a simulated robot and prints the URLs; a second run reuses
the model. Real processes throughout."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from alignav.bench.live import REPO, free_port
from alignav.server.demo import load_or_make_tokens, port_is_free, scripted_ranking


def _demo(data_dir: Path, port: int, ui_port: int, exit_after: float) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "alignav", "demo", "--data-dir", str(data_dir), "--port", str(port),
                             "--ui-port", str(ui_port), "--duration", "12", "--epochs", "2", "--exit-after",
                             str(exit_after)], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _read_until(proc: subprocess.Popen, marker: str, timeout_s: float) -> str:
    seen, deadline = [], time.monotonic() + timeout_s
    for line in proc.stdout:
        seen.append(line)
        if marker in line or time.monotonic() > deadline:
            break
    return "".join(seen)


def _plans_streamed(api: httpx.Client) -> float:
    for line in api.get("/metrics").text.splitlines():
        if line.startswith('alignav_stream_messages_total{type="plan"}'):
            return float(line.split()[-1])
    return 0.0


def _stop(proc: subprocess.Popen) -> None:
    """Stop the demo as a user would (SIGTERM), so that it stops its server, UI and robots, which run in
    sessions of their own and would outlive a SIGKILL of the demo; SIGKILL only if it does not exit."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(60)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)


@pytest.mark.slow  # a first model, the UI and a robot: about a minute
def test_the_demo_serves_a_deployed_model_the_ui_and_a_driving_robot(tmp_path):
    port, ui_port = free_port(), free_port()
    proc = _demo(tmp_path / "demo", port, ui_port, exit_after=600)
    try:
        out = _read_until(proc, "Ctrl-C stops everything", 600)
        assert "first run: making a first model" in out and "terrain clusters; first ranking" in out, out
        assert "chose how to serve its encoder" in out, out  # measured before the robot's first frame
        assert f"operator UI:  http://127.0.0.1:{ui_port}" in out and f"http://127.0.0.1:{port}/docs" in out
        tokens = load_or_make_tokens(tmp_path / "demo" / "tokens.env")
        api = httpx.Client(base_url=f"http://127.0.0.1:{port}", headers={"Authorization": f"Bearer {tokens['admin']}"})
        active = api.get("/v1/deployments/active").json()
        assert active["action"] == "deploy"
        assert httpx.get(f"http://127.0.0.1:{ui_port}", timeout=30).status_code == 200  # 2 busy cores: not 5 s
        # The robot streams like any robot: the server counts the plans it sent on /v1/stream.
        deadline = time.monotonic() + 30
        while _plans_streamed(api) < 5 and time.monotonic() < deadline:
            time.sleep(1)
        assert _plans_streamed(api) >= 5
        # Stopped by SIGTERM (a service manager, `timeout`), it stops the server and the UI too.
        proc.terminate()
        assert proc.wait(60) == 0
        deadline = time.monotonic() + 20
        while not (port_is_free("127.0.0.1", port) and port_is_free("127.0.0.1", ui_port)) and time.monotonic() < deadline:
            time.sleep(0.5)
        assert port_is_free("127.0.0.1", port) and port_is_free("127.0.0.1", ui_port)
    finally:
        _stop(proc)
    # A second run reuses the model, and --exit-after ends it by itself.
    again = _demo(tmp_path / "demo", port, ui_port, exit_after=1)
    out = again.communicate(timeout=180)[0]
    assert again.returncode == 0, out
    assert "first run" not in out and f"deployed: model {active['model_id']}" in out


def test_the_scripted_first_ranking_orders_clusters_by_their_majority_terrain():
    clusters = [{"id": 0, "tags": {"grass": 30, "cement": 2}}, {"id": 1, "tags": {"cement": 40}},
                {"id": 2, "tags": {"pebble_pavement": 9}}, {"id": 3, "tags": {"lava": 5}}, {"id": 4}]
    preference = (("cement", "pebble_pavement"), ("grass",))
    assert scripted_ranking(clusters, preference) == [[1, 2], [0], [3, 4]]
