"""A learned VOILA policy as the service runs it: SAC's deterministic action, ``tanh(mu(MLP(state)))``.

Training uses stable-baselines3, whose saved model carries pickled Python objects (its spaces and schedules);
the service never unpickles those. The training job writes the actor's weights alone (``actor.pt``: tensors
and sizes), and this module rebuilds the network from them: no stable-baselines3 import on the serving path,
and a file that holds anything else is refused by the weights-only loader.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn


class ActorNet(nn.Module):
    """``state [B, state_dim] -> action [B, action_dim]`` in [-1, 1]: ReLU hidden layers, a linear mean, tanh
    (the mean of SAC's squashed Gaussian, which is its deterministic action)."""

    def __init__(self, state_dim: int, hidden: tuple[int, ...] = (256, 256, 256), action_dim: int = 2):
        super().__init__()
        layers: list[nn.Module] = []
        width = state_dim
        for h in hidden:
            layers += [nn.Linear(width, h), nn.ReLU()]
            width = h
        self.latent_pi = nn.Sequential(*layers)
        self.mu = nn.Linear(width, action_dim)
        self.state_dim, self.hidden, self.action_dim = state_dim, tuple(hidden), action_dim

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.mu(self.latent_pi(state)))

    @torch.no_grad()
    def act(self, state: np.ndarray) -> np.ndarray:
        """The action for one state (numpy in, numpy out)."""
        x = torch.as_tensor(np.asarray(state, np.float32)).reshape(1, -1)
        if x.shape[1] != self.state_dim:
            raise ValueError(f"the policy reads a state of {self.state_dim} numbers, got {x.shape[1]}")
        return self(x)[0].numpy()

    def to_checkpoint(self) -> dict:
        return {"state_dim": self.state_dim, "hidden": list(self.hidden), "action_dim": self.action_dim,
                "state_dict": self.state_dict()}

    @staticmethod
    def from_checkpoint(blob: dict) -> ActorNet:
        net = ActorNet(int(blob["state_dim"]), tuple(int(h) for h in blob["hidden"]), int(blob["action_dim"]))
        net.load_state_dict(blob["state_dict"])
        return net.eval()
