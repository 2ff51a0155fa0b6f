"""STERLING training steps and its ablations, on arrays: no files, no progress bars (see workers/training.py).

Methods (one code path, so the baselines are trained and evaluated identically):

- ``sterling``: L = w_vi L_VI + w_mm L_MM (visual invariance across views + visual-IPT agreement);
- ``vi_only``: L_VI alone; ``mm_only``: L_MM alone;
- ``autoencoder``: reconstruct the patch from its 64-d code (mean squared error);
- ``pixels`` (no training): a downsampled patch with a colour histogram, see ``pixel_features``.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor, nn
from torch.nn import functional as F

from .augment import augment
from .config import TrainConfig
from .encoders import VISUAL_ARCH, IptEncoder, PatchDecoder, Projector, VisualEncoder, prepare_patches
from .vicreg import SterlingWeights, VICRegWeights, sterling_loss


def sterling_weights(config: TrainConfig) -> SterlingWeights:
    """The loss weights of ``config.method``: an ablation drops its term."""
    vi = 0.0 if config.method == "mm_only" else config.w_vi
    mm = 0.0 if config.method == "vi_only" else config.w_mm
    return SterlingWeights(vi, mm, VICRegWeights(config.vicreg_invariance, config.vicreg_variance,
                                                 config.vicreg_covariance))


class TerrainModel(nn.Module):
    """The trained networks: the visual encoder (what is deployed), and what training needs besides."""

    def __init__(self, method: str, modalities: list[tuple[list[int], int]], visual_arch: str = VISUAL_ARCH,
                 projector_dim: int = 64):
        super().__init__()
        self.method = method
        self.visual = VisualEncoder(arch=visual_arch)
        self.ipt = IptEncoder(modalities) if method in ("sterling", "mm_only") else None
        self.projector = Projector(hidden=projector_dim, out=projector_dim) if method != "autoencoder" else None
        self.decoder = PatchDecoder() if method == "autoencoder" else None


def view_pairs(offsets: np.ndarray, samples: np.ndarray, rng: np.random.Generator,
               max_gap: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Rows of two different views of each sample in ``samples``; with ``max_gap`` > 0 the two are at most
    that many apart in the sample's view order (nearest first), so of similar range."""
    start, count = offsets[samples], offsets[samples + 1] - offsets[samples]
    a = rng.integers(0, count)
    if max_gap <= 0:
        b = (a + 1 + rng.integers(0, count - 1)) % count  # a different view
        return start + a, start + b
    lo, hi = np.maximum(a - max_gap, 0), np.minimum(a + max_gap, count - 1)
    b = lo + rng.integers(0, hi - lo)  # one of the hi - lo others in [lo, hi]
    b = b + (b >= a)
    return start + a, start + b


def training_loss(model: TerrainModel, v1: Tensor, v2: Tensor, ipt: Tensor, config: TrainConfig,
                  generator: torch.Generator) -> dict[str, Tensor]:
    """The method's loss on one batch (views already as float tensors, unaugmented)."""
    a1, a2 = augment(v1, config.augment, generator), augment(v2, config.augment, generator)
    if model.decoder is not None:  # the autoencoder, the one method without a projector
        recon = model.decoder(model.visual(a1))
        return {"loss": F.mse_loss(recon, v1.contiguous())}
    projector = model.projector
    assert projector is not None  # every other method has one (TerrainModel.__init__)
    z1, z2 = model.visual(a1), model.visual(a2)
    p1, p2 = projector(z1), projector(z2)
    p_i = projector(model.ipt(ipt)) if model.ipt is not None else None
    return sterling_loss(p1, p2, p_i, sterling_weights(config))


@torch.no_grad()
def encode_patches(visual: nn.Module, patches: np.ndarray, batch: int = 512, dim: int = 64) -> np.ndarray:
    """``dim``-d representations ``[N, dim]`` of uint8 patches ``[N, 64, 64, 3]`` (eval mode, batched)."""
    was_training = visual.training
    visual.eval()
    out = [visual(prepare_patches(patches[i:i + batch])).numpy() for i in range(0, len(patches), batch)]
    visual.train(was_training)
    return np.concatenate(out) if out else np.zeros((0, dim), dtype=np.float32)


def pixel_features(patches: np.ndarray, size: int = 8, bins: int = 8) -> np.ndarray:
    """The raw-pixel baseline: the patch downsampled to ``size`` x ``size`` plus a per-channel colour histogram."""
    x = torch.as_tensor(np.asarray(patches)).permute(0, 3, 1, 2).float() / 255.0
    small = F.adaptive_avg_pool2d(x, size).flatten(1).numpy()
    idx = np.minimum((np.asarray(patches) // (256 // bins)).astype(np.int64), bins - 1)
    hist = np.stack([np.stack([np.bincount(p[..., c].ravel(), minlength=bins) for c in range(3)]).ravel()
                     for p in idx]).astype(np.float32)
    hist /= hist.sum(axis=1, keepdims=True) / 3.0
    return np.concatenate([small, hist], axis=1).astype(np.float32)
