"""The algorithms' hyper-parameters, each default written once: the models use these dataclasses, and the
API schemas, the service settings and the command line read their defaults from here. Plain dataclasses with
no torch import, so that ``alignav --help`` and the API's schemas stay light."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

TRAINED_METHODS = ("sterling", "vi_only", "mm_only", "autoencoder")
METHODS = TRAINED_METHODS + ("pixels",)
UTILITY_LOSSES = ("margin", "bradley_terry")
VISUAL_ARCHS = ("stride2-4stage", "strided-4stage", "thin-4stage")  # the visual encoder's architectures (models/encoders.py)
VISUAL_ARCH = "stride2-4stage"  # what training builds unless told otherwise
# What a trained encoder is distilled into to serve (models/distill.py): a third of the operations a patch.
SERVE_ARCH = "strided-4stage"
INT8_ENGINES = ("x86", "fbgemm", "onednn", "qnnpack")  # torch's quantised engines
# How a visual encoder can serve (models/serving.py); "auto" measures them on the serving machine.
SERVING_PATHS = ("float32", *(f"int8-{e}" for e in INT8_ENGINES), "onnxruntime-float32")


@dataclass(frozen=True)
class AugmentSettings:
    flip_p: float = 0.5  # each of horizontal and vertical
    max_rotate_deg: float = 15.0
    max_scale: float = 0.1  # scale in [1 - s, 1 + s]
    max_shift: float = 0.06  # fraction of the patch side
    max_perspective: float = 0.06  # corner displacement, fraction of the side
    blur_p: float = 0.5  # chance that a patch loses resolution
    max_blur: int = 8  # down-sampling factor along one axis, 2 to this (powers of two)



@dataclass(frozen=True)
class TrainConfig:
    """Hyper-parameters (DESIGN.md numbers; the thesis trains 50 epochs)."""

    method: str = "sterling"
    epochs: int = 50
    batch_size: int = 128
    lr: float = 3e-4
    weight_decay: float = 5e-5
    seed: int = 0
    visual_arch: str = VISUAL_ARCH
    projector_dim: int = 64  # width of the VICReg projector's hidden and output layers
    view_gap: int = 0  # paired views at most this many apart in approach order (nearest first); 0: any two
    w_vi: float = 1.0
    # The thesis's 1 and 1. On a validation run, w_mm 2 with no range blur clustered better (0.921 against
    # 0.844, bench/results/ablations*.md) but lost navigation trials (docs/sterling.md): not adopted yet.
    w_mm: float = 1.0
    vicreg_invariance: float = 25.0
    vicreg_variance: float = 25.0
    vicreg_covariance: float = 1.0
    augment: AugmentSettings = field(default_factory=AugmentSettings)
    checkpoint_every: int = 5  # epochs
    # Serving (issue 28): after training, the visual encoder is distilled into ``serve_arch``, which the
    # model then serves and clusters with; None (or visual_arch itself) serves the trained encoder.
    serve_arch: str | None = SERVE_ARCH
    distill_epochs: int | None = None  # None: half of ``epochs``, rounded up
    distill_lr: float = 2e-3  # peak of a one-cycle schedule
    # The distilled encoder serves only if its median cosine to the trained one on the training views is at
    # least this (50 epochs reach 0.997); a short training's student that falls short is dropped for the
    # trained encoder, as a serving path that loses the representation is (models/serving.py).
    distill_min_cosine: float = 0.98

    def __post_init__(self):
        if self.method not in TRAINED_METHODS:
            raise ValueError(f"method must be one of {TRAINED_METHODS}, got {self.method!r}")
        if self.visual_arch not in VISUAL_ARCHS:
            raise ValueError(f"visual_arch must be one of {VISUAL_ARCHS}, got {self.visual_arch!r}")
        if self.epochs < 1 or self.batch_size < 2 or not self.lr > 0:
            raise ValueError("epochs >= 1, batch_size >= 2 and lr > 0 are required")
        if self.projector_dim < 8 or self.view_gap < 0:
            raise ValueError("projector_dim >= 8 and view_gap >= 0 are required")
        if self.serve_arch is not None and self.serve_arch not in VISUAL_ARCHS:
            raise ValueError(f"serve_arch must be one of {VISUAL_ARCHS} or None, got {self.serve_arch!r}")
        if (self.distill_epochs is not None and self.distill_epochs < 1) or not self.distill_lr > 0:
            raise ValueError("distill_epochs >= 1 (or None) and distill_lr > 0 are required")
        if not -1.0 <= self.distill_min_cosine <= 1.0:
            raise ValueError(f"distill_min_cosine must be in [-1, 1], got {self.distill_min_cosine}")

    @property
    def distills(self) -> bool:
        """Whether training ends by distilling the encoder into a lighter serving one."""
        return self.serve_arch is not None and self.serve_arch != self.visual_arch

    @property
    def distillation_epochs(self) -> int:
        return self.distill_epochs if self.distill_epochs is not None else (self.epochs + 1) // 2

    @property
    def deployed_arch(self) -> str:
        """The architecture of the encoder the trained model serves if its distillation is kept."""
        return self.serve_arch if self.distills and self.serve_arch is not None else self.visual_arch

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def from_dict(d: dict) -> TrainConfig:
        d = dict(d)
        d["augment"] = AugmentSettings(**d.get("augment", {}))
        return TrainConfig(**d)



@dataclass(frozen=True)
class PaternConfig:
    margin: float = 1.0  # triplet margin
    threshold: float = 1.0  # extrapolation: farthest f_pro centroid distance that still counts as "feels like"
    # A cluster whose nearest known terrain is not clearly nearer than the nearest one ranked differently
    # (distance ratio above this, Lowe's ratio test) feels like both: it is put to the operator, not guessed.
    ambiguity_ratio: float = 0.8
    visual_steps: int = 600
    proprio_steps: int = 600
    batch: int = 64  # triplets per step
    lr: float = 1e-3
    weight_decay: float = 1e-4
    k_max: int = 6  # adaptation-set clusters considered (k = 2..k_max by silhouette)
    seed: int = 0
    # No range blur: STERLING's encoder has it since it was measured to fix far costs; PATERN's has not been
    # measured with it yet.
    augment: AugmentSettings = field(default_factory=lambda: AugmentSettings(blur_p=0.0))

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def from_dict(d: dict) -> PaternConfig:
        d = dict(d)
        d["augment"] = AugmentSettings(**{"blur_p": 0.0, **d.get("augment", {})})
        return PaternConfig(**d)



@dataclass(frozen=True)
class UtilityConfig:
    loss: str = "margin"
    margin: float = 0.5  # per rank step: 7 ranks span u of about 3, costs of about 0.05 to 1
    steps: int = 600
    pairs_per_step: int = 256
    lr: float = 1e-2
    tie_weight: float = 0.5
    seed: int = 0

    def __post_init__(self):
        if self.loss not in UTILITY_LOSSES:
            raise ValueError(f"loss must be one of {UTILITY_LOSSES}")

    def to_dict(self) -> dict:
        return asdict(self)
