"""What the cost queries keep loaded between requests: cost models, the deployed model's row, costmap projectors.

Loading a cost model (an encoder, int8-calibrated, and a fitted utility) takes a second or more, so the
few used last stay loaded: the deployed one, a previewed ranking about to be deployed, the one a rollback
returns to. The active deployment itself is read from the DB per query (any replica sees a switch at once);
only the model row behind a deployment is kept, by the deployment's sequence number. One lock guards it
all: a model is loaded once even when many queries ask for it together.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable

from alignav.models.costmap import CostmapProjector, CostmapSpec
from alignav.models.costmodel import TerrainCostModel
from alignav.models.profile import RobotProfile
from alignav.models.serving import ServingReport

from .db import Deployment, Model
from .errors import InvalidRequest

LoadCostModel = Callable[[str, int], TerrainCostModel]  # (model id, utility revision) -> loaded


class CostCache:
    def __init__(self, load: LoadCostModel, keep: int = 4):
        self._load = load
        self._keep = keep
        self._lock = threading.Lock()
        self._models: OrderedDict[tuple[str, int], TerrainCostModel] = OrderedDict()  # least recently used first
        self._deployed: tuple[int, Model] | None = None  # (deployment seq, its model row)
        self._projectors: dict[str, CostmapProjector] = {}

    def cost_model(self, model_id: str, revision: int) -> TerrainCostModel:
        """A model's encoder under one fitted utility, loaded once and kept while it is among the last few used."""
        with self._lock:
            return self._cost_model(model_id, revision)

    def deployed(self, dep: Deployment, model_row: Callable[[str], Model]) -> tuple[Model, TerrainCostModel]:
        """The model row and cost model of ``dep``; ``model_row(id)`` reads the row when the deployment changed."""
        with self._lock:
            if self._deployed is None or self._deployed[0] != dep.seq:
                self._deployed = (dep.seq, model_row(dep.model_id))
            return self._deployed[1], self._cost_model(dep.model_id, dep.utility_revision)

    def projector(self, profile: RobotProfile) -> CostmapProjector:
        """The costmap projector of a profile's camera (fixed intrinsics needed), built once."""
        with self._lock:
            if profile.name not in self._projectors:
                if profile.K is None:
                    raise InvalidRequest(f"profile {profile.name!r} gives no camera.K; frames need fixed intrinsics")
                self._projectors[profile.name] = CostmapProjector(profile.camera(), CostmapSpec())
            return self._projectors[profile.name]

    def loaded(self) -> list[tuple[str, int]]:
        """(model id, utility revision) of the cost models held, least recently used first."""
        with self._lock:
            return list(self._models)

    def serving(self) -> dict[tuple[str, int], ServingReport]:
        """How each cost model held serves its encoder (what was measured when it loaded)."""
        with self._lock:
            return {key: model.report for key, model in self._models.items()}

    def _cost_model(self, model_id: str, revision: int) -> TerrainCostModel:
        key = (model_id, revision)
        if key in self._models:
            self._models.move_to_end(key)
            return self._models[key]
        model = self._load(model_id, revision)
        if len(self._models) >= self._keep:
            self._models.popitem(last=False)
        self._models[key] = model
        return model
