"""Model files are read weights-only: one that pickles an object (code that loading would run) is refused with a
ModelError and never run; a damaged one is a ModelError too. (Real artifacts loading this way: the HTTP tests.)"""

from __future__ import annotations

import pickle

import pytest
import torch

from alignav.models.encoders import VISUAL_ARCH
from alignav.models.errors import ModelError
from alignav.models.utility import UtilityMLP
from alignav.store.registry import load_checkpoint, load_cost_model, load_model


class Payload:
    """Unpickled, it creates ``marker``: what a hostile .pt file would do instead (run anything)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return open, (self.marker, "w")


def test_a_model_file_that_pickles_an_object_is_refused_not_run(tmp_path):
    marker = tmp_path / "ran"
    model_dir = tmp_path / "model"
    model_dir.mkdir()
    torch.save({"method": "sterling", "modalities": [], "visual_arch": VISUAL_ARCH, "state": {}, "note": Payload(marker)},
               model_dir / "weights.pt")
    with pytest.raises(ModelError) as err:
        load_model(model_dir)
    assert "weights.pt: refused: it pickles" in str(err.value) and "open" in str(err.value), err.value
    assert "\n" not in str(err.value)
    assert not marker.exists()
    # The payload is live: the unsafe load this replaced would have run it.
    torch.load(model_dir / "weights.pt", weights_only=False)
    assert marker.exists()


def test_a_utility_file_that_pickles_an_object_is_refused_before_anything_loads(tmp_path):
    marker = tmp_path / "ran"
    utility_dir = tmp_path / "utility"
    utility_dir.mkdir()
    torch.save({"state": UtilityMLP(64).state_dict(), "config": Payload(marker)}, utility_dir / "utility.pt")
    with pytest.raises(ModelError, match="utility.pt: refused"):
        load_cost_model(tmp_path / "no-model", utility_dir)
    assert not marker.exists()


def test_damaged_files_are_model_errors(tmp_path):
    good = tmp_path / "good.pt"
    torch.save({"state": UtilityMLP(8).state_dict(), "history": [{"loss": 1.0}], "rng": {"state": 2 ** 100}}, good)
    assert load_checkpoint(good)["rng"] == {"state": 2 ** 100}  # tensors, dicts, lists, big ints: all fine
    (tmp_path / "truncated.pt").write_bytes(good.read_bytes()[:200])
    (tmp_path / "text.pt").write_text("not a torch file")
    (tmp_path / "pickle.pt").write_bytes(pickle.dumps({"a": 1}, protocol=2))  # a bare pickle, not torch's zip
    torch.save([1, 2], tmp_path / "list.pt")
    for name in ("truncated.pt", "text.pt", "pickle.pt", "missing.pt"):
        with pytest.raises(ModelError, match=f"{name}: not a readable torch file"):
            load_checkpoint(tmp_path / name)
    with pytest.raises(ModelError, match="holds a list"):
        load_checkpoint(tmp_path / "list.pt")
