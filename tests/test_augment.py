"""The patch augmentations: the range blur keeps a patch's colour and takes its texture along one axis."""

import numpy as np
import torch

from alignav.models.augment import AugmentSettings, augment, range_blur


def _stripes(n: int = 64) -> torch.Tensor:
    """``[n, 3, 64, 64]`` patches of 2-pixel stripes, across x in the first half and across y in the second."""
    x = torch.zeros(n, 3, 64, 64)
    on = (torch.arange(64) // 2) % 2 == 0
    x[: n // 2, :, :, on] = 1.0
    x[n // 2:, :, on, :] = 1.0
    return x


def test_range_blur_keeps_the_colour_and_flattens_texture_along_one_axis():
    x = _stripes()
    out = range_blur(x, AugmentSettings(blur_p=1.0, max_blur=8), torch.Generator().manual_seed(0))
    assert out.shape == x.shape
    # Every patch's mean colour is kept (area down-sampling, bilinear back up).
    assert torch.allclose(out.mean(dim=(2, 3)), x.mean(dim=(2, 3)), atol=0.02)
    # The stripes lose contrast in patches blurred across them, and keep it in patches blurred along them.
    contrast = out.std(dim=(1, 2, 3))
    assert (contrast < 0.5 * x.std(dim=(1, 2, 3))).sum() > 10
    assert torch.isclose(contrast, x.std(dim=(1, 2, 3)), atol=1e-5).sum() > 10


def test_range_blur_off_changes_nothing_and_draws_nothing():
    x = torch.rand(8, 3, 64, 64)
    g = torch.Generator().manual_seed(3)
    assert torch.equal(range_blur(x, AugmentSettings(blur_p=0.0), g), x)
    # Off means no random numbers drawn: models trained without it are the same as before it existed.
    assert torch.equal(torch.rand(4, generator=g), torch.rand(4, generator=torch.Generator().manual_seed(3)))


def test_augment_repeats_with_the_seed_and_blurs_about_the_chosen_share():
    x = _stripes(200)
    s = AugmentSettings(blur_p=0.5, max_rotate_deg=0, max_scale=0, max_shift=0, max_perspective=0, flip_p=0)
    a = augment(x, s, torch.Generator().manual_seed(1))
    b = augment(x, s, torch.Generator().manual_seed(1))
    assert torch.equal(a, b)
    changed = ((a - x).abs().amax(dim=(1, 2, 3)) > 1e-3).float().mean().item()
    assert 0.2 < changed < 0.6  # half are blurred, of which half along their stripes (unchanged)
    assert np.isfinite(a.numpy()).all()
