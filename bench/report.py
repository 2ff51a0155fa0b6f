"""Saving a benchmark's figures: JSON stamped with where they were measured, a Markdown table beside it, and
the table printed."""

from __future__ import annotations

import json
import platform
import subprocess
from collections.abc import Callable
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from alignav.store.machine import describe_machine

STAMPED_PACKAGES = ("alignav", "torch", "onnxruntime", "numpy", "opencv-python-headless", "scikit-learn", "pybullet",
                    "viser", "rosbags")


def git_commit() -> str | None:
    """The checkout's commit, with ``+dirty`` when it has uncommitted changes; None outside a git checkout."""
    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10)
        if head.returncode != 0:
            return None
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root, capture_output=True,
                               text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        return None
    return head.stdout.strip() + ("+dirty" if dirty else "")


def provenance() -> dict:
    """Where and with what a figure was measured: commit, package versions, machine."""
    packages = {}
    for name in STAMPED_PACKAGES:
        try:
            packages[name] = version(name)
        except PackageNotFoundError:
            packages[name] = None
    return {"measured_at": datetime.now(UTC).isoformat(timespec="seconds"), "git_commit": git_commit(),
            "packages": packages, "python": platform.python_version(),
            "machine": describe_machine()}


def save(out: str | Path, results: dict, markdown: Callable[[dict], str]) -> int:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    stamped = {**results, "provenance": provenance()}
    out.write_text(json.dumps(stamped, indent=1))
    table = markdown(results)
    out.with_suffix(".md").write_text(table)
    print(table)
    print(f"saved {out} and {out.with_suffix('.md')}")
    return 0
