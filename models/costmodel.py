"""The deployed cost model and one planning step: camera frame -> costmap -> arcs -> command.

A cost model is a trained visual encoder f_v plus the utility u fitted from an operator's ranking; the
terrain cost of a patch is C(u(f_v(patch))), calibrated to the ranking: the best clusters cost 0, the worst
1, and each rank in between what its place says (the planner's terrain term works in [0, 1]). Server,
simulator and benchmarks all plan with ``plan_frame`` so they measure the same step.
"""

from __future__ import annotations

from dataclasses import InitVar, dataclass, field

import numpy as np
import torch
from torch import nn

from .costmap import CostmapProjector, CostmapSpec, StreamCellCosts, terrain_cost_grid, to_nav2
from .encoders import prepare_patches
from .planner import Plan, PlannerSettings, choose_arc, with_people
from .serving import Encoder, ServingReport, SpeedTable, choose_serving
from .utility import UtilityMLP, rank_calibrated_cost


@dataclass
class TerrainCostModel:
    """calibration: uint8 patches the serving paths are calibrated and checked on (None: float32 only);
    serving: "auto" (the fastest path that keeps the representation, measured here) or a path's name;
    speeds: timings already measured in this process (``serving.SpeedTable``), reused by architecture."""

    visual: nn.Module  # the trained visual encoder (float32); ``encoder`` serves it
    utility: UtilityMLP
    rank_costs: tuple[float, ...]  # mean C of each ranked group of clusters, best first
    calibration: InitVar[np.ndarray | None] = None
    serving: InitVar[str] = "auto"
    speeds: InitVar[SpeedTable | None] = None
    encoder: Encoder = field(init=False)
    report: ServingReport = field(init=False)

    def __post_init__(self, calibration: np.ndarray | None, serving: str, speeds: SpeedTable | None):
        self.encoder, self.report = choose_serving(self.visual, calibration, serving, speeds=speeds)
        self.utility.eval()

    @torch.no_grad()
    def patch_cost(self, patches: np.ndarray) -> np.ndarray:
        """uint8 ``[N, 64, 64, 3]`` -> cost in [0, 1] per patch."""
        if len(patches) == 0:
            return np.zeros(0, np.float32)
        u = self.utility(self.encoder(prepare_patches(patches))).numpy()
        return rank_calibrated_cost(u, self.rank_costs)


def grid_lookup(grid: np.ndarray, spec: CostmapSpec):
    """A ``cost_at(points_base)`` for the planner over one costmap grid (NaN outside it or where unseen)."""
    rows, cols = spec.shape

    def cost_at(pts: np.ndarray) -> np.ndarray:
        j = np.floor((pts[:, 0] - spec.x_range_m[0]) / spec.resolution_m).astype(int)
        i = np.floor((pts[:, 1] - spec.y_range_m[0]) / spec.resolution_m).astype(int)
        ok = (i >= 0) & (i < rows) & (j >= 0) & (j < cols)
        out = np.full(len(pts), np.nan, dtype=np.float32)
        out[ok] = grid[i[ok], j[ok]]
        return out
    return cost_at


def plan_on_grid(grid: np.ndarray, goal_base_xy: np.ndarray, obstacles_xy: np.ndarray, spec: CostmapSpec,
                 settings: PlannerSettings = PlannerSettings(), people: np.ndarray | None = None,
                 may_wait: bool = True) -> Plan:
    """The arcs scored on a base-frame cost grid (NaN = unseen), the goal and the laser's points; ``people``
    (a tracker's ``(x, y, vx, vy) [N, 4]``, base frame; None: none tracked) add their cost, and the robot
    stands for them unless ``may_wait`` is False (``GiveWay``)."""
    cost_at = grid_lookup(grid, spec)
    if people is None:
        return choose_arc(np.asarray(goal_base_xy, float), obstacles_xy, cost_at, settings)
    people = np.asarray(people, dtype=np.float64).reshape(-1, 4)
    return choose_arc(np.asarray(goal_base_xy, float), obstacles_xy, with_people(cost_at, people, settings), settings,
                      people_xy=people[:, :2] if may_wait else None)


def plan_frame(image: np.ndarray, goal_base_xy: np.ndarray, obstacles_xy: np.ndarray, model: TerrainCostModel,
               projector: CostmapProjector, settings: PlannerSettings = PlannerSettings(),
               stream: StreamCellCosts | None = None, pose: tuple[float, float, float] | None = None,
               owner: object = None, people: np.ndarray | None = None, may_wait: bool = True
               ) -> tuple[Plan, np.ndarray, int]:
    """One planning step on an RGB frame; returns the plan, the float cost grid (NaN = unseen) and how many
    cells' patches were encoded; ``people`` and ``may_wait`` as for ``plan_on_grid``.
    stream and pose (odometry, of this frame): encode only the cells the stream has not costed yet, under
    ``owner`` (what made the costs: the stream forgets them when it changes)."""
    if stream is not None and pose is not None:
        grid, encoded = stream.cost_grid(projector, image, pose, model.patch_cost, owner)
    else:
        grid, encoded = terrain_cost_grid(projector, image, model.patch_cost), len(projector.visible_index)
    return plan_on_grid(grid, goal_base_xy, obstacles_xy, projector.spec, settings, people, may_wait), grid, encoded


def costmap_message(grid: np.ndarray, spec: CostmapSpec) -> dict:
    """The DESIGN.md costmap contract's metadata and the Nav2 uint8 cells (row-major, row 0 at min y)."""
    rows, cols = spec.shape
    return {"frame": "base_link", "resolution_m": spec.resolution_m, "width": cols, "height": rows,
            "origin": {"x": spec.x_range_m[0], "y": spec.y_range_m[0], "yaw": 0.0},
            "cells": to_nav2(grid)}
