"""The package as a user installs it: one import namespace that a user's own folders cannot shadow, a wheel that
puts nothing but ``alignav`` into site-packages, and commands that load only what they use."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import cv2
import numpy as np
import pytest

from alignav.bench.live import Worker, auth

from .conftest import REPO, serve_copy

# What an API replica or a training worker must not load: the simulator, the browser UI, the benchmarks (their
# catalogue of names, which the command line's parser reads, is no benchmark).
NOT_IN_THE_SERVICE = ("pybullet", "viser", "playwright", "skimage", "alignav.sim", "alignav.webui")
BENCHMARK_NAMES = ("alignav.bench", "alignav.bench.catalog")


def _shadowing_folder(root: Path) -> Path:
    """A working directory like a robot program's: its own ``models`` and ``server``, which fail on import."""
    for name in ("models", "store", "sim"):
        (root / name).mkdir(parents=True)
        (root / name / "__init__.py").write_text("raise ImportError('the user\\'s own package was imported')\n")
    (root / "server.py").write_text("raise ImportError('the user\\'s own server.py was imported')\n")
    return root


def _imported(importtime_log: str) -> set[str]:
    """Module names from ``-X importtime`` lines (``import time: self | cumulative | name``)."""
    return {line.rsplit("|", 1)[1].strip() for line in importtime_log.splitlines() if line.startswith("import time:")
            and line.count("|") == 2}


def _heavy(modules: set[str]) -> list[str]:
    return sorted(m for m in modules if any(m == h or m.startswith(h + ".") for h in NOT_IN_THE_SERVICE)
                  or (m.startswith("alignav.bench.") and m not in BENCHMARK_NAMES))


def test_a_models_folder_in_the_working_directory_does_not_change_what_alignav_imports(tmp_path):
    cwd = _shadowing_folder(tmp_path / "robot_program")
    code = ("import alignav.models.planner, alignav.store.errors, alignav.server.settings\n"
            "print(alignav.models.planner.__file__)")
    r = subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert Path(r.stdout.strip()).resolve() == REPO / "models" / "planner.py"


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    # Built from a copy: setuptools writes build/ beside the sources, which must not litter the checkout.
    src = out / "src"
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(".git", ".venv", "runs", "build", "*.egg-info", "results",
                                                             "__pycache__", ".pytest_cache", ".mypy_cache", ".ruff_cache"))
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", str(src), "--no-deps", "--no-build-isolation", "-q",
                        "-w", str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    (whl,) = out.glob("alignav-*.whl")
    return whl


def test_the_wheel_installs_only_the_alignav_package_with_its_data(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/", 1)[0] for n in names}
    assert {t for t in top if not t.endswith(".dist-info")} == {"alignav"}
    for path in ("alignav/models/planner.py", "alignav/server/routers/costs.py", "alignav/cli/service.py",
                 "alignav/sim/worlds/marble_detour.yaml", "alignav/store/profiles/husky-sim.yaml"):
        assert path in names
    assert not any(n.startswith("alignav/tests") or "/results/" in n for n in names)


@pytest.mark.slow  # builds and installs a wheel
def test_the_installed_wheel_imports_its_own_modules_beside_a_users_models_folder(wheel, tmp_path):
    site = tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(wheel)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    cwd = _shadowing_folder(tmp_path / "robot_program")
    code = ("import alignav.models.planner, alignav.server.app\n"
            "print(alignav.models.planner.__file__)\nprint(alignav.server.app.__file__)")
    env = {**os.environ, "PYTHONPATH": str(site)}
    r = subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    for line in r.stdout.split():
        assert Path(line).resolve().is_relative_to(site.resolve()), line


def test_the_help_loads_no_numerical_or_simulator_code():
    r = subprocess.run([sys.executable, "-X", "importtime", "-m", "alignav", "--help"], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0 and "alignav serve" in r.stdout
    loaded = _imported(r.stderr)
    assert "alignav.cli.bench" in loaded  # the log is read right
    assert not {"torch", "numpy", "pybullet", "viser", "cv2"} & loaded


@pytest.mark.slow  # a server and the deployed model
def test_serve_answers_a_plan_without_loading_the_simulator_ui_or_benchmarks(deployed_data, tmp_path):
    srv = serve_copy(deployed_data, tmp_path / "data", PYTHONPROFILEIMPORTTIME=1)
    try:
        frame = cv2.imencode(".jpg", np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8))[1]
        r = srv.client.post("/v1/plan?goal_x=5&goal_y=0", content=frame.tobytes(),
                            headers=auth("robot") | {"content-type": "image/jpeg"})
        assert r.status_code == 200, r.text
    finally:
        srv.stop()
    loaded = _imported(srv.output())
    assert {"torch", "alignav.server.app", "alignav.cli.service"} <= loaded
    assert _heavy(loaded) == []


@pytest.mark.slow  # a worker process
def test_a_worker_starts_without_loading_the_simulator_ui_or_benchmarks(tmp_path):
    log = tmp_path / "worker.log"
    worker = Worker(tmp_path / "data", log, PYTHONPROFILEIMPORTTIME=1)
    try:
        deadline = time.monotonic() + 60
        while "alignav worker" not in worker.output():
            assert worker.proc.poll() is None and time.monotonic() < deadline, worker.output()
            time.sleep(0.2)
    finally:
        worker.kill()
    loaded = _imported(worker.output())
    assert {"alignav.workers.jobs", "alignav.workers.training", "torch"} <= loaded
    assert _heavy(loaded) == []
