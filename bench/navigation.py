"""Navigation benchmark (the thesis's success-rate table, in simulation).

    alignav bench navigation --out bench/results/navigation.json [--world W ...] [--trials 5]

Per world and method, trials from random start poses in the world's start area drive to its goal
with the planner in the loop. Methods: ``geometric`` (alpha = 1), ``rca`` (a visual cost regressed from
the IPT vibration energy, self-supervised), ``supervised`` (a visual terrain classifier trained on tags,
cost from the operator's ranking: the oracle) and ``sterling`` (STERLING representations, the utility
fitted from a scripted operator who ranks clusters by the world's preference applied to their majority
tag). All visual models are trained on the representation benchmark's collection runs (``--cache``).

Per trial: success (reach the goal and never drive over terrain less preferred than the worst terrain
of the reference path, and, in a world with people, never touch one), the Hausdorff distance to the
reference path, and the percentage of the path on preference-aligned terrain; with people also the
contacts, the nearest approach and how often the robot stood to give way. The reference path is the
least-cost path on a 0.1 m grid under the world's ground-truth preference (the only place tags and
preferences are read directly); people do not change it.
"""

from __future__ import annotations

import heapq
import logging
from pathlib import Path

import numpy as np
from scipy.spatial.distance import directed_hausdorff

from alignav.bench.report import save
from alignav.bench.representation import dataset_for, recordings
from alignav.bench.representation import model_dir as cached_model_dir
from alignav.models.clustering import majority_tags, select_k
from alignav.models.config import SERVE_ARCH, VISUAL_ARCH, TrainConfig
from alignav.models.costmodel import TerrainCostModel
from alignav.models.encoders import calibration_sample
from alignav.models.planner import PlannerSettings
from alignav.models.serving import SpeedTable
from alignav.models.sterling import encode_patches
from alignav.models.supervised import predict, train_patch_head, vibration_energy
from alignav.models.utility import UtilityConfig, fit_utility, group_costs, utility_of
from alignav.sim.navigate import navigate
from alignav.sim.people import Crowd
from alignav.sim.record import start_pose
from alignav.sim.robot import HuskyRobot
from alignav.sim.scene import Scene
from alignav.sim.worlds import WorldSpec, load_world
from alignav.store.datasets import open_dataset
from alignav.store.registry import load_model
from alignav.workers.clustering import representative_views

from .catalog import NAV_METHODS

log = logging.getLogger(__name__)

GRID_M = 0.1
ROBOT_CLEARANCE_M = 0.6


def terrain_ranks(spec: WorldSpec) -> dict[str, int]:
    """Rank (0 best) of every terrain in the world; terrains the preference leaves out rank last."""
    ranks = spec.preference_rank()
    worst = max(ranks.values(), default=0) + 1
    return {t: ranks.get(t, worst) for t in spec.terrains()}


def operator_ranks(spec: WorldSpec, general: WorldSpec) -> dict[str, int]:
    """The scripted operator's rank (0 best) of every terrain of the ``general`` order (the operator's
    preference over all the terrains of the training data, the collection world's) in this world: a
    terrain the world names keeps its rank there; one it lacks takes the rank of the world's terrain
    nearest it in the general order (of two as near, the less preferred). The operator ranks clusters,
    not worlds: it does not know which terrains a world lacks, and would not rank pebble pavement, a
    paving, below the lawn of a sidewalk world. Ranking every absent terrain last, as before, cost
    cement tiles that look like pebble pavement 1.0 and sent STERLING round them over the grass."""
    ranks = terrain_ranks(spec)
    general_rank = general.preference_rank()
    named = [t for t in ranks if t in general_rank]
    out = dict(ranks)
    for t, g in general_rank.items():
        if t not in out and named:
            nearest = min(named, key=lambda w: (abs(g - general_rank[w]), -ranks[w]))
            out[t] = ranks[nearest]
    return out


def reference_path(spec: WorldSpec, start_xy: tuple[float, float], weight: float = 20.0) -> np.ndarray:
    """Least-cost path (A*, 8-connected, 0.1 m) where a metre on rank r costs 1 + weight * r; obstacles and
    the world's edge inflated by the robot's clearance."""
    grid = spec.terrain_grid(GRID_M)
    names = spec.terrains()
    ranks = terrain_ranks(spec)
    cell_cost = 1.0 + weight * np.array([ranks[n] for n in names], dtype=float)[grid]
    ny, nx = grid.shape
    ys, xs = (np.arange(ny) + 0.5) * GRID_M, (np.arange(nx) + 0.5) * GRID_M
    gx, gy = np.meshgrid(xs, ys)
    blocked = (gx < ROBOT_CLEARANCE_M) | (gx > spec.size_m[0] - ROBOT_CLEARANCE_M) | \
              (gy < ROBOT_CLEARANCE_M) | (gy > spec.size_m[1] - ROBOT_CLEARANCE_M)
    for o in spec.obstacles:
        blocked |= np.hypot(gx - o.center[0], gy - o.center[1]) < o.footprint_radius() + ROBOT_CLEARANCE_M
    cell = lambda p: (int(np.clip(p[1] / GRID_M, 0, ny - 1)), int(np.clip(p[0] / GRID_M, 0, nx - 1)))  # noqa: E731
    s, g = cell(start_xy), cell(spec.goal.center)
    blocked[s] = blocked[g] = False
    best = {s: 0.0}
    parent = {}
    frontier = [(0.0, s)]
    moves = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc]
    while frontier:
        _, cur = heapq.heappop(frontier)
        if cur == g:
            break
        for dr, dc in moves:
            nb = (cur[0] + dr, cur[1] + dc)
            if not (0 <= nb[0] < ny and 0 <= nb[1] < nx) or blocked[nb]:
                continue
            step = GRID_M * np.hypot(dr, dc) * 0.5 * (cell_cost[cur] + cell_cost[nb])
            new = best[cur] + step
            if new < best.get(nb, np.inf):
                best[nb] = new
                parent[nb] = cur
                h = GRID_M * np.hypot(nb[0] - g[0], nb[1] - g[1])
                heapq.heappush(frontier, (new + h, nb))
    path = [g]
    while path[-1] != s:
        path.append(parent[path[-1]])
    return np.array([[(c + 0.5) * GRID_M, (r + 0.5) * GRID_M] for r, c in reversed(path)])


def path_metrics(spec: WorldSpec, driven: np.ndarray, terrains: list[str], reached: bool, reference: np.ndarray,
                 collisions: int = 0) -> dict:
    ranks = terrain_ranks(spec)
    ref_worst = max(ranks[spec.terrain_at(x, y)] for x, y in reference)
    driven_ranks = np.array([ranks[t] for t in terrains])
    aligned = driven_ranks <= ref_worst
    hd = max(directed_hausdorff(driven[:, :2], reference)[0], directed_hausdorff(reference, driven[:, :2])[0])
    return {"success": bool(reached and aligned.all() and collisions == 0), "reached": bool(reached), "hausdorff_m": float(hd),
            "aligned_pct": float(100.0 * aligned.mean())}


class CostModels:
    """The visual cost functions, trained once on the collection runs and re-ranked per world."""

    def __init__(self, cache: Path, epochs: int, seed: int = 0, serve_arch: str | None = SERVE_ARCH):
        train_bags = recordings("collection", [1, 2, 3, 4], 60.0, cache)
        self.ds = open_dataset(dataset_for(train_bags, "collection-train-4x60s", cache))
        # Distilled into serve_arch as a user's model is (None: the trained encoder serves)
        config = TrainConfig(epochs=epochs, seed=seed, visual_arch=VISUAL_ARCH, serve_arch=serve_arch)
        self.visual_arch = config.deployed_arch
        model_dir = cached_model_dir(cache, self.ds, config)
        if not model_dir.exists():
            from alignav.workers.training import train_model
            train_model(self.ds.root, model_dir, config)
        self.visual = load_model(model_dir).visual
        views = representative_views(self.ds)
        self.calibration = calibration_sample(views, seed=seed)
        self.z = encode_patches(self.visual, views)
        self.clusters = select_k(self.z, k_max=12, seed=seed)
        self.tags = np.array(self.ds.tags)
        self.general = load_world("collection")  # the operator's order over every terrain of the training data
        self.classes = sorted(set(self.tags))
        self.seed = seed
        self._classifier = self._rca = None
        self.speeds = SpeedTable()  # the serving paths, timed once for every world
        self.served_path: str | None = None

    def classifier(self):
        """The fully supervised oracle's terrain classifier (trained on first use)."""
        if self._classifier is None:
            # 30 epochs at 3e-4: 0.947 held-out accuracy on the 2 held-out collection runs (15 at 1e-3: 0.863).
            self._classifier = train_patch_head(self.ds.views, self.ds.offsets,
                                                np.array([self.classes.index(t) for t in self.tags]), classify=True,
                                                epochs=30, lr=3e-4, seed=self.seed)
        return self._classifier

    def rca(self):
        """RCA-like regressor of vibration energy and its 2-98 % range (trained on first use)."""
        if self._rca is None:
            channels = self.ds.manifest["ipt"]["channels"]
            az = channels.index("imu.az")
            energy = vibration_energy(self.ds.ipt, az, self.ds.manifest["ipt"]["valid_bins"][az])
            head = train_patch_head(self.ds.views, self.ds.offsets, energy.astype(np.float32), classify=False,
                                    epochs=15, seed=self.seed)
            pred = predict(head, representative_views(self.ds))
            self._rca = (head, float(np.percentile(pred, 2)), float(np.percentile(pred, 98)))
        return self._rca

    def cost_function(self, method: str, spec: WorldSpec):
        if method == "geometric":
            return None
        ranks = operator_ranks(spec, self.general)
        worst = max(ranks.values())
        if method == "rca":
            return rca_cost(*self.rca())
        if method == "supervised":
            return supervised_cost(self.classifier(), self.classes, ranks)
        # STERLING: the scripted operator ranks clusters by majority tag (``operator_ranks``, as for the
        # supervised oracle); the utility is fitted from that ranking.
        major = majority_tags(self.clusters.labels, self.tags)
        cluster_rank = {c: ranks.get(t, worst) for c, t in major.items()}
        groups = [[c for c in cluster_rank if cluster_rank[c] == r] for r in sorted(set(cluster_rank.values()))]
        util, _ = fit_utility(self.z, self.clusters.labels, groups, UtilityConfig(seed=self.seed))
        rank_costs = group_costs(utility_of(util, self.z), self.clusters.labels, groups)
        # The cost model the server deploys: the encoder on the serving path it would choose, costs calibrated to
        # the ranking.
        model = TerrainCostModel(self.visual, util, tuple(rank_costs), self.calibration, speeds=self.speeds)
        self.served_path = model.report.chosen
        return model.patch_cost


def rca_cost(head, lo: float, hi: float):
    """The RCA-like baseline's patch cost: predicted vibration energy scaled by its 2-98 % training range."""
    return lambda p: np.clip((predict(head, p) - lo) / max(hi - lo, 1e-6), 0, 1)


def supervised_cost(classifier, classes: list[str], ranks: dict[str, int]):
    """The oracle's patch cost: class probabilities times each class's rank (``ranks``; absent: last)."""
    worst = max(ranks.values())
    class_cost = np.array([ranks.get(t, worst) for t in classes], dtype=float) / max(worst, 1)
    return lambda p: predict(classifier, p, probabilities=True) @ class_cost


def run_trial(spec: WorldSpec, method_cost, seed: int, settings: PlannerSettings, timeout_s: float) -> tuple:
    rng = np.random.default_rng(seed)
    with Scene(spec, seed=seed, renderer="auto") as scene:
        xy, yaw = start_pose(spec, rng)
        robot = HuskyRobot(scene, xy, yaw, rng)
        crowd = Crowd(scene, rng) if spec.has_people else None
        result = navigate(scene, robot, spec.goal.center, spec.goal.radius_m, method_cost, settings,
                          timeout_s=timeout_s, crowd=crowd)
    return xy, result


def generated_worlds(count: int, first_seed: int, cache: Path) -> list[tuple[int, Path]]:
    """``count`` generated worlds (``alignav sim generate``) of seeds ``first_seed`` on, written under the cache
    so that any trial can be replayed from its file (or regenerated from its seed)."""
    import yaml

    from alignav.sim.generate import generate_world
    terrains = load_world("collection").terrains()  # what the models were trained on
    out = []
    for s in range(first_seed, first_seed + count):
        path = cache / "generated" / f"generated_{s}.yaml"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(yaml.safe_dump(generate_world(s, terrains), sort_keys=False))
        out.append((s, path))
    return out


def main(out: str, worlds: list[str], trials: int, cache: str, epochs: int, methods: list[str], seed: int = 0,
         generated: int = 0, generated_seed: int = 1000, serve_arch: str | None = SERVE_ARCH) -> int:
    from alignav.bench.plots import draw_world_map
    models = CostModels(Path(cache), epochs, seed, serve_arch)
    settings = PlannerSettings()
    results = {"worlds": {}, "settings": settings.to_dict(), "trials": trials, "training_seed": seed}
    out_path = Path(out)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    runs: list[tuple[str | Path, int | None]] = [(w, None) for w in worlds]
    runs += [(path, s) for s, path in generated_worlds(generated, generated_seed, Path(cache))]
    for w, world_seed in runs:
        spec = load_world(w)
        ref = reference_path(spec, spec.start.center)
        # Time for three times the reference route (a detour is longer than the straight line) at 0.9 m/s.
        route_m = max(float(np.hypot(*(np.array(spec.goal.center) - spec.start.center))),
                      float(np.linalg.norm(np.diff(ref, axis=0), axis=1).sum()))
        timeout = 3.0 * route_m / 0.9 + 20.0
        results["worlds"][spec.name] = entry = {} if world_seed is None else {"world_seed": world_seed,
                                                                              "world_file": str(w)}
        paths, people = {"reference": ref}, None
        for method in [m for m in NAV_METHODS if m in methods]:
            cost = models.cost_function(method, spec)
            per = []
            for t in range(trials):
                start_xy, res = run_trial(spec, cost, 1000 + t, settings, timeout)
                m = path_metrics(spec, res.path, res.terrains, res.reached, reference_path(spec, start_xy),
                                 res.collisions)
                if spec.has_people:
                    m |= {"collisions": res.collisions, "min_person_distance_m": res.min_person_distance_m,
                          "waits": res.waits}
                per.append(m | {"plan_ms_median": float(np.median(res.plan_ms)) if res.plan_ms else 0.0})
                if t == 0:
                    paths[method] = res.path[:, :2]
                    if res.people is not None:  # the people as the last method's first trial met them
                        people = (f"people ({method}, trial 0)", res.people)
                log.info("%-18s %-10s trial %d: success %s  reached %s  aligned %.1f%%  hausdorff %.2f m", spec.name,
                         method, t, m["success"], m["reached"], m["aligned_pct"], m["hausdorff_m"])
            entry[method] = {
                "successes": int(sum(p["success"] for p in per)), "trials": trials,
                "hausdorff_m": float(np.mean([p["hausdorff_m"] for p in per])),
                "aligned_pct": float(np.mean([p["aligned_pct"] for p in per])), "per_trial": per}
            if spec.has_people:
                entry[method] |= {"collisions": int(sum(p["collisions"] for p in per)),
                                  "min_person_distance_m": float(min(p["min_person_distance_m"] for p in per))}
        # Hand-made worlds' maps go beside the results; generated ones' beside their world files.
        where = out_path.parent / f"navigation_{spec.name}.png" if world_seed is None else Path(w).with_suffix(".png")
        draw_world_map(spec, where, paths, people)
    if generated:
        results["generated"] = {"count": generated, "first_seed": generated_seed, "methods": {
            m: {"successes": sum(w[m]["successes"] for w in results["worlds"].values() if "world_seed" in w and m in w),
                "trials": sum(w[m]["trials"] for w in results["worlds"].values() if "world_seed" in w and m in w)}
            for m in NAV_METHODS if m in methods}}
    results["sterling_served_path"] = models.served_path  # the encoder's serving path, as the server would choose
    results["visual_arch"] = models.visual_arch  # the served (distilled) encoder's
    results["trained_arch"] = VISUAL_ARCH
    return save(out, results, markdown)


def markdown(r: dict) -> str:
    methods = [m for m in NAV_METHODS if any(m in w for w in r["worlds"].values())]
    trained = f", distilled from {r['trained_arch']}" if r.get("trained_arch", r.get("visual_arch")) != r.get("visual_arch") else ""
    served = f" STERLING's encoder ({r.get('visual_arch', 'stride2-4stage')}{trained}) served as " \
        f"{r['sterling_served_path']}." if r.get("sterling_served_path") else ""
    lines = [f"Successes out of {r['trials']} trials (mean aligned %, mean Hausdorff m) per world; models trained "
             f"at seed {r.get('training_seed', 0)}.{served}", "",
             "| world | " + " | ".join(methods) + " |", "| --- " * (len(methods) + 1) + "|"]
    for name, w in r["worlds"].items():
        cells = [f"{w[m]['successes']}/{w[m]['trials']} ({w[m]['aligned_pct']:.1f}%, {w[m]['hausdorff_m']:.2f} m"
                 + (f"; {w[m]['collisions']} contacts, nearest {w[m]['min_person_distance_m']:.2f} m"
                    if "collisions" in w[m] else "") + ")" if m in w else "" for m in methods]
        label = f"{name} (seed {w['world_seed']})" if "world_seed" in w else name
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    g = r.get("generated")
    if g:
        totals = ", ".join(f"{m} {v['successes']}/{v['trials']} ({100.0 * v['successes'] / max(v['trials'], 1):.0f} %)"
                           for m, v in g["methods"].items())
        lines += ["", f"Generated worlds (`alignav sim generate`, seeds {g['first_seed']} to "
                      f"{g['first_seed'] + g['count'] - 1}): {totals}."]
    return "\n".join(lines) + "\n"


