"""The main job, ``alignav demo``: the pipeline end to end on embedded defaults, so far as it is built.

Records a simulated data-collection run, builds its STERLING dataset, trains a small STERLING model
on it, clusters the terrain, and draws what an operator would look at (world map, multi-view patch
grid, loss curve, one patch grid per cluster, the embedding). It ends by printing the command that
ranks the clusters. Later issues grow it into the full demo (server, workers, UI and a simulated
robot driving on live costmaps).
"""

from __future__ import annotations

import shutil
from pathlib import Path

from bench.plots import draw_view_grid, draw_world_map
from models.sterling import TrainConfig
from sim.record import record
from sim.worlds import load_world
from store.datasets import build_dataset, open_dataset
from store.profiles import load_profile
from workers.clustering import cluster
from workers.training import train_model


def run_demo(out: Path, duration_s: float = 60.0, seed: int = 1, epochs: int = 15) -> int:
    out.mkdir(parents=True, exist_ok=True)
    world = load_world("collection")
    bag, ds_dir, model_dir = out / "collection.mcap", out / "dataset", out / "model"
    for p in (bag, ds_dir, model_dir, model_dir.with_name(model_dir.name + ".partial")):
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
    train_model(ds_dir, model_dir, TrainConfig(epochs=epochs, seed=seed))
    print(f"STERLING model: {model_dir} (loss curve {model_dir / 'loss.png'})")
    clusters = cluster(model_dir, ds_dir)
    print(f"{clusters['k']} terrain clusters (k by silhouette); look at {model_dir / 'clusters'}/cluster_*.png:")
    for entry in clusters["clusters"]:
        print(f"  cluster {entry['id']}: {entry['size']} samples  {model_dir / 'clusters' / entry['samples_png']}")
    ids = [e["id"] for e in clusters["clusters"]]
    print("rank them, best first (a group is a tie), e.g.:\n"
          f"  .venv/bin/alignav utility {model_dir} --ranking '{[[i] for i in ids]}'")
    return 0
