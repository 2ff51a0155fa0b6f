"""VOILA's training settings (dissertation chapter 3): the autoencoder's and the policy's. Plain dataclasses
with no torch import, so that the API's schemas and ``alignav --help`` stay light; apart from
models/config.py (STERLING's), so that a change here does not touch STERLING's cached models."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

VOILA_METHODS = ("voila", "voila_lidar")


@dataclass(frozen=True)
class RaeConfig:
    """latent_dim: the state's size per frame; latent_penalty: beta on ||z||^2; decoder_decay: L2 on the
    decoder's weights; shift_px: the random shift of each training image; epochs, batch_size, lr: training."""

    latent_dim: int = 50
    latent_penalty: float = 1e-3
    decoder_decay: float = 1e-6
    shift_px: int = 3
    epochs: int = 20
    batch_size: int = 128
    lr: float = 1e-3
    seed: int = 0


@dataclass(frozen=True)
class VoilaConfig:
    """method: ``voila`` (image state) or ``voila_lidar``; steps: SAC's environment steps (the thesis: 100 k);
    random_frames: camera frames of random rollouts the autoencoder learns from; learning_starts: random
    steps before SAC updates; checkpoint_every: steps between checkpoints; seed: everything random."""

    method: str = "voila"
    steps: int = 30_000
    random_frames: int = 3000
    learning_starts: int = 1000
    batch_size: int = 256
    buffer_size: int = 100_000
    lr: float = 3e-4
    gamma: float = 0.99
    checkpoint_every: int = 2000
    seed: int = 0
    camera: tuple[int, int] = (320, 240)  # the robot camera's width and height (pixels)
    start_along_route: float = 0.0  # the share of training episodes started along the route (sim/voila_env.py)
    rae: RaeConfig = field(default_factory=RaeConfig)

    def __post_init__(self):
        if self.method not in VOILA_METHODS:
            raise ValueError(f"method must be one of {VOILA_METHODS}, got {self.method!r}")
        if self.steps < 1 or self.random_frames < 1:
            raise ValueError("steps and random_frames must be positive")

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def from_dict(raw: dict) -> VoilaConfig:
        """A config from JSON (a request's, or a run's config.json); unknown keys are a ValueError."""
        known = {f.name for f in fields(VoilaConfig)}
        unknown = sorted(set(raw) - known)
        if unknown:
            raise ValueError(f"unknown VOILA settings {unknown}; known: {sorted(known)}")
        rae = raw.get("rae", {})
        if not isinstance(rae, dict):
            raise ValueError("rae is an object of autoencoder settings")
        rae_known = {f.name for f in fields(RaeConfig)}
        if set(rae) - rae_known:
            raise ValueError(f"unknown autoencoder settings {sorted(set(rae) - rae_known)}; known: {sorted(rae_known)}")
        camera = raw.get("camera", (320, 240))
        if not (isinstance(camera, list | tuple) and len(camera) == 2 and all(isinstance(v, int) and 32 <= v <= 1280
                                                                               for v in camera)):
            raise ValueError("camera is [width, height], 32 to 1280 pixels each")
        return VoilaConfig(**{**raw, "camera": tuple(camera), "rae": RaeConfig(**rae)})
