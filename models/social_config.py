"""How the learned social planners' networks are trained: one settings type, each use's values written once."""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class NetTraining:
    """Epochs over the training states, minibatch size, AdamW's step and weight decay, the network's width
    (channels or hidden units) and the seed of its initialisation and batches."""
    epochs: int = 30
    batch_size: int = 128
    lr: float = 1e-3
    weight_decay: float = 1e-4
    width: int = 16
    seed: int = 0

    def to_dict(self) -> dict:
        return asdict(self)


BC_TRAINING = NetTraining()  # L_theta and the gate M_phi (models/social_bc.py)
MEDIRL_TRAINING = NetTraining(epochs=6, batch_size=32, lr=3e-3, weight_decay=0.0)  # its value iteration is dear
PATH_POLICY_TRAINING = NetTraining(epochs=600, batch_size=256, weight_decay=0.0, width=128)  # the T-junction's MLPs
