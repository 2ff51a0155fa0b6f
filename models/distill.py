"""Distillation: a trained visual encoder (the teacher) taught to a lighter one (the student) that serves.

Why (issue 28): the planning step encodes every costmap cell in view, 86 patches a frame, and the
encoder STERLING trains best (``stride2-4stage``, 71 MFLOP a patch) needs 18 to 26 ms for them on an
AVX2-only CPU even in int8, so a single-frame step cannot stay under 20 ms there. ``strided-4stage``
(19 MFLOP) runs the same step in about 10 ms but, trained by STERLING's own loss, it loses held-out
k-means accuracy (0.791 against 0.821 over 3 seeds). Taught to reproduce the teacher's representation on
the teacher's own (augmented) training views it keeps the teacher's geometry instead: every terrain
cost downstream (clusters, utility, costmap) is a function of that representation.

The loss is the mean cosine distance ``1 - cos(student(x), teacher(x))`` between the two unit
representations of the same augmented view; both networks see the same pixels.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torch.nn import functional as F

from .augment import augment
from .config import AugmentSettings


def distillation_loss(student_z: Tensor, teacher_z: Tensor) -> Tensor:
    """Mean cosine distance between the rows of ``student_z`` and ``teacher_z`` (``[N, D]``, any norm):
    0 when every student representation points as the teacher's does, 2 when opposite."""
    if student_z.shape != teacher_z.shape or student_z.dim() != 2:
        raise ValueError(f"student and teacher representations must both be [N, D], got "
                         f"{tuple(student_z.shape)} and {tuple(teacher_z.shape)}")
    if len(student_z) == 0:
        raise ValueError("distillation needs at least one view")
    return (1.0 - F.cosine_similarity(student_z, teacher_z, dim=1)).mean()


def distillation_step_loss(student: nn.Module, teacher: nn.Module, views: Tensor, settings: AugmentSettings,
                           generator: torch.Generator) -> Tensor:
    """The loss on one batch of float views ``[N, 3, 64, 64]`` (``prepare_patches``), augmented once; the
    teacher runs without gradients and must be in eval mode (its BatchNorm statistics are fixed)."""
    if teacher.training:
        raise ValueError("the teacher must be in eval mode: distillation must not move its BatchNorm statistics")
    x = augment(views, settings, generator)
    with torch.no_grad():
        target = teacher(x)
    return distillation_loss(student(x), target)


@torch.no_grad()
def agreement(student: nn.Module, teacher: nn.Module, views: Tensor) -> Tensor:
    """Per-view cosine between the two encoders' representations of un-augmented ``views`` (eval mode)."""
    return F.cosine_similarity(student.eval()(views), teacher.eval()(views), dim=1)
