"""Reading model artifacts back: the trained networks, and the deployable cost model (encoder + utility).

Every ``.pt`` file alignav writes (weights, utilities, training checkpoints, the benchmarks' caches) holds
only tensors, dicts, lists, tuples, numbers and strings, and is read with ``torch.load(weights_only=True)``
(``load_checkpoint``): a file holding any other pickled object is refused, never run. Modules are rebuilt
from their constructor arguments and state dicts.
"""

from __future__ import annotations

import json
import pickle
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from alignav.models.config import VISUAL_ARCHS
from alignav.models.encoders import VisualEncoder
from alignav.models.errors import ModelError
from alignav.models.patern import PATERN_VISUAL_ARCH, PaternNetworks
from alignav.models.sterling import TerrainModel
from alignav.models.utility import UtilityMLP, rank_costs_of

if TYPE_CHECKING:  # the cost model brings the planner, which training (and its cache key) never needs
    from alignav.models.costmodel import TerrainCostModel
    from alignav.models.serving import SpeedTable


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """A ``.pt`` file's dict of tensors and plain values; ModelError if it is unreadable or pickles anything else."""
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as err:  # the weights-only unpickler's refusal, or bytes that are no pickle
        unsafe = re.search(r"Unsupported global: GLOBAL (\S+)", str(err))
        if unsafe:
            raise ModelError(f"{path}: refused: it pickles {unsafe.group(1)}, which loading would run (alignav's "
                             ".pt files hold only tensors, numbers and strings)") from None
        raise ModelError(f"{path}: not a readable torch file (the weights-only unpickler cannot read it)") from None
    except (RuntimeError, EOFError, OSError) as err:  # truncated, not a torch zip file, unreadable
        raise ModelError(f"{path}: not a readable torch file ({err.__class__.__name__}: "
                         f"{(str(err).strip().splitlines() or [''])[0]})") from None
    if not isinstance(blob, dict):
        raise ModelError(f"{path}: holds a {type(blob).__name__}, not alignav's dict of state and settings")
    return blob


def load_model(model_dir: str | Path) -> TerrainModel | PaternNetworks:
    """The trained networks of a complete model artifact (eval mode); ``.visual`` is the deployed encoder."""
    path = Path(model_dir) / "weights.pt"
    if not path.exists():
        raise ModelError(f"{model_dir}: not a complete model artifact (no weights.pt)")
    blob = load_checkpoint(path)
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
    arch = blob.get("visual_arch", "stride2-4stage")  # artifacts before the field was added
    if arch not in VISUAL_ARCHS:
        raise ModelError(f"{model_dir}: trained with visual encoder {arch!r}, this version runs "
                         f"{', '.join(map(repr, VISUAL_ARCHS))}: retrain it")
    model = TerrainModel(blob["method"], blob["modalities"], arch, int(blob.get("projector_dim", 64)))
    model.load_state_dict(blob["state"])
    model.eval()
    return model


def load_teacher_visual(model_dir: str | Path) -> VisualEncoder | None:
    """The encoder training made before it was distilled into the served one (eval mode); None for a model
    that serves the encoder it trained (or an artifact from before distillation)."""
    path = Path(model_dir) / "teacher.pt"
    if not path.exists():
        return None
    blob = load_checkpoint(path)
    arch = blob.get("visual_arch")
    if arch not in VISUAL_ARCHS:
        raise ModelError(f"{path}: a teacher encoder of architecture {arch!r}, this version runs "
                         f"{', '.join(map(repr, VISUAL_ARCHS))}")
    visual = VisualEncoder(arch=arch)
    visual.load_state_dict(blob["state"])
    return visual.eval()


def load_cost_model(model_dir: str | Path, utility_dir: str | Path, serving: str = "auto",
                    speeds: SpeedTable | None = None) -> TerrainCostModel:
    """The deployable cost model: the model's visual encoder and a fitted utility with its calibration, the
    encoder served as ``serving`` says (``models.serving.choose_serving``; ``speeds``: timings to reuse)."""
    from alignav.models.costmodel import TerrainCostModel
    utility_dir = Path(utility_dir)
    if not (utility_dir / "utility.pt").exists():
        raise ModelError(f"{utility_dir}: no fitted utility (utility.pt)")
    blob = load_checkpoint(utility_dir / "utility.pt")
    utility = UtilityMLP(blob["state"]["net.0.weight"].shape[1])  # 64-d STERLING or 8-d PATERN representations
    utility.load_state_dict(blob["state"])
    cal = json.loads((utility_dir / "utility.json").read_text())["calibration"]
    patches = Path(model_dir) / "calibration_views.npy"
    return TerrainCostModel(load_model(model_dir).visual, utility, tuple(rank_costs_of(cal)),
                            np.load(patches) if patches.exists() else None, serving, speeds)
