"""VOILA's state encoder: a regularised autoencoder (Ghosh et al. 2020) of the robot's camera images.

The thesis used a ResNet-18 encoder-decoder on 256 x 256 images with a 512-d latent; on a 2-core CPU
that is neither trainable in minutes nor cheap enough to run every RL step, so here: 4 strided
convolutions on 64 x 48 images to a 50-d latent (SAC-AE's size) and their mirror as the decoder. The
regulariser is RAE's: an L2 penalty on the latent (in place of a VAE's KL term) and weight decay on
the decoder; random shifts and small affine warps of the input regularise it further (the thesis's
random crops and affine augmentations). The loss terms are plain functions of tensors.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from .voila_config import RaeConfig

IMAGE_SIZE = (48, 64)  # height, width the encoder sees


class RegularisedAutoencoder(nn.Module):
    def __init__(self, latent_dim: int = 50):
        super().__init__()
        self.latent_dim = latent_dim
        self.encoder = nn.Sequential(
            nn.Conv2d(3, 16, 3, 2, 1), nn.ReLU(), nn.Conv2d(16, 32, 3, 2, 1), nn.ReLU(),
            nn.Conv2d(32, 64, 3, 2, 1), nn.ReLU(), nn.Conv2d(64, 64, 3, 2, 1), nn.ReLU(),
            nn.Flatten(), nn.Linear(64 * 3 * 4, latent_dim), nn.LayerNorm(latent_dim))
        self.decoder_input = nn.Linear(latent_dim, 64 * 3 * 4)
        self.decoder = nn.Sequential(
            nn.ReLU(), nn.ConvTranspose2d(64, 64, 4, 2, 1), nn.ReLU(), nn.ConvTranspose2d(64, 32, 4, 2, 1), nn.ReLU(),
            nn.ConvTranspose2d(32, 16, 4, 2, 1), nn.ReLU(), nn.ConvTranspose2d(16, 3, 4, 2, 1))

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        return self.encoder(x)

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        return self.decoder(self.decoder_input(z).view(-1, 64, 3, 4))


def prepare_images(images: np.ndarray) -> torch.Tensor:
    """uint8 RGB ``[N, H, W, 3]`` (any size) -> float ``[N, 3, 48, 64]`` in [-0.5, 0.5]."""
    x = torch.as_tensor(np.asarray(images)).permute(0, 3, 1, 2).float() / 255.0 - 0.5
    return F.interpolate(x, size=IMAGE_SIZE, mode="area") if tuple(x.shape[2:]) != IMAGE_SIZE else x


def random_shift(x: torch.Tensor, pad: int, generator: torch.Generator) -> torch.Tensor:
    """Each image shifted by up to ``pad`` pixels (edge pixels repeated), as DrQ's augmentation."""
    if pad <= 0:
        return x
    n, _, h, w = x.shape
    padded = F.pad(x, (pad, pad, pad, pad), mode="replicate")
    dx = torch.randint(0, 2 * pad + 1, (n,), generator=generator)
    dy = torch.randint(0, 2 * pad + 1, (n,), generator=generator)
    return torch.stack([padded[i, :, dy[i]:dy[i] + h, dx[i]:dx[i] + w] for i in range(n)])


def reconstruction_term(target: torch.Tensor, reconstruction: torch.Tensor) -> torch.Tensor:
    """Mean squared error of the reconstruction."""
    return F.mse_loss(reconstruction, target)


def latent_term(z: torch.Tensor) -> torch.Tensor:
    """RAE's regulariser on the code: half the mean squared norm of the latent."""
    return 0.5 * z.pow(2).sum(dim=1).mean()


def rae_loss(model: RegularisedAutoencoder, target: torch.Tensor, inputs: torch.Tensor, cfg: RaeConfig) -> torch.Tensor:
    z = model.encode(inputs)
    return reconstruction_term(target, model.decode(z)) + cfg.latent_penalty * latent_term(z)


def make_optimiser(model: RegularisedAutoencoder, cfg: RaeConfig) -> torch.optim.Optimizer:
    """Adam; weight decay only on the decoder (RAE's decoder regularisation)."""
    decoder = [*model.decoder_input.parameters(), *model.decoder.parameters()]
    return torch.optim.Adam([{"params": model.encoder.parameters(), "weight_decay": 0.0},
                             {"params": decoder, "weight_decay": cfg.decoder_decay}], lr=cfg.lr)


@torch.no_grad()
def encode_images(model: RegularisedAutoencoder, images: np.ndarray) -> np.ndarray:
    """Latents ``[N, latent_dim]`` of uint8 images ``[N, H, W, 3]``."""
    model.eval()
    return model.encode(prepare_images(images)).numpy()
