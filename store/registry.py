"""Reading model artifacts back: the trained networks, and the deployable cost model (encoder + utility)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from alignav.models.costmodel import TerrainCostModel
from alignav.models.encoders import VISUAL_ARCH
from alignav.models.errors import ModelError
from alignav.models.patern import PATERN_VISUAL_ARCH, PaternNetworks
from alignav.models.sterling import TerrainModel
from alignav.models.utility import UtilityMLP, rank_costs_of


def load_model(model_dir: str | Path) -> TerrainModel | PaternNetworks:
    """The trained networks of a complete model artifact (eval mode); ``.visual`` is the deployed encoder."""
    path = Path(model_dir) / "weights.pt"
    if not path.exists():
        raise ModelError(f"{model_dir}: not a complete model artifact (no weights.pt)")
    blob = torch.load(path, weights_only=False)
    if blob.get("method") == "patern":
        # Before the field, PATERN's f_vis took patches as they came (no lift of dark ones): the same weights
        # under today's input would give other costs, so such an artifact is refused, not misread.
        arch = blob.get("visual_arch", "conv5x5x3")
        if arch != PATERN_VISUAL_ARCH:
            raise ModelError(f"{model_dir}: adapted with PATERN encoder {arch!r}, this version runs "
                             f"{PATERN_VISUAL_ARCH!r}: adapt its base again")
        nets = PaternNetworks(blob["proprio_in"])
        nets.load_state_dict(blob["state"])
        return nets.eval()
    if blob.get("visual_arch", "stride2-4stage") != VISUAL_ARCH:  # artifacts before the field was added
        raise ModelError(f"{model_dir}: trained with visual encoder {blob.get('visual_arch', 'stride2-4stage')!r}, "
                         f"this version runs {VISUAL_ARCH!r}: retrain it")
    model = TerrainModel(blob["method"], blob["modalities"])
    model.load_state_dict(blob["state"])
    model.eval()
    return model


def load_cost_model(model_dir: str | Path, utility_dir: str | Path) -> TerrainCostModel:
    """The deployable cost model: the model's visual encoder and a fitted utility with its calibration."""
    utility_dir = Path(utility_dir)
    if not (utility_dir / "utility.pt").exists():
        raise ModelError(f"{utility_dir}: no fitted utility (utility.pt)")
    blob = torch.load(utility_dir / "utility.pt", weights_only=False)
    utility = UtilityMLP(blob["state"]["net.0.weight"].shape[1])  # 64-d STERLING or 8-d PATERN representations
    utility.load_state_dict(blob["state"])
    cal = json.loads((utility_dir / "utility.json").read_text())["calibration"]
    patches = Path(model_dir) / "calibration_views.npy"
    return TerrainCostModel(load_model(model_dir).visual, utility, tuple(rank_costs_of(cal)),
                            np.load(patches) if patches.exists() else None)
