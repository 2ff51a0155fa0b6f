"""The main job, ``alignav demo``: for now, record a simulated data-collection run, build its STERLING
dataset, and draw the world map and a grid of multi-view patches. Later issues grow it into the
full demo (server, workers, UI and a simulated robot driving on live costmaps)."""

from __future__ import annotations

import shutil
from pathlib import Path

from bench.plots import draw_view_grid, draw_world_map
from sim.record import record
from sim.worlds import load_world
from store.datasets import build_dataset, open_dataset
from store.profiles import load_profile


def run_demo(out: Path, duration_s: float = 60.0, seed: int = 1) -> int:
    out.mkdir(parents=True, exist_ok=True)
    world = load_world("collection")
    bag, ds_dir = out / "collection.mcap", out / "dataset"
    for p in (bag, ds_dir):
        shutil.rmtree(p, ignore_errors=True)
    draw_world_map(world, out / "world.png")
    print(f"world map: {out / 'world.png'}")
    summary = record(world, duration_s, seed, bag)
    print(f"recorded {summary.sim_seconds:.0f} sim s in {summary.wall_seconds:.1f} s ({summary.renderer}): {bag}")
    manifest = build_dataset([bag], load_profile("husky-sim"), ds_dir)
    c = manifest["counts"]
    print(f"dataset: {ds_dir}: {c['samples']} samples, mean {c['mean_views']:.1f} views, terrains {manifest['tags']}")
    draw_view_grid(open_dataset(ds_dir), out / "views.png")
    print(f"patch grid: {out / 'views.png'}")
    return 0
