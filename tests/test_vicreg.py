"""VICReg's terms against a reference written from the paper's equations, symmetry, and error paths."""

import numpy as np
import pytest
import torch

from alignav.models.vicreg import (
    SterlingWeights,
    VICRegLoss,
    VICRegWeights,
    covariance_term,
    invariance_term,
    sterling_loss,
    variance_term,
    vicreg_loss,
)


def reference_vicreg(z1: np.ndarray, z2: np.ndarray, lam=25.0, mu=25.0, nu=1.0, gamma=1.0, eps=1e-4) -> float:
    """Bardes et al. 2022, eqs. 1-6, written out in numpy loops."""
    n, d = z1.shape
    s = sum(np.sum((z1[i] - z2[i]) ** 2) for i in range(n)) / (n * d)

    def v(z):
        return sum(max(0.0, gamma - np.sqrt(np.var(z[:, j], ddof=1) + eps)) for j in range(d)) / d

    def c(z):
        zc = z - z.mean(axis=0)
        cov = sum(np.outer(zc[i], zc[i]) for i in range(n)) / (n - 1)
        return sum(cov[a, b] ** 2 for a in range(d) for b in range(d) if a != b) / d

    return lam * s + mu * (v(z1) + v(z2)) + nu * (c(z1) + c(z2))


@pytest.mark.parametrize("n, d, seed", [(8, 4, 0), (32, 16, 1), (5, 3, 2)])
def test_matches_the_reference(n, d, seed):
    rng = np.random.default_rng(seed)
    z1, z2 = rng.normal(size=(n, d)), rng.normal(size=(n, d)) * 0.3
    got = vicreg_loss(torch.tensor(z1), torch.tensor(z2)).item()
    assert got == pytest.approx(reference_vicreg(z1, z2), rel=1e-9)
    w = VICRegWeights(2.0, 3.0, 0.5)
    assert vicreg_loss(torch.tensor(z1), torch.tensor(z2), w).item() == pytest.approx(
        reference_vicreg(z1, z2, 2.0, 3.0, 0.5), rel=1e-9)


def test_terms_are_symmetric_and_module_is_thin():
    g = torch.Generator().manual_seed(0)
    z1, z2 = torch.randn(16, 8, generator=g), torch.randn(16, 8, generator=g)
    assert vicreg_loss(z1, z2).item() == pytest.approx(vicreg_loss(z2, z1).item())
    assert invariance_term(z1, z2).item() == pytest.approx(invariance_term(z2, z1).item())
    assert VICRegLoss()(z1, z2).item() == vicreg_loss(z1, z2).item()


def test_terms_behave():
    g = torch.Generator().manual_seed(0)
    z = torch.randn(64, 8, generator=g)
    assert invariance_term(z, z).item() == 0.0
    assert variance_term(torch.zeros(64, 8)).item() == pytest.approx(1.0 - 1e-2, abs=1e-3)  # collapsed
    assert variance_term(z * 10).item() == 0.0  # spread beyond gamma
    assert covariance_term(torch.cat([z[:, :1]] * 4, dim=1)).item() > 10 * covariance_term(z[:, :4]).item()


def test_error_paths():
    with pytest.raises(ValueError, match="at least 2"):
        vicreg_loss(torch.zeros(1, 4), torch.zeros(1, 4))
    with pytest.raises(ValueError, match="same shape"):
        vicreg_loss(torch.zeros(4, 4), torch.zeros(4, 5))
    with pytest.raises(ValueError, match=r"\[batch, dim\]"):
        variance_term(torch.zeros(4))


def test_sterling_objective_weights():
    g = torch.Generator().manual_seed(0)
    v1, v2, i = (torch.randn(16, 8, generator=g) for _ in range(3))
    full = sterling_loss(v1, v2, i)
    assert full["loss"].item() == pytest.approx((vicreg_loss(v1, v2) + 0.5 * (vicreg_loss(v1, i) + vicreg_loss(v2, i))).item())
    released = sterling_loss(v1, v2, i, SterlingWeights(0.5, 0.5))
    assert released["loss"].item() == pytest.approx(0.5 * full["loss"].item())
    assert sterling_loss(v1, v2, i, SterlingWeights(1.0, 0.0))["loss"].item() == pytest.approx(full["vi"].item())
    vi_only = sterling_loss(v1, v2, None, SterlingWeights(1.0, 0.0))  # VI-only needs no IPT embeddings
    assert vi_only["loss"].item() == pytest.approx(full["vi"].item()) and vi_only["mm"].item() == 0.0
    with pytest.raises(ValueError, match="IPT"):
        sterling_loss(v1, v2, None)
