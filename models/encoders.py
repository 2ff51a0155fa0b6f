"""STERLING's networks: the visual encoder, the IPT encoder, the shared projector, and a patch decoder
for the reconstruction-autoencoder baseline.

The visual encoder follows the released code's shape (convolution, BatchNorm and downsampling stages to
2 x 2, then a linear layer to a 64-d L2-normalised representation), with ReLU rather than Mish and a
strided 5 x 5 first layer (0.24 M parameters). It trains in float32, ``channels_last`` (``prepare_patches``
does that); how it is served (float32, int8 on one of torch's engines, ONNX Runtime) is measured on the
machine that serves it (``serving.py``). Two architectures (``VISUAL_ARCHS``) differ in where the
convolutions run: ``stride2-4stage`` pools after two convolutions at each of 32, 16, 8 and 4 px (71 MFLOP a
patch); ``strided-4stage`` downsamples with each stage's first convolution, so the stages run at 16, 8, 4
and 2 px (19 MFLOP). A narrower network (stages at 16 x 16 and below, max-pooled) lost the grass/bush
distinction at one seed in two (held-out k-means accuracy 0.768 at seed 0, 0.907 at seed 1).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor, nn
from torch.nn import functional as F

from .config import VISUAL_ARCH, VISUAL_ARCHS

REPRESENTATION_DIM = 64


def prepare_patches(patches: np.ndarray | Tensor) -> Tensor:
    """uint8 ``[N, H, W, 3]`` patches -> float ``[N, 3, H, W]`` in [-0.5, 0.5], channels_last."""
    t = torch.as_tensor(np.asarray(patches)) if not isinstance(patches, Tensor) else patches
    t = t.permute(0, 3, 1, 2).float().div_(255.0).sub_(0.5)
    return t.contiguous(memory_format=torch.channels_last)


def _conv_bn_relu(c_in: int, c_out: int, kernel: int = 3, stride: int = 1) -> list[nn.Module]:
    return [nn.Conv2d(c_in, c_out, kernel, stride=stride, padding=kernel // 2, bias=False), nn.BatchNorm2d(c_out),
            nn.ReLU(inplace=True)]


def _stage(c_in: int, c_out: int) -> nn.Sequential:
    return nn.Sequential(*_conv_bn_relu(c_in, c_out), *_conv_bn_relu(c_out, c_out), nn.MaxPool2d(2))


def _downsampling_stage(c_in: int, c_out: int) -> nn.Sequential:
    """Halve the resolution with a strided convolution, then one convolution at the new size."""
    return nn.Sequential(*_conv_bn_relu(c_in, c_out, stride=2), *_conv_bn_relu(c_out, c_out))


# The architectures' names are stored with the weights (an artifact of an unknown one is refused, not
# misread); they and the default are in config.py, which the command line reads without importing torch.


class VisualEncoder(nn.Module):
    """64 x 64 RGB patch -> 64-d unit vector (about 0.24 M parameters)."""

    def __init__(self, dim: int = REPRESENTATION_DIM, width: int = 16, arch: str = VISUAL_ARCH):
        super().__init__()
        if arch not in VISUAL_ARCHS:
            raise ValueError(f"visual encoder architecture must be one of {VISUAL_ARCHS}, got {arch!r}")
        self.arch = arch
        w = width
        self.stem = nn.Sequential(*_conv_bn_relu(3, w, kernel=5, stride=2))
        if arch == "thin-4stage":  # one convolution at 32 px and half the channels at 16 px: 24 MFLOP a patch
            first = nn.Sequential(*_conv_bn_relu(w, w), nn.MaxPool2d(2))
            self.stages = nn.Sequential(first, _stage(w, 2 * w), _stage(2 * w, 4 * w), _stage(4 * w, 4 * w))
        else:
            stage = _stage if arch == "stride2-4stage" else _downsampling_stage
            self.stages = nn.Sequential(stage(w, 2 * w), stage(2 * w, 4 * w), stage(4 * w, 4 * w), stage(4 * w, 4 * w))
        self.head = nn.Linear(4 * w * 2 * 2, dim)

    def features(self, x: Tensor) -> Tensor:
        return self.stages(self.stem(x)).flatten(1)

    def forward(self, x: Tensor) -> Tensor:
        return F.normalize(self.head(self.features(x)), dim=1)


def fold_batchnorm(module: nn.Module) -> nn.Module:
    """Inference copy of ``module`` with every eval-mode BatchNorm2d that follows a Conv2d folded into it."""
    import copy

    from torch.nn.utils.fusion import fuse_conv_bn_eval
    out = copy.deepcopy(module).eval()
    for seq in [m for m in out.modules() if isinstance(m, nn.Sequential)]:
        for i in range(len(seq) - 1):
            conv, bn = seq[i], seq[i + 1]
            if isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d):
                seq[i] = fuse_conv_bn_eval(conv, bn)
                seq[i + 1] = nn.Identity()
    return out


def calibration_sample(patches: np.ndarray, n: int = 256, seed: int = 0) -> np.ndarray:
    """``n`` of ``patches`` (all of them when fewer), drawn without replacement and kept in order: the set
    an int8 encoder is calibrated on. Draw it from the ground the model will serve: activation ranges
    fitted to bright daytime patches leave night-time ones a few int8 steps (see ``serving.int8_encoder``)."""
    pick = np.random.default_rng(seed).choice(len(patches), min(n, len(patches)), replace=False)
    return patches[np.sort(pick)]


class IptEncoder(nn.Module):
    """IPT spectra ``[N, C, F]`` -> 64-d unit vector: one MLP per modality, concatenated, projected.

    modalities: per modality, the channel indices it reads and how many leading bins are valid.
    """

    def __init__(self, modalities: list[tuple[list[int], int]], dim: int = REPRESENTATION_DIM, hidden: int = 128):
        super().__init__()
        self.modalities = [(list(ch), int(bins)) for ch, bins in modalities]
        self.mlps = nn.ModuleList(nn.Sequential(nn.Linear(len(ch) * bins, hidden), nn.ReLU(inplace=True),
                                                nn.Linear(hidden, 32), nn.ReLU(inplace=True))
                                  for ch, bins in self.modalities)
        self.head = nn.Linear(32 * len(self.modalities), dim)

    def unnormalised(self, ipt: Tensor) -> Tensor:
        """The 64-d output before its L2 normalisation (keeps the norm, which a linear probe can use)."""
        parts = [mlp(ipt[:, ch, :bins].flatten(1)) for (ch, bins), mlp in zip(self.modalities, self.mlps)]
        return self.head(torch.cat(parts, dim=1))

    def forward(self, ipt: Tensor) -> Tensor:
        return F.normalize(self.unnormalised(ipt), dim=1)


class Projector(nn.Module):
    """The shared projector of VICReg training (64 -> hidden -> out; 64 -> 64 -> 64 unless told)."""

    def __init__(self, dim: int = REPRESENTATION_DIM, hidden: int = 64, out: int = REPRESENTATION_DIM):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(dim, hidden), nn.BatchNorm1d(hidden), nn.ReLU(inplace=True), nn.Linear(hidden, out))

    def forward(self, z: Tensor) -> Tensor:
        return self.net(z)


class PatchDecoder(nn.Module):
    """64-d representation -> 64 x 64 RGB patch in [-0.5, 0.5] (reconstruction-autoencoder baseline)."""

    def __init__(self, dim: int = REPRESENTATION_DIM, width: int = 16):
        super().__init__()
        w = width
        self.fc = nn.Linear(dim, 4 * w * 4 * 4)
        self.w = w

        def up(c_in, c_out):
            return nn.Sequential(nn.ConvTranspose2d(c_in, c_out, 4, stride=2, padding=1), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True))
        self.net = nn.Sequential(up(4 * w, 4 * w), up(4 * w, 2 * w), up(2 * w, w), nn.ConvTranspose2d(w, 3, 4, stride=2, padding=1))

    def forward(self, z: Tensor) -> Tensor:
        return 0.5 * torch.tanh(self.net(self.fc(z).view(-1, 4 * self.w, 4, 4)))


def ipt_modalities(channel_sources: list[str], valid_bins: list[int]) -> list[tuple[list[int], int]]:
    """Group IPT channels into modalities by their source and bin count (IMU axes together, joints together)."""
    groups: dict[tuple[str, int], list[int]] = {}
    for i, (src, bins) in enumerate(zip(channel_sources, valid_bins)):
        groups.setdefault((src, int(bins)), []).append(i)
    return [(chans, bins) for (_, bins), chans in groups.items()]


def count_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())
