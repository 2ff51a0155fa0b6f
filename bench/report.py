"""Saving a benchmark's figures: JSON, a Markdown table beside it, and the table printed."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path


def save(out: str | Path, results: dict, markdown: Callable[[dict], str]) -> int:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1))
    table = markdown(results)
    out.with_suffix(".md").write_text(table)
    print(table)
    print(f"saved {out} and {out.with_suffix('.md')}")
    return 0
