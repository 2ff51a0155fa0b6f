"""Argument helpers shared by the command groups."""

from __future__ import annotations

import argparse

OUT_HELP = "JSON path (a Markdown table is written beside it)"
SEED_HELP = "fixes training and trial seeds, so runs repeat"


def add_store_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data-dir", help="metadata DB, embedded queue and artifacts (env ALIGNAV_DATA_DIR; "
                   "default runs/server)")
    p.add_argument("--queue-url", help="redis://HOST:PORT/DB for several machines (env ALIGNAV_QUEUE_URL; "
                   "default: SQLite in the data directory)")
    p.add_argument("--db-url", help="SQLAlchemy URL of the metadata DB (env ALIGNAV_DB_URL; default SQLite)")
