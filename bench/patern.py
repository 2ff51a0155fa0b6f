"""PATERN benchmark (the thesis's two PATERN tables, in simulation).

    alignav bench patern --out bench/results/patern.json [--world W ...] [--trials 5]

Pre-adaptation data: exploration runs in ``patern_collection`` (cement, grass and marble rocks in
daylight; the operator's order cement > grass > marble rocks). Evaluation worlds, as the thesis's
environments: ``patern_known`` (1, known terrains only), ``patern_pebble`` (2, pebble pavement: looks
new, feels like cement), ``patern_bush`` (3, bush and tree shadows) and both again at night.

Methods: ``geometric`` (alpha = 1); ``rca`` and ``supervised`` trained on the pre-adaptation data plus
daytime runs on the novel terrains (``patern_novel_collection``), as the thesis's baselines were; the
supervised oracle is a terrain classifier on tags with the cost from the world's full ranking;
``patern_minus`` (PATERN-: triplet encoders on the three known terrains, u_vis from their ranking) and
``patern_plus`` (PATERN+: runs in the evaluation world itself are the adaptation set;
each of its feel clusters inherits the preference of the nearest known terrain within the threshold,
f_vis and u_vis are retrained). A cluster with no known terrain near is put to the scripted operator
(the world's preference of its majority tag) and counted in ``operator_queries``. As in the thesis,
PATERN+ is not run in environment 1 (nothing there is new). The adaptation set of a world is two 60 s
exploration runs in it (the robot's experience of the place).

Per world and method: successes, mean Hausdorff distance to the reference path and mean percentage of
the path on preference-aligned terrain, shaped like the navigation benchmark's JSON, plus
``world_kinds`` and each PATERN+ extrapolation report.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from alignav.bench.navigation import path_metrics, rca_cost, reference_path, run_trial, supervised_cost, terrain_ranks
from alignav.bench.report import save
from alignav.bench.representation import dataset_for, recordings
from alignav.models.clustering import majority_tags
from alignav.models.costmodel import TerrainCostModel
from alignav.models.encoders import calibration_sample
from alignav.models.patern import (
    PaternConfig,
    PaternModel,
    PaternVisualEncoder,
    ProprioEncoder,
    aggregate_labels,
    encode_proprio,
    encode_visual,
    extrapolate,
    train_patern_minus,
    train_patern_plus,
)
from alignav.models.planner import PlannerSettings
from alignav.models.serving import SpeedTable
from alignav.models.spectra import renormalise
from alignav.models.supervised import PatchHead, predict, train_patch_head, vibration_energy
from alignav.models.utility import UtilityMLP, groups_of, rank_of
from alignav.sim.worlds import WorldSpec, load_world
from alignav.store.datasets import Dataset, open_dataset
from alignav.store.registry import load_checkpoint
from alignav.workers.clustering import representative_views

from .catalog import PATERN_METHODS

PRE_WORLD, NOVEL_WORLD = "patern_collection", "patern_novel_collection"
KNOWN_TERRAINS = ("cement", "grass", "marble_rocks")
THESIS_ENV = {"patern_known": "1", "patern_pebble": "2-D", "patern_pebble_night": "2-N", "patern_bush": "3-D",
              "patern_bush_night": "3-N"}


def world_kind(spec: WorldSpec) -> dict:
    """Novel: a terrain outside the pre-adaptation set, or known terrain under new looks (tree shadows)."""
    return {"novel": bool(set(spec.terrains()) - set(KNOWN_TERRAINS) or spec.shadows), "night": spec.lighting == "night"}


@dataclass
class Samples:
    """Views, one representative view per sample, IPT spectra (on the pre-adaptation scale) and tags."""

    views: np.ndarray
    offsets: np.ndarray
    patches: np.ndarray
    ipt: np.ndarray
    tags: np.ndarray

    @staticmethod
    def of(ds: Dataset, scale: Dataset | None = None) -> Samples:
        ipt = ds.ipt
        if scale is not None:
            m, s = ds.manifest["ipt"], scale.manifest["ipt"]
            ipt = renormalise(ipt, np.array(m["min"]), np.array(m["max"]), np.array(s["min"]), np.array(s["max"]))
        return Samples(np.asarray(ds.views), ds.offsets, representative_views(ds), np.asarray(ipt), np.array(ds.tags))

    def __add__(self, other: Samples) -> Samples:
        return Samples(np.concatenate([self.views, other.views]),
                       np.concatenate([self.offsets[:-1], other.offsets + self.offsets[-1]]),
                       np.concatenate([self.patches, other.patches]), np.concatenate([self.ipt, other.ipt]),
                       np.concatenate([self.tags, other.tags]))


def scripted_operator_rank(tag: str | None, world_rank: dict[str, int], known: dict[str, int]) -> float:
    """Where the scripted operator ranks a novel terrain it is asked about, on the known ranking's scale.

    It knows the world's order (``world_rank``: tag -> rank there) and the known terrains' ranks (``known``:
    tag -> label rank). A tag the world ranks with a known terrain ties with it. One the world ranks below
    every known terrain in it is as bad as the worst known terrain: tied with it, so the ranks the planner
    already prices keep their costs (a new group below them would re-price grass from 0.5 to 0.33 of the
    cost scale). Between two known terrains it gets a rank of its own between theirs."""
    rank = world_rank.get(tag, max(world_rank.values()))
    present = {world_rank[t]: known[t] for t in known if t in world_rank}
    if rank in present:
        return present[rank]
    above = [r for w, r in present.items() if w < rank]
    below = [r for w, r in present.items() if w > rank]
    if not below:
        return max(known.values())
    if not above:
        return min(known.values())
    return (max(above) + min(below)) / 2


def cost_function(model: PaternModel, patches: np.ndarray, seed: int = 0, shape: str = "rank",
                  speeds: SpeedTable | None = None):
    """The planner's patch cost of a PATERN model as the server deploys it: its encoder on the serving path the
    server would choose (``models.serving``; ``speeds``: timings already measured), int8 ones calibrated on
    256 of ``patches`` (PATERN-: its training patches; PATERN+: the adaptation set's), costs calibrated to the
    ranking (``rank``: each ranked group's mean C at rank / (groups - 1),
    ``models.utility.rank_calibrated_cost``). ``exp`` (for comparison, not served): only the best and worst
    groups' means are kept, so C = exp(-u) is rescaled between them and a middle rank costs whatever
    exp(-u) makes of its utility gap (0.16 for PATERN-'s 3.48 / 2.09 / 0.50)."""
    calibration = calibration_sample(patches, seed=seed)
    rank_costs = tuple(model.rank_costs)
    if shape == "exp":
        rank_costs = (rank_costs[0], rank_costs[-1])
    return TerrainCostModel(model.visual, model.u_vis, rank_costs, calibration, speeds=speeds).patch_cost


def _patern_state(model: PaternModel) -> dict:
    """A PaternModel as state dicts and plain values (what ``load_checkpoint`` reads back)."""
    return {"visual": model.visual.state_dict(), "proprio": model.proprio.state_dict(), "u_vis": model.u_vis.state_dict(),
            "u_pro": model.u_pro.state_dict(), "groups": model.groups, "rank_costs": list(model.rank_costs)}


def _patern_from(blob: dict) -> PaternModel:
    visual, proprio = PaternVisualEncoder(), ProprioEncoder(blob["proprio"]["net.0.weight"].shape[1])
    u_vis, u_pro = (UtilityMLP(blob[k]["net.0.weight"].shape[1]) for k in ("u_vis", "u_pro"))
    for net, key in ((visual, "visual"), (proprio, "proprio"), (u_vis, "u_vis"), (u_pro, "u_pro")):
        net.load_state_dict(blob[key])
        net.eval()
    return PaternModel(visual, proprio, u_vis, u_pro, blob["groups"], tuple(blob["rank_costs"]))


class Methods:
    def __init__(self, cache: Path, config: PaternConfig, seed: int = 0, cost_shape: str = "rank"):
        self.cache, self.config, self.seed, self.cost_shape = cache, config, seed, cost_shape
        self.speeds = SpeedTable()  # the serving paths, timed once for every world
        pre_ds = open_dataset(dataset_for(recordings(PRE_WORLD, [1, 2, 3, 4], 60.0, cache), "patern-pre-4x60s", cache))
        self.pre_ds = pre_ds
        self.pre = Samples.of(pre_ds)
        pref = load_world(PRE_WORLD).preference_rank()
        self.label_names = sorted(set(map(str, self.pre.tags)))
        self.labels = np.array([self.label_names.index(t) for t in self.pre.tags])
        self.groups = groups_of({i: pref[t] for i, t in enumerate(self.label_names)})
        # State dicts (".state.pt"), read weights-only; the older ".pt" caches pickled whole objects.
        cached = cache / "models" / (f"{pre_ds.root.name}-patern-minus-rank-v{config.visual_steps}"
                                     f"-p{config.proprio_steps}-s{seed}.state.pt")
        if cached.exists():
            self.minus = _patern_from(load_checkpoint(cached))
        else:
            print(f"PATERN-: training on {len(self.labels)} samples of {self.label_names}", flush=True)
            self.minus = train_patern_minus(self.pre.views, self.pre.offsets, self.pre.patches, self.pre.ipt,
                                            self.labels, self.groups, config)
            cached.parent.mkdir(parents=True, exist_ok=True)
            torch.save(_patern_state(self.minus), cached)
        self._baseline_data = self._classifier = self._rca = None
        self.reports: dict[str, dict] = {}

    def _novel_dataset(self) -> Path:
        """The baselines' daytime runs on the novel terrains (recorded and built once)."""
        return dataset_for(recordings(NOVEL_WORLD, [1, 2, 3, 4], 60.0, self.cache), "patern-novel-4x60s", self.cache)

    def baseline_data(self) -> Samples:
        if self._baseline_data is None:
            self._baseline_data = self.pre + Samples.of(open_dataset(self._novel_dataset()))
        return self._baseline_data

    def _cached(self, name: str, train) -> tuple:
        """A baseline's trained head and the plain values that go with it (class names, a cost range) from the
        cache, or trained and saved there (they take minutes): ``train()`` returns (head, *values)."""
        key = f"{self.pre_ds.root.name}+{self._novel_dataset().name}"
        path = self.cache / "models" / f"{key}-patern-{name}-s{self.seed}.state.pt"
        if path.exists():
            blob = load_checkpoint(path)
            head = PatchHead(blob["head"]["head.weight"].shape[0])
            head.load_state_dict(blob["head"])
            return (head.eval(), *blob["values"])
        head, *values = train()
        path.parent.mkdir(parents=True, exist_ok=True)
        torch.save({"head": head.state_dict(), "values": values}, path)
        return (head, *values)

    def classifier(self):
        if self._classifier is None:
            d = self.baseline_data()
            classes = sorted(set(map(str, d.tags)))
            self._classifier = self._cached("supervised", lambda: (train_patch_head(
                d.views, d.offsets, np.array([classes.index(t) for t in d.tags]), classify=True, epochs=30, lr=3e-4,
                seed=self.seed), classes))
        return self._classifier

    def rca(self):
        if self._rca is None:
            self._rca = self._cached("rca", self._train_rca)
        return self._rca

    def _train_rca(self):
        d = self.baseline_data()
        channels = self.pre_ds.manifest["ipt"]["channels"]
        az = channels.index("imu.az")
        energy = vibration_energy(d.ipt, az, self.pre_ds.manifest["ipt"]["valid_bins"][az])
        head = train_patch_head(d.views, d.offsets, energy.astype(np.float32), classify=False, epochs=15, seed=self.seed)
        pred = predict(head, d.patches)
        return head, float(np.percentile(pred, 2)), float(np.percentile(pred, 98))

    def patern_plus(self, spec: WorldSpec) -> tuple[PaternModel, np.ndarray]:
        """Adapt PATERN- to this world from exploration runs in it; returns PATERN+ and the adaptation set's
        patches (the int8 encoder is calibrated on the ground it will serve). The report goes to ``self.reports``."""
        # The robot's experience of the new place: two exploration runs in it, driven as the pre-adaptation
        # data was (on smooth ground the feel is mostly the robot's own motion, so a different way of driving,
        # e.g. a steady 0.8 m/s along the route, moves cement's feel halfway to grass's).
        bags = recordings(spec.source or spec.name, [11, 12], 60.0, self.cache)
        ds = open_dataset(dataset_for(bags, f"patern-adapt-{spec.name}-2x60s", self.cache))
        new = Samples.of(ds, scale=self.pre_ds)
        ranks = rank_of(self.groups)
        ex = extrapolate(encode_proprio(self.minus.proprio, self.pre.ipt), self.labels,
                         encode_proprio(self.minus.proprio, new.ipt), encode_visual(self.minus.visual, self.pre.patches),
                         encode_visual(self.minus.visual, new.patches), self.config, ranks)
        labels = aggregate_labels(self.labels, len(new.tags), ex)
        n_known = len(self.label_names)
        world_rank = terrain_ranks(spec)
        major = majority_tags(_cluster_of(ex, len(new.tags)), new.tags)  # evaluation only: the report's 'mostly'
        known = {self.label_names[c]: ranks[c] for c in ranks}
        report, queries = [], 0
        for e in ex:
            names, counts = np.unique(new.tags[e.members], return_counts=True)
            entry = {"cluster": e.cluster, "size": len(e.members), "majority_tag": major.get(e.cluster),
                     "tags": {str(a): int(b) for a, b in zip(names, counts)},
                     "nearest_known": self.label_names[e.nearest_known], "distance": round(e.distance, 3),
                     "runner_up": None if e.runner_up is None else self.label_names[e.runner_up],
                     "runner_up_distance": None if e.runner_up is None else round(e.runner_up_distance, 3),
                     "ambiguous": e.ambiguous,
                     "visual_nearest": self.label_names[e.visual_nearest],
                     "visual_agreement": round(e.visual_agreement, 3), "visually_novel": e.visually_novel}
            if e.needs_operator:
                # The scripted operator answers: the cluster becomes its own label, ranked by its majority tag.
                queries += 1
                label = n_known + queries - 1
                labels[len(self.labels) + e.members] = label
                ranks[label] = scripted_operator_rank(major.get(e.cluster), world_rank, known)
                entry |= {"inherited": None, "needs_operator": True,
                          "operator_rank": ranks[label]}
            else:
                entry |= {"inherited": self.label_names[e.inherited], "needs_operator": False}
            report.append(entry)
        agg = self.pre + new
        plus = train_patern_plus(self.minus, agg.views, agg.offsets, agg.patches, agg.ipt, labels,
                                 groups_of(ranks), self.config)
        self.reports[spec.name] = {"clusters": report, "operator_queries": queries, "adaptation_samples": len(new.tags),
                                   "threshold": self.config.threshold}
        for r in report:
            print(f"  {spec.name}: feel cluster {r['cluster']} ({r['size']} samples, mostly {r['majority_tag']}): "
                  f"nearest {r['nearest_known']} at {r['distance']:.2f} (then {r['runner_up']} at "
                  f"{float('nan') if r['runner_up_distance'] is None else r['runner_up_distance']:.2f}) -> "
                  f"{r['inherited'] or 'needs the operator'}", flush=True)
        return plus, new.patches

    def cost_function(self, method: str, spec: WorldSpec):
        if method == "geometric":
            return None
        if method == "rca":
            return rca_cost(*self.rca())
        if method == "supervised":
            return supervised_cost(*self.classifier(), terrain_ranks(spec))
        if method == "patern_minus":
            return cost_function(self.minus, self.pre.patches, self.seed, self.cost_shape, self.speeds)
        plus, patches = self.patern_plus(spec)
        return cost_function(plus, patches, self.seed, self.cost_shape, self.speeds)


def _cluster_of(ex, n: int) -> np.ndarray:
    out = np.full(n, -1)
    for e in ex:
        out[e.members] = e.cluster
    return out


def main(out: str, worlds: list[str], trials: int, cache: str, methods: list[str], seed: int = 0,
         visual_steps: int = 600, cost_shape: str = "rank") -> int:
    from alignav.bench.plots import draw_world_map
    config = PaternConfig(seed=seed, visual_steps=visual_steps)
    models = Methods(Path(cache), config, seed, cost_shape)
    settings = PlannerSettings()
    results = {"worlds": {}, "world_kinds": {}, "settings": settings.to_dict(), "patern": config.to_dict(),
               "patern_cost_shape": cost_shape,
               "trials": trials, "pre_adaptation": {"world": PRE_WORLD, "terrains": models.label_names,
                                                    "samples": len(models.labels)}}
    out_path = Path(out)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    for w in worlds:
        spec = load_world(w)
        kind = world_kind(spec)
        results["world_kinds"][spec.name] = kind
        results["worlds"][spec.name] = {}
        straight = float(np.hypot(*(np.array(spec.goal.center) - spec.start.center)))
        timeout = 3.0 * straight / 0.9 + 20.0
        paths = {"reference": reference_path(spec, spec.start.center)}
        for method in [m for m in PATERN_METHODS if m in methods]:
            if method == "patern_plus" and not (kind["novel"] or kind["night"]):
                continue  # as in the thesis: nothing to adapt to in environment 1
            cost = models.cost_function(method, spec)
            per = []
            for t in range(trials):
                start_xy, res = run_trial(spec, cost, 1000 + t, settings, timeout)
                m = path_metrics(spec, res.path, res.terrains, res.reached, reference_path(spec, start_xy))
                per.append(m)
                if t == 0:
                    paths[method] = res.path[:, :2]
                print(f"{spec.name:20s} {method:12s} trial {t}: success {m['success']}  reached {m['reached']}  "
                      f"aligned {m['aligned_pct']:.1f}%  hausdorff {m['hausdorff_m']:.2f} m", flush=True)
            results["worlds"][spec.name][method] = {
                "successes": int(sum(p["success"] for p in per)), "trials": trials,
                "hausdorff_m": float(np.mean([p["hausdorff_m"] for p in per])),
                "aligned_pct": float(np.mean([p["aligned_pct"] for p in per])), "per_trial": per}
        draw_world_map(spec, out_path.parent / f"{out_path.stem}_{spec.name}.png", paths)
    results["extrapolation"] = models.reports
    return save(out, results, markdown)


def markdown(r: dict) -> str:
    worlds = list(r["worlds"])
    methods = [m for m in PATERN_METHODS if any(m in r["worlds"][w] for w in worlds)]
    head = "| approach | " + " | ".join(f"{THESIS_ENV.get(w, w)} ({w})" for w in worlds) + " |"
    rule = "| --- " * (len(worlds) + 1) + "|"
    shape = r.get("patern_cost_shape", "rank")
    out = [f"PATERN's planner cost: {'calibrated per rank, as served' if shape == 'rank' else shape + ' (not served)'} "
           f"(--cost-shape {shape}).", ""]
    for title, key, fmt in (("Mean Hausdorff distance to the reference path (m).", "hausdorff_m", "{:.2f}"),
                            ("Mean percentage of the path on preference-aligned terrain.", "aligned_pct", "{:.1f}%"),
                            ("Successes (reached the goal, never on terrain less preferred than the reference path's).",
                             "successes", "{}")):
        out += [title, "", head, rule]
        for m in methods:
            cells = [(fmt.format(r["worlds"][w][m][key]) + (f"/{r['worlds'][w][m]['trials']}" if key == "successes" else ""))
                     if m in r["worlds"][w] else "-" for w in worlds]
            out.append(f"| {m} | " + " | ".join(cells) + " |")
        out.append("")
    if not r.get("extrapolation"):  # PATERN+ was not among the methods run
        return "\n".join(out)
    out += ["PATERN+ extrapolation (feel clusters of each adaptation set):", "",
            "| world | cluster | samples | mostly | nearest known | distance | runner-up (distance) | inherited |",
            "| --- " * 8 + "|"]
    for w, rep in r["extrapolation"].items():
        for c in rep["clusters"]:
            runner = f"{c['runner_up']} ({c['runner_up_distance']:.2f})" if c.get("runner_up") is not None else "-"
            verdict = (c["inherited"] if c["inherited"] is not None else
                       "needs the operator: ambiguous" if c.get("ambiguous") else "needs the operator")
            out.append(f"| {w} | {c['cluster']} | {c['size']} | {c['majority_tag']} | {c['nearest_known']} | "
                       f"{c['distance']:.2f} | {runner} | {verdict} |")
    return "\n".join(out) + "\n"
