"""Self-supervised IPT representations without a camera (for proprioception-only data such as BorealTC).

STERLING's IPT encoder learns from agreeing with the camera. Where there is no camera, the same
encoder learns from time: two 2 s windows of one run up to 3 s apart are (almost always) the same
ground, so VICReg pulls their representations together while its variance and covariance terms keep
the representation from collapsing. No terrain label is read.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from .encoders import IptEncoder, Projector
from .spectra import log_power, power_spectrum, resample_window, spectrum_bins
from .vicreg import vicreg_loss


def run_windows(streams: list[tuple[np.ndarray, np.ndarray, float]], window_s: float = 2.0, hop_s: float = 0.5,
                detrend: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Window ends (s) and log power spectra ``[W, C, F]`` of one run.

    streams: (stamps [T], values [T, c], rate_hz) per sensor; its c channels are resampled at rate_hz.
    Channels share the bin grid of the fastest; slower ones fill their first bins. ``detrend=False``
    keeps each window's mean in bin 0 (a motor current's level says much about the ground).
    """
    start = max(s[0][0] for s in streams) + window_s
    stop = min(s[0][-1] for s in streams)
    ends = np.arange(start, stop, hop_s)
    n_bins = max(spectrum_bins(window_s, r) for _, _, r in streams)
    channels = sum(v.shape[1] for _, v, _ in streams)
    feats = np.zeros((len(ends), channels, n_bins))
    keep = np.ones(len(ends), dtype=bool)
    for w, end in enumerate(ends):
        c0 = 0
        for t, values, rate in streams:
            for c in range(values.shape[1]):
                x = resample_window(t, values[:, c], end, window_s, rate, max_gap_s=max(0.1, 5.0 / rate))
                if x is None:
                    keep[w] = False
                    break
                spec = log_power(power_spectrum(x, rate, detrend))
                feats[w, c0 + c, : len(spec)] = spec
            c0 += values.shape[1]
    return ends[keep], feats[keep]


@dataclass(frozen=True)
class IptSslConfig:
    epochs: int = 60
    batch_size: int = 256
    lr: float = 1e-3
    weight_decay: float = 1e-5
    max_pair_gap_s: float = 3.0
    noise: float = 0.03  # std of additive noise on normalised spectra
    seed: int = 0


def temporal_pairs(run_ids: np.ndarray, ends: np.ndarray, max_gap_s: float) -> list[np.ndarray]:
    """For each window, the indices of other windows of its run whose ends are within ``max_gap_s``."""
    out = []
    for i in range(len(ends)):
        near = np.flatnonzero((run_ids == run_ids[i]) & (np.abs(ends - ends[i]) <= max_gap_s + 1e-9))
        out.append(near[near != i])
    return out


def train_ipt_ssl(x: np.ndarray, run_ids: np.ndarray, ends: np.ndarray, modalities: list[tuple[list[int], int]],
                  config: IptSslConfig = IptSslConfig()) -> tuple[IptEncoder, list[float]]:
    """Train an IPT encoder with VICReg on temporally adjacent windows of normalised spectra ``x [N, C, F]``."""
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    pairs = temporal_pairs(run_ids, ends, config.max_pair_gap_s)
    usable = np.array([i for i, p in enumerate(pairs) if len(p)])
    encoder, projector = IptEncoder(modalities), Projector()
    params = list(encoder.parameters()) + list(projector.parameters())
    opt = torch.optim.AdamW(params, lr=config.lr, weight_decay=config.weight_decay)
    xt = torch.as_tensor(x, dtype=torch.float32)
    history = []
    for _ in range(config.epochs):
        order = rng.permutation(usable)
        losses = []
        for s in range(0, len(order) - 1, config.batch_size):
            a = order[s:s + config.batch_size]
            if len(a) < 2:
                continue
            b = np.array([pairs[i][rng.integers(len(pairs[i]))] for i in a])
            xa = xt[a] + config.noise * torch.randn_like(xt[a])
            xb = xt[b] + config.noise * torch.randn_like(xt[b])
            loss = vicreg_loss(projector(encoder(xa)), projector(encoder(xb)))
            opt.zero_grad()
            loss.backward()
            opt.step()
            losses.append(float(loss.detach()))
        history.append(float(np.mean(losses)))
    encoder.eval()
    return encoder, history


@torch.no_grad()
def encode_ipt(encoder: IptEncoder, x: np.ndarray, normalise: bool = True) -> np.ndarray:
    """64-d representations of spectra ``[N, C, F]`` (unit vectors, or the encoder's output before normalising)."""
    encoder.eval()
    xt = torch.as_tensor(x, dtype=torch.float32)
    return (encoder(xt) if normalise else encoder.unnormalised(xt)).numpy()
