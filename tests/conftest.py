"""Shared fixtures: the repository's paths, and one short simulated recording reused by many tests."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


def run_cli(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    """Run ``alignav ARGS`` in a fresh interpreter, as a user would."""
    return subprocess.run([sys.executable, "-m", "server.cli", *args], cwd=REPO, capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope="session")
def short_bag(tmp_path_factory) -> Path:
    """16 s of exploration in the collection world (seed 3), recorded through the CLI."""
    out = tmp_path_factory.mktemp("rec") / "short.mcap"
    r = run_cli("sim", "record", "--world", "collection", "--duration", "16", "--seed", "3", "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    return out


@pytest.fixture(scope="session")
def short_dataset(short_bag, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ds") / "ds"
    r = run_cli("dataset", "build", str(short_bag), "--profile", "husky-sim", "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    return out
