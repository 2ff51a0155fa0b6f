"""Visual baselines trained on patches with a target per sample: a terrain classifier on tags (the
fully supervised oracle) and a regressor of the IPT vibration energy (RCA-like ride comfort)."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from .augment import AugmentSettings, augment
from .encoders import VisualEncoder, prepare_patches


class PatchHead(nn.Module):
    """Visual encoder plus a linear head: ``out`` logits (classifier) or one value (regressor)."""

    def __init__(self, out: int):
        super().__init__()
        self.visual = VisualEncoder()
        self.head = nn.Linear(64, out)

    def forward(self, x):
        return self.head(self.visual(x))


def vibration_energy(ipt: np.ndarray, channel: int, valid_bins: int) -> np.ndarray:
    """Self-supervised ride-comfort target: mean normalised log power of one IMU channel above DC."""
    return ipt[:, channel, 1:valid_bins].mean(axis=1)


def train_patch_head(views: np.ndarray, offsets: np.ndarray, targets: np.ndarray, classify: bool, epochs: int = 20,
                     batch_size: int = 128, lr: float = 1e-3, seed: int = 0) -> PatchHead:
    """Train on random views of each sample (augmented as STERLING's are); targets are class ids or floats."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    gen = torch.Generator().manual_seed(seed)
    n_out = int(targets.max()) + 1 if classify else 1
    model = PatchHead(n_out)
    # torch's stubs give Module.to no memory_format keyword; Module.to takes it (and converts 4-d parameters)
    model.visual.to(memory_format=torch.channels_last)  # type: ignore[call-overload]
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=5e-5)
    y = torch.as_tensor(targets, dtype=torch.long if classify else torch.float32)
    model.train()
    for _ in range(epochs):
        order = rng.permutation(len(targets))
        for s in range(0, len(order) - 1, batch_size):
            b = order[s:s + batch_size]
            if len(b) < 2:
                continue
            rows = offsets[b] + rng.integers(0, offsets[b + 1] - offsets[b])
            x = augment(prepare_patches(views[rows]), AugmentSettings(), gen)
            out = model(x)
            loss = F.cross_entropy(out, y[b]) if classify else F.mse_loss(out.squeeze(1), y[b])
            opt.zero_grad()
            loss.backward()
            opt.step()
    model.eval()
    return model


@torch.no_grad()
def predict(model: PatchHead, patches: np.ndarray, probabilities: bool = False) -> np.ndarray:
    out = model(prepare_patches(patches))
    if probabilities:
        return torch.softmax(out, dim=1).numpy()
    return out.squeeze(1).numpy() if out.shape[1] == 1 else out.argmax(1).numpy()
