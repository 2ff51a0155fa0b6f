"""VICReg (Bardes, Ponce and LeCun, 2022) as pure term functions, and STERLING's objective built on them.

For embeddings ``z, z'`` of shape ``[N, D]``:

- invariance  s(z, z') = mean over the batch of ||z_i - z'_i||^2 / D  (the mean squared error)
- variance    v(z)     = mean over dimensions of max(0, gamma - sqrt(Var(z_d) + eps))
- covariance  c(z)     = sum of the squared off-diagonal entries of Cov(z), divided by D

VICReg(z, z') = lambda s(z, z') + mu [v(z) + v(z')] + nu [c(z) + c(z')], lambda = mu = 25, nu = 1.

STERLING (chapter 4): L = w_vi VICReg(p(v1), p(v2)) + w_mm [VICReg(p(v1), p(i)) + VICReg(p(v2), p(i))] / 2,
with v1, v2 visual representations of two views of one spot, i its IPT representation and p the shared
projector. The thesis weighs both terms 1; the released code 0.5 each.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn


def _check_pair(z1: Tensor, z2: Tensor) -> None:
    if z1.shape != z2.shape:
        raise ValueError(f"embeddings must have the same shape, got {tuple(z1.shape)} and {tuple(z2.shape)}")
    _check_batch(z1)


def _check_batch(z: Tensor) -> None:
    if z.dim() != 2:
        raise ValueError(f"embeddings must be [batch, dim], got {tuple(z.shape)}")
    if z.shape[0] < 2:
        raise ValueError("VICReg needs a batch of at least 2: variance and covariance are undefined for one sample")


def invariance_term(z1: Tensor, z2: Tensor) -> Tensor:
    """Mean squared distance between paired embeddings."""
    _check_pair(z1, z2)
    return torch.nn.functional.mse_loss(z1, z2)


def variance_term(z: Tensor, gamma: float = 1.0, eps: float = 1e-4) -> Tensor:
    """Hinge on each dimension's standard deviation over the batch: keeps embeddings from collapsing."""
    _check_batch(z)
    std = torch.sqrt(z.var(dim=0) + eps)
    return torch.relu(gamma - std).mean()


def covariance_term(z: Tensor) -> Tensor:
    """Squared off-diagonal covariance, per dimension: decorrelates the embedding's dimensions."""
    _check_batch(z)
    n, d = z.shape
    zc = z - z.mean(dim=0)
    cov = (zc.T @ zc) / (n - 1)
    off = cov - torch.diag(torch.diagonal(cov))
    return off.pow(2).sum() / d


@dataclass(frozen=True)
class VICRegWeights:
    invariance: float = 25.0
    variance: float = 25.0
    covariance: float = 1.0


def vicreg_loss(z1: Tensor, z2: Tensor, w: VICRegWeights = VICRegWeights()) -> Tensor:
    """The VICReg loss of two batches of paired embeddings (symmetric in z1 and z2)."""
    return (w.invariance * invariance_term(z1, z2) + w.variance * (variance_term(z1) + variance_term(z2))
            + w.covariance * (covariance_term(z1) + covariance_term(z2)))


class VICRegLoss(nn.Module):
    """Thin module over ``vicreg_loss``."""

    def __init__(self, weights: VICRegWeights = VICRegWeights()):
        super().__init__()
        self.weights = weights

    def forward(self, z1: Tensor, z2: Tensor) -> Tensor:
        return vicreg_loss(z1, z2, self.weights)


@dataclass(frozen=True)
class SterlingWeights:
    """Weights of STERLING's two terms (thesis: 1 and 1; released code: 0.5 and 0.5)."""

    visual_invariance: float = 1.0
    multimodal: float = 1.0
    vicreg: VICRegWeights = VICRegWeights()


def sterling_loss(p_v1: Tensor, p_v2: Tensor, p_i: Tensor | None, w: SterlingWeights = SterlingWeights()
                  ) -> dict[str, Tensor]:
    """STERLING's objective on projected embeddings; returns the total and both terms.

    A term whose weight is 0 is not computed (reported as 0); ``p_i`` may then be None (VI-only)."""
    zero = p_v1.new_zeros(())
    l_vi = vicreg_loss(p_v1, p_v2, w.vicreg) if w.visual_invariance else zero
    l_mm = zero
    if w.multimodal:
        if p_i is None:
            raise ValueError("the multimodal term needs IPT embeddings")
        l_mm = 0.5 * (vicreg_loss(p_v1, p_i, w.vicreg) + vicreg_loss(p_v2, p_i, w.vicreg))
    return {"loss": w.visual_invariance * l_vi + w.multimodal * l_mm, "vi": l_vi, "mm": l_mm}
