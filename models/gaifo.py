"""GAIfO (Torabi et al. 2018), the thesis's baseline for VOILA: imitation from observation, adversarially.

A discriminator D(s, s') learns to tell the demonstration's state transitions from the learner's; the
learner is rewarded for transitions D takes for the demonstrator's, ``-log(1 - D(s, s'))``, which for a
logit ``l`` is ``softplus(l)``. No actions are needed from the demonstrator, as in VOILA; unlike VOILA
the reward is learned, and nothing in it compares views taken from different heights. The states here
are the regularised autoencoder's latents of single frames (the same encoder VOILA's policy sees).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


class TransitionDiscriminator(nn.Module):
    """D(s, s') as a logit: an MLP on the two states side by side."""

    def __init__(self, state_dim: int, hidden: int = 128):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(2 * state_dim, hidden), nn.Tanh(), nn.Linear(hidden, hidden), nn.Tanh(),
                                 nn.Linear(hidden, 1))

    def forward(self, s: torch.Tensor, s_next: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([s, s_next], dim=-1)).squeeze(-1)


def discriminator_loss(expert_logits: torch.Tensor, learner_logits: torch.Tensor) -> torch.Tensor:
    """Binary cross-entropy: the demonstration's transitions are 1, the learner's 0."""
    return (F.binary_cross_entropy_with_logits(expert_logits, torch.ones_like(expert_logits))
            + F.binary_cross_entropy_with_logits(learner_logits, torch.zeros_like(learner_logits)))


def imitation_reward(learner_logits: torch.Tensor) -> torch.Tensor:
    """-log(1 - D) of the learner's transitions, with D = sigmoid(logit): softplus(logit), in (0, inf)."""
    return F.softplus(learner_logits)
