"""Distillation (models/distill.py): the loss against its definition, its symmetry and refusals, and a
student that learns its teacher's representation on views it was not taught on."""

import numpy as np
import pytest
import torch
from torch.nn import functional as F

from alignav.models.config import AugmentSettings, TrainConfig
from alignav.models.distill import agreement, distillation_loss, distillation_step_loss
from alignav.models.encoders import VisualEncoder, prepare_patches


def test_the_loss_is_the_mean_cosine_distance():
    g = torch.Generator().manual_seed(0)
    a, b = torch.randn(32, 64, generator=g), torch.randn(32, 64, generator=g)
    reference = np.mean([1 - float(x @ y) / (float(x.norm()) * float(y.norm())) for x, y in zip(a, b)])
    assert float(distillation_loss(a, b)) == pytest.approx(reference, abs=1e-6)
    assert float(distillation_loss(a, b)) == pytest.approx(float(distillation_loss(b, a)), abs=1e-7)  # symmetric
    assert float(distillation_loss(a, 3.0 * a)) == pytest.approx(0.0, abs=1e-6)  # the norm does not count
    assert float(distillation_loss(a, -a)) == pytest.approx(2.0, abs=1e-6)


def test_the_loss_refuses_shapes_that_do_not_pair():
    with pytest.raises(ValueError, match="both be"):
        distillation_loss(torch.zeros(4, 64), torch.zeros(4, 32))
    with pytest.raises(ValueError, match="both be"):
        distillation_loss(torch.zeros(64), torch.zeros(64))
    with pytest.raises(ValueError, match="at least one"):
        distillation_loss(torch.zeros(0, 64), torch.zeros(0, 64))


def test_a_teacher_in_training_mode_is_refused():
    teacher, student = VisualEncoder(), VisualEncoder(arch="strided-4stage")
    views = prepare_patches(np.zeros((4, 64, 64, 3), np.uint8))
    with pytest.raises(ValueError, match="eval mode"):
        distillation_step_loss(student, teacher.train(), views, AugmentSettings(), torch.Generator())


def textured_patches(n: int, seed: int) -> np.ndarray:
    """Patches of random stripes: a frequency, orientation and two colours each."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:64, 0:64] / 64.0
    out = np.empty((n, 64, 64, 3), np.uint8)
    for i in range(n):
        f, th = rng.uniform(1, 8), rng.uniform(0, np.pi)
        wave = 0.5 + 0.5 * np.sin(2 * np.pi * f * (xx * np.cos(th) + yy * np.sin(th)))
        c0, c1 = rng.uniform(0, 255, 3), rng.uniform(0, 255, 3)
        out[i] = (c0 + wave[..., None] * (c1 - c0)).astype(np.uint8)
    return out


class CentredEncoder(torch.nn.Module):
    """An untrained encoder's head output less its mean on ``views``, normalised: untrained, its outputs
    share one direction; centred, they differ as the views do, as a trained encoder's do."""

    def __init__(self, encoder: VisualEncoder, views: torch.Tensor):
        super().__init__()
        self.encoder = encoder.eval()
        with torch.no_grad():
            self.register_buffer("mean", encoder.head(encoder.features(views)).mean(0))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.normalize(self.encoder.head(self.encoder.features(x)) - self.mean, dim=1)


@torch.no_grad()
def geometry_match(student: torch.nn.Module, teacher: torch.nn.Module, views: torch.Tensor) -> float:
    """Correlation of the two encoders' pairwise cosines between views, each centred on its mean."""
    sims = []
    for net in (student.eval(), teacher.eval()):
        z = net(views)
        z = F.normalize(z - z.mean(0), dim=1)
        sims.append((z @ z.T)[np.triu_indices(len(z), 1)])
    return float(np.corrcoef(sims[0].numpy(), sims[1].numpy())[0, 1])


@pytest.mark.slow  # 80 steps of a student: about 7 s
def test_a_student_learns_its_teachers_representation_on_views_it_was_not_taught_on():
    torch.manual_seed(0)
    train, held_out = prepare_patches(textured_patches(512, 0)), prepare_patches(textured_patches(128, 1))
    teacher = CentredEncoder(VisualEncoder(), train).eval()  # a fixed map whose outputs spread over the sphere
    student = VisualEncoder(arch="strided-4stage")
    before = agreement(student, teacher, held_out).mean()
    geometry_before = geometry_match(student, teacher, held_out)
    student.train()
    opt = torch.optim.AdamW(student.parameters(), lr=2e-3)
    gen, settings = torch.Generator().manual_seed(0), AugmentSettings()
    for _ in range(80):
        batch = train[torch.randint(0, len(train), (32,), generator=gen)]
        loss = distillation_step_loss(student, teacher, batch, settings, gen)
        opt.zero_grad()
        loss.backward()
        opt.step()
    after = agreement(student, teacher, held_out)
    assert not teacher.training and not student.training  # agreement leaves both in eval mode
    assert float(after.median()) > 0.75 and float(after.median()) > float(before) + 0.5, (float(before), after.median())
    # Not only the common direction (an untrained teacher's outputs share much of one): how the views differ
    # from each other, which is what clusters and costs are made of, is the teacher's too.
    geometry = geometry_match(student, teacher, held_out)
    assert geometry > 0.6 and geometry > geometry_before + 0.3, (geometry_before, geometry)
    # The student is the lighter network: a third of the operations a patch, as the serving speed needs.
    from torch.utils.flop_counter import FlopCounterMode
    flops = {}
    for name, net in (("teacher", teacher), ("student", student)):
        with FlopCounterMode(display=False) as counter, torch.no_grad():
            net(held_out[:1])
        flops[name] = counter.get_total_flops()
    assert flops["student"] < flops["teacher"] / 3


def test_the_config_distills_by_default_and_says_what_it_serves():
    c = TrainConfig()
    assert c.distills and c.deployed_arch == "strided-4stage" and c.distillation_epochs == 25
    assert TrainConfig(epochs=3).distillation_epochs == 2 and TrainConfig(distill_epochs=7).distillation_epochs == 7
    for plain in (TrainConfig(serve_arch=None), TrainConfig(serve_arch="stride2-4stage")):
        assert not plain.distills and plain.deployed_arch == "stride2-4stage"
    with pytest.raises(ValueError, match="serve_arch"):
        TrainConfig(serve_arch="huge")
    with pytest.raises(ValueError, match="distill_epochs"):
        TrainConfig(distill_epochs=0)
    assert TrainConfig.from_dict(TrainConfig(serve_arch=None).to_dict()) == TrainConfig(serve_arch=None)


def test_agreement_is_one_for_the_same_network():
    net = VisualEncoder(arch="strided-4stage")
    views = prepare_patches(textured_patches(8, 2))
    torch.testing.assert_close(agreement(net, net, views), torch.ones(8), atol=1e-5, rtol=0)


def test_the_representation_table_puts_the_trained_encoder_beside_the_distilled_one():
    from alignav.bench.representation import markdown, over_seeds
    per_seed = {s: {"kmeans_accuracy": acc, "nmi": 0.8, "k": 10, "k_tags": 10, "silhouette_k_accuracy": 0.7,
                    "train_seconds": 400.0,
                    "teacher": {"kmeans_accuracy": t, "nmi": 0.8, "arch": "stride2-4stage", "held_out_median_cosine": c,
                                "held_out_p10_cosine": 0.98, "train_seconds": 300.0}}
                for s, acc, t, c in ((0, 0.80, 0.82, 0.997), (1, 0.90, 0.90, 0.995))}
    entry = over_seeds(per_seed)
    assert entry["kmeans_accuracy"] == pytest.approx(0.85) and entry["teacher"]["kmeans_accuracy"] == pytest.approx(0.86)
    assert entry["teacher"]["kmeans_accuracy_std"] == pytest.approx(0.04)
    assert entry["teacher"]["held_out_median_cosine"] == pytest.approx(0.996)
    text = markdown({"terrains": ["a", "b"], "train_samples": 10, "test_samples": 5, "epochs": 50, "seeds": [0, 1],
                     "visual_arch": "stride2-4stage", "serve_arch": "strided-4stage", "methods": {"sterling": entry}})
    assert "distilled into strided-4stage" in text
    assert "| sterling | stride2-4stage | 0.860 +- 0.040 | 0.850 +- 0.050 | 0.9960 |" in text


def test_the_benchmarks_name_a_cached_model_by_what_made_it(tmp_path):
    # The representation and navigation benchmarks share their models through these names: a model distilled
    # for serving is never taken for one that serves its trained encoder, nor another seed's or length's.
    from types import SimpleNamespace

    from alignav.bench.representation import model_dir
    ds = SimpleNamespace(root=tmp_path / "collection-train-4x60s")
    assert model_dir(tmp_path, ds, TrainConfig(epochs=50, seed=1)).name == \
        "collection-train-4x60s-sterling-stride2-4stage-to-strided-4stage-e50-s1"
    assert model_dir(tmp_path, ds, TrainConfig(epochs=50, seed=1, serve_arch=None)).name == \
        "collection-train-4x60s-sterling-stride2-4stage-e50-s1"
    assert model_dir(tmp_path, ds, TrainConfig(epochs=50, seed=1)).parent == tmp_path / "models"
