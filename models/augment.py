"""Patch augmentations (DESIGN.md): flips, a small shift-scale-rotate, and a slight perspective change,
composed into one random homography per patch and applied in a single ``grid_sample``; then a loss of
resolution along one axis, as the bird's-eye view gives ground a few metres away (the training views are
cut within 2 m, but the costmap reaches 6 m, where a patch keeps its colour and loses its texture)."""

from __future__ import annotations

import torch
from torch import Tensor
from torch.nn import functional as F

from .config import AugmentSettings


def random_homographies(n: int, s: AugmentSettings, generator: torch.Generator) -> Tensor:
    """``[n, 3, 3]`` homographies in normalised coordinates ([-1, 1] on both axes)."""
    u = lambda *shape: torch.rand(*shape, generator=generator)  # noqa: E731
    angle = (u(n) * 2 - 1) * torch.deg2rad(torch.tensor(s.max_rotate_deg))
    scale = 1 + (u(n) * 2 - 1) * s.max_scale
    flip_x = torch.where(u(n) < s.flip_p, -1.0, 1.0)
    flip_y = torch.where(u(n) < s.flip_p, -1.0, 1.0)
    tx, ty = ((u(n) * 2 - 1) * 2 * s.max_shift for _ in range(2))
    px, py = ((u(n) * 2 - 1) * s.max_perspective for _ in range(2))
    c, si = torch.cos(angle) * scale, torch.sin(angle) * scale
    h = torch.zeros(n, 3, 3)
    h[:, 0, 0], h[:, 0, 1], h[:, 0, 2] = c * flip_x, -si * flip_y, tx
    h[:, 1, 0], h[:, 1, 1], h[:, 1, 2] = si * flip_x, c * flip_y, ty
    h[:, 2, 0], h[:, 2, 1], h[:, 2, 2] = px, py, 1.0
    return h


def augment(x: Tensor, s: AugmentSettings, generator: torch.Generator) -> Tensor:
    """Warp each patch of ``x [N, 3, H, W]`` by its own random homography (borders reflect)."""
    n, _, hgt, wid = x.shape
    ys, xs = torch.meshgrid(torch.linspace(-1, 1, hgt), torch.linspace(-1, 1, wid), indexing="ij")
    pts = torch.stack([xs, ys, torch.ones_like(xs)], dim=-1).reshape(1, -1, 3)
    mapped = pts @ random_homographies(n, s, generator).transpose(1, 2)
    grid = (mapped[..., :2] / mapped[..., 2:]).reshape(n, hgt, wid, 2)
    out = F.grid_sample(x, grid, mode="bilinear", padding_mode="reflection", align_corners=True)
    return range_blur(out, s, generator).contiguous(memory_format=torch.channels_last)


def range_blur(x: Tensor, s: AugmentSettings, generator: torch.Generator) -> Tensor:
    """Down-sample a random ``blur_p`` of the patches by 2, 4, ... ``max_blur`` along a random axis and scale back up."""
    n, _, hgt, wid = x.shape
    levels = [2 ** i for i in range(1, max(s.max_blur, 1).bit_length())]
    if not levels or s.blur_p <= 0:
        return x
    chosen = torch.where(torch.rand(n, generator=generator) < s.blur_p,
                         torch.randint(0, len(levels), (n,), generator=generator), -1)
    axis = torch.randint(0, 2, (n,), generator=generator)
    out = x.clone()
    for li, factor in enumerate(levels):
        for ax in (0, 1):
            idx = torch.nonzero((chosen == li) & (axis == ax)).flatten()
            if len(idx):
                size = (max(hgt // factor, 1), wid) if ax == 0 else (hgt, max(wid // factor, 1))
                small = F.interpolate(x[idx], size=size, mode="area")
                out[idx] = F.interpolate(small, size=(hgt, wid), mode="bilinear", align_corners=False)
    return out
