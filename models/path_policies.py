"""Three ways to clone a local path from demonstrations that go two ways (the dissertation's chapter 6
T-junction: the robot may yield to a crossing person or pass before them).

Each maps an observation vector ``[B, obs]`` to the robot's next positions ``[B, PATH_STEPS, 2]`` (ego frame):

- ``simple_bc``: an MLP and the mean squared error, which learns the mean of the modes;
- ``gmm_bc``: an MLP giving a mixture of GMM_COMPONENTS diagonal Gaussians over the path (``gmm_nll``);
  a path is the mean of a component drawn by its weight;
- ``diffusion``: a DDPM (Ho, Jain and Abbeel 2020; cosine schedule) over the path, denoised by an MLP given
  the observation and the step, which estimates the clean path (``ddpm_loss`` = its MSE; ``ddpm_sample``:
  DIFFUSION_STEPS posterior steps back from noise).

``sample_paths`` takes a ``torch.Generator`` so that a caller replanning every step can keep one draw (the
same noise, the same uniform for the component) and with it one mode (the behaviour stays consistent).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import torch
from torch import Tensor, nn

from .social_config import PATH_POLICY_TRAINING, NetTraining

PATH_STEPS = 16  # positions 0.25 s apart: the next 4 s
PATH_DT_S = 0.25
GMM_COMPONENTS = 4
DIFFUSION_STEPS = 50
POLICY_KINDS = ("simple_bc", "gmm_bc", "diffusion")


def _mlp(inputs: int, outputs: int, width: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(inputs, width), nn.ReLU(), nn.Linear(width, width), nn.ReLU(),
                         nn.Linear(width, width), nn.ReLU(), nn.Linear(width, outputs))


class PathPolicy(nn.Module):
    """One of POLICY_KINDS over ``obs_size`` observations; paths are scaled by ``PATH_SCALE_M`` inside."""

    PATH_SCALE_M = 4.0
    betas: Tensor  # the diffusion's noise schedule (buffers, diffusion only)
    alpha_bars: Tensor
    obs_mean: Tensor
    obs_std: Tensor

    def standardise(self, obs: Tensor) -> Tensor:
        return (obs - self.obs_mean) / self.obs_std

    def __init__(self, kind: str, obs_size: int, width: int = 128):
        super().__init__()
        if kind not in POLICY_KINDS:
            raise ValueError(f"kind must be one of {POLICY_KINDS}, got {kind!r}")
        self.kind, self.obs_size = kind, obs_size
        # Observations are standardised with the training set's statistics (set by train_path_policy): a
        # person 20 m off beside speeds of 1 m/s left the denoiser hardly conditioned at all.
        self.register_buffer("obs_mean", torch.zeros(obs_size))
        self.register_buffer("obs_std", torch.ones(obs_size))
        out = 2 * PATH_STEPS
        if kind == "simple_bc":
            self.net = _mlp(obs_size, out, width)
        elif kind == "gmm_bc":
            self.net = _mlp(obs_size, GMM_COMPONENTS * (1 + 2 * out), width)
        else:
            self.net = _mlp(obs_size + out + 16, out, width)  # observation, noisy path, step embedding
            betas = cosine_betas(DIFFUSION_STEPS)
            self.register_buffer("betas", betas)
            self.register_buffer("alpha_bars", torch.cumprod(1 - betas, 0))

    def gmm(self, obs: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """Log weights ``[B, K]``, means and log standard deviations ``[B, K, 2 PATH_STEPS]`` (scaled units)."""
        raw = self.net(self.standardise(obs))
        k, out = GMM_COMPONENTS, 2 * PATH_STEPS
        logits, rest = raw[:, :k], raw[:, k:].reshape(-1, k, 2 * out)
        return torch.log_softmax(logits, 1), rest[..., :out], rest[..., out:].clamp(-5.0, 2.0)

    def denoise(self, obs: Tensor, noisy: Tensor, step: Tensor) -> Tensor:
        """The clean path (scaled, ``[B, 2 PATH_STEPS]``) estimated from ``noisy`` at diffusion steps ``step`` ``[B]``."""
        freqs = torch.exp(torch.arange(8) * (-math.log(1000.0) / 8))
        angle = step.float()[:, None] * freqs[None]
        return self.net(torch.cat([self.standardise(obs), noisy, torch.sin(angle), torch.cos(angle)], 1))


def cosine_betas(steps: int, s: float = 0.008) -> Tensor:
    """Nichol and Dhariwal's cosine schedule: alpha_bar(t) = cos^2(pi/2 (t/T + s)/(1 + s)), so that the last
    step is all noise (alpha_bar_T about 0; a linear schedule to 0.05 over 50 steps left 29 % of the signal
    there, and sampling, which starts from pure noise, drew paths far off the demonstrations')."""
    t = torch.linspace(0, steps, steps + 1, dtype=torch.float64) / steps
    a = torch.cos((t + s) / (1 + s) * math.pi / 2) ** 2
    return (1 - a[1:] / a[:-1]).clamp(max=0.999).float()


def simple_bc_loss(policy: PathPolicy, obs: Tensor, paths: Tensor) -> Tensor:
    return nn.functional.mse_loss(policy.net(policy.standardise(obs)), paths.reshape(len(paths), -1) / policy.PATH_SCALE_M)


def gmm_nll(policy: PathPolicy, obs: Tensor, paths: Tensor) -> Tensor:
    """Mean negative log-likelihood of the paths under the mixture (scaled units, constants dropped)."""
    log_w, mean, log_std = policy.gmm(obs)
    x = (paths.reshape(len(paths), -1) / policy.PATH_SCALE_M)[:, None]
    log_p = (-0.5 * ((x - mean) / log_std.exp()) ** 2 - log_std).sum(-1)
    return -torch.logsumexp(log_w + log_p, 1).mean()


def ddpm_loss(policy: PathPolicy, obs: Tensor, paths: Tensor, generator: torch.Generator | None = None) -> Tensor:
    """The denoiser's MSE on the clean path, from the path noised to a random step. (It predicts the path,
    not the noise: predicting the noise, 50 steps left the drawn paths visibly noisy on the T-junction.)"""
    x0 = paths.reshape(len(paths), -1) / policy.PATH_SCALE_M
    step = torch.randint(0, DIFFUSION_STEPS, (len(x0),), generator=generator)
    noise = torch.randn(x0.shape, generator=generator)
    a = policy.alpha_bars[step][:, None]
    return nn.functional.mse_loss(policy.denoise(obs, a.sqrt() * x0 + (1 - a).sqrt() * noise, step), x0)


LOSSES: dict[str, Callable[..., Tensor]] = {"simple_bc": simple_bc_loss, "gmm_bc": gmm_nll, "diffusion": ddpm_loss}


X0_CLIP = 1.5  # scaled units (4 m): a path predicted from noise is kept within 6 m


@torch.no_grad()
def ddpm_sample(policy: PathPolicy, obs: Tensor, generator: torch.Generator) -> Tensor:
    """Paths ``[B, 2 PATH_STEPS]`` (scaled) drawn by the reverse process from Gaussian noise: each step the
    denoiser's path estimate x0 (clipped to +-X0_CLIP) and the posterior q(x_{t-1} | x_t, x0)."""
    x = torch.randn((len(obs), 2 * PATH_STEPS), generator=generator)
    a_bars = policy.alpha_bars
    for t in reversed(range(DIFFUSION_STEPS)):
        beta, a_bar = policy.betas[t], a_bars[t]
        a_prev = a_bars[t - 1] if t > 0 else torch.tensor(1.0)
        x0 = policy.denoise(obs, x, torch.full((len(obs),), t)).clamp(-X0_CLIP, X0_CLIP)
        mean = (a_prev.sqrt() * beta * x0 + (1 - beta).sqrt() * (1 - a_prev) * x) / (1 - a_bar)
        x = mean
        if t > 0:
            x = x + ((1 - a_prev) / (1 - a_bar) * beta).sqrt() * torch.randn(x.shape, generator=generator)
    return x


@torch.no_grad()
def sample_paths(policy: PathPolicy, obs: np.ndarray, generator: torch.Generator) -> np.ndarray:
    """Paths ``[B, PATH_STEPS, 2]`` (m) for observations ``[B, obs]``."""
    policy.eval()
    o = torch.as_tensor(np.asarray(obs, dtype=np.float32)).reshape(-1, policy.obs_size)
    if policy.kind == "simple_bc":
        x = policy.net(o)
    elif policy.kind == "gmm_bc":
        log_w, mean, _ = policy.gmm(o)
        u = torch.rand((len(o), 1), generator=generator)
        k = (log_w.exp().cumsum(1) < u).sum(1).clamp(max=GMM_COMPONENTS - 1)
        x = mean[torch.arange(len(o)), k]
    else:
        x = ddpm_sample(policy, o, generator)
    return (x * policy.PATH_SCALE_M).reshape(-1, PATH_STEPS, 2).numpy()


def train_path_policy(kind: str, obs: np.ndarray, paths: np.ndarray, config: NetTraining = PATH_POLICY_TRAINING,
                      on_epoch: Callable[[int, int, float], None] | None = None) -> tuple[PathPolicy, list[float]]:
    """A policy of ``kind`` on observations ``[N, obs]`` and the paths that followed ``[N, PATH_STEPS, 2]`` (m)."""
    obs, paths = np.asarray(obs, dtype=np.float32), np.asarray(paths, dtype=np.float32)
    if len(obs) < 2 or obs.ndim != 2 or paths.shape != (len(obs), PATH_STEPS, 2):
        raise ValueError(f"want observations [N >= 2, obs] and paths [N, {PATH_STEPS}, 2], got {obs.shape} and "
                         f"{paths.shape}")
    if not (np.isfinite(obs).all() and np.isfinite(paths).all()):
        raise ValueError("observations and paths must be finite")
    torch.manual_seed(config.seed)
    gen = torch.Generator().manual_seed(config.seed)
    policy = PathPolicy(kind, obs.shape[1], config.width)
    policy.obs_mean.copy_(torch.from_numpy(obs.mean(0)))
    policy.obs_std.copy_(torch.from_numpy(obs.std(0) + 1e-3))
    opt = torch.optim.AdamW(policy.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    o, p = torch.from_numpy(obs), torch.from_numpy(paths)
    loss_of = LOSSES[kind]
    history = []
    policy.train()
    for epoch in range(config.epochs):
        order = torch.randperm(len(o), generator=gen)
        total, batches = 0.0, 0
        for at in range(0, len(o), config.batch_size):
            b = order[at:at + config.batch_size]
            loss = loss_of(policy, o[b], p[b], gen) if kind == "diffusion" else loss_of(policy, o[b], p[b])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total, batches = total + float(loss.detach()), batches + 1
        history.append(total / batches)
        if on_epoch is not None:
            on_epoch(epoch + 1, config.epochs, history[-1])
    policy.eval()
    return policy, history
