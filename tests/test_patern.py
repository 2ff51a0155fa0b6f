"""PATERN's parts: the triplet loss against torch's reference, triplet sampling, the extrapolation rule
(inherit within the threshold, ask the operator beyond it), IPT rescaling, and the operator's review draft."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch.nn import functional as F

from alignav.models.errors import ModelError
from alignav.models.patern import (
    GAIN_FLOOR,
    PaternConfig,
    PaternNetworks,
    PaternVisualEncoder,
    ProprioEncoder,
    aggregate_labels,
    drop_small_labels,
    extrapolate,
    lift_dark_patches,
    sample_triplets,
    triplet_loss,
)
from alignav.models.spectra import minmax_normalise, minmax_statistics, renormalise
from alignav.webui.review import ReviewDraft


def test_triplet_loss_matches_torchs_reference():
    g = torch.Generator().manual_seed(0)
    a, p, n = (torch.randn(64, 8, generator=g) for _ in range(3))
    for margin in (0.2, 1.0, 3.0):
        ours = triplet_loss(a, p, n, margin)
        ref = F.triplet_margin_loss(a, p, n, margin=margin, p=2, eps=0.0)
        assert torch.allclose(ours, ref, atol=1e-5)


def test_triplet_loss_is_zero_when_negatives_are_a_margin_farther_and_grows_otherwise():
    a = torch.zeros(4, 8)
    p = torch.full((4, 8), 0.01)
    far = torch.zeros(4, 8)
    far[:, 0] = 5.0
    assert triplet_loss(a, p, far, 1.0).item() == 0.0
    near = torch.zeros(4, 8)
    near[:, 0] = 0.5
    assert triplet_loss(a, p, near, 1.0).item() > 0.4
    # Swapping positive and negative turns a satisfied triplet into a violated one.
    assert triplet_loss(a, far, p, 1.0).item() > 5.0


def test_triplet_loss_refuses_mismatched_shapes():
    with pytest.raises(ValueError, match="one shape"):
        triplet_loss(torch.zeros(4, 8), torch.zeros(4, 8), torch.zeros(3, 8))


def test_sampled_triplets_pair_same_labels_and_contrast_others():
    labels = np.array([0] * 50 + [1] * 5 + [2] * 20)
    a, p, n = sample_triplets(labels, 3000, np.random.default_rng(0))
    assert (labels[a] == labels[p]).all() and (labels[a] != labels[n]).all()
    # Anchors are label-balanced: the 5-sample terrain anchors about a third of the triplets.
    assert abs(np.mean(labels[a] == 1) - 1 / 3) < 0.05
    with pytest.raises(ValueError, match="two labels"):
        sample_triplets(np.zeros(10, int), 5, np.random.default_rng(0))


def test_encoders_have_the_thesis_shapes():
    v = PaternVisualEncoder()
    z = v(torch.randn(2, 3, 64, 64))
    assert z.shape == (2, 8) and torch.allclose(z.norm(dim=1), torch.ones(2))  # unit vectors: the margin sets the scale
    assert 200_000 < sum(p.numel() for p in v.parameters()) < 300_000  # "approximately 250k parameters"
    assert ProprioEncoder(703)(torch.randn(2, 703)).shape == (2, 8)


def test_the_visual_encoder_sees_dark_ground_alike_at_any_light_and_keeps_daylight_brightness():
    torch.manual_seed(0)
    v = PaternVisualEncoder().eval()
    tint = torch.tensor([0.9, 0.6, 0.3])[:, None, None]
    near = torch.rand(4, 3, 64, 64) * tint * 0.4 - 0.5  # mean intensity 0.12: ground in the headlight
    far = (near + 0.5) * 0.3 - 0.5  # the same ground at 30 % of that light
    day = torch.rand(4, 3, 64, 64) * tint * 1.2 - 0.5  # 0.36: daylight
    brighter = (day + 0.5) * 1.6 - 0.5  # 0.58: brighter ground of the same colour (marble rocks, not pebbles)
    with torch.no_grad():
        assert torch.allclose(v(near), v(far), atol=1e-5)
        assert (v(day) - v(brighter)).norm(dim=1).min() > 1e-3  # in daylight, brightness still counts
        recoloured = (near + 0.5)[:, [2, 1, 0]] - 0.5
        assert (v(near) - v(recoloured)).norm(dim=1).min() > 1e-3  # and so does colour, day or night
        assert torch.isfinite(v(torch.full((1, 3, 64, 64), -0.5))).all()  # an unlit patch: no division by zero
    lifted = lift_dark_patches(far) + 0.5
    assert torch.allclose(lifted.mean(dim=(1, 2, 3)), torch.full((4,), GAIN_FLOOR))
    assert torch.equal(lift_dark_patches(day), day)


def test_an_adapted_model_from_before_the_dark_patch_lift_is_refused(tmp_path):
    from alignav.store.registry import load_model
    nets = PaternNetworks(12)
    torch.save({"method": "patern", "proprio_in": 12, "state": nets.state_dict()}, tmp_path / "weights.pt")
    with pytest.raises(ModelError, match="adapt its base again"):
        load_model(tmp_path)


def test_small_clusters_are_not_terrains_to_match_against():
    labels = np.array([0] * 300 + [1] * 3 + [2] * 200)
    out = drop_small_labels(labels)
    assert (out[labels == 1] == -1).all() and (out[labels != 1] == labels[labels != 1]).all()
    a, p, n = sample_triplets(out, 500, np.random.default_rng(0))
    assert not np.isin(np.concatenate([a, p, n]), np.flatnonzero(labels == 1)).any()


def _blobs(rng, centres, n=60, spread=0.05):
    z = np.concatenate([c + rng.normal(0, spread, (n, len(c))) for c in centres])
    return z, np.repeat(np.arange(len(centres)), n)


def test_extrapolation_inherits_within_the_threshold_and_asks_beyond_it():
    rng = np.random.default_rng(0)
    known_c = [np.array([0.0, 0, 0, 0, 0, 0, 0, 0]), np.array([3.0, 0, 0, 0, 0, 0, 0, 0]),
               np.array([0.0, 3, 0, 0, 0, 0, 0, 0])]
    z_known, labels = _blobs(rng, known_c)
    vis_known, _ = _blobs(rng, [c * 2 for c in known_c])
    # New ground: one terrain that feels like known 1 (0.4 away), one that feels like nothing (5 away).
    z_new, truth = _blobs(rng, [known_c[1] + np.r_[0, 0.4, 0, 0, 0, 0, 0, 0], np.r_[0, 0, 5.0, 0, 0, 0, 0, 0]])
    vis_new = rng.normal(10.0, 0.1, (len(z_new), 8))  # it all looks new
    ex = extrapolate(z_known, labels, z_new, vis_known, vis_new, PaternConfig(threshold=1.0, k_max=4))
    assert len(ex) == 2
    by_truth = {int(np.bincount(truth[e.members]).argmax()): e for e in ex}
    assert by_truth[0].inherited == 1 and by_truth[0].distance == pytest.approx(0.4, abs=0.1)
    assert by_truth[0].visually_novel and not by_truth[0].needs_operator
    assert by_truth[1].needs_operator and by_truth[1].inherited is None and by_truth[1].distance > 4
    agg = aggregate_labels(labels, len(z_new), ex)
    assert (agg[:len(labels)] == labels).all()
    assert (agg[len(labels):][truth == 0] == 1).all() and (agg[len(labels):][truth == 1] == -1).all()
    # The same terrain is asked about once the threshold is below its distance.
    strict = extrapolate(z_known, labels, z_new, vis_known, vis_new, PaternConfig(threshold=0.2, k_max=4))
    assert all(e.needs_operator for e in strict)


def test_a_cluster_that_feels_as_much_like_two_differently_ranked_terrains_is_put_to_the_operator():
    rng = np.random.default_rng(1)
    e = np.eye(8)
    known_c = [0.0 * e[0], 2.0 * e[0], 2.0 * e[0] + 1.2 * e[1]]
    z_known, labels = _blobs(rng, known_c, spread=0.03)
    vis_known, _ = _blobs(rng, [c * 2 for c in known_c], spread=0.03)
    # New ground: one terrain midway between known 1 and 2 (0.6 from each), one clearly like known 1.
    z_new, truth = _blobs(rng, [2.0 * e[0] + 0.6 * e[1], 2.0 * e[0] + 0.1 * e[1] + 0.5 * e[2]], spread=0.03)
    vis_new = rng.normal(10.0, 0.1, (len(z_new), 8))
    config = PaternConfig(threshold=1.0, k_max=2)

    def by_truth(ex):
        return {int(np.bincount(truth[x.members]).argmax()): x for x in ex}

    ex = by_truth(extrapolate(z_known, labels, z_new, vis_known, vis_new, config, ranks={0: 0, 1: 1, 2: 2}))
    mid, clear = ex[0], ex[1]
    assert mid.ambiguous and mid.needs_operator and mid.distance < config.threshold
    assert {mid.nearest_known, mid.runner_up} == {1, 2}
    assert mid.runner_up_distance == pytest.approx(mid.distance, abs=0.05)
    assert clear.inherited == 1 and not clear.ambiguous and clear.runner_up == 2
    assert clear.distance < config.ambiguity_ratio * clear.runner_up_distance
    # Equally preferred, the two known terrains are one choice: nothing to ask.
    same = by_truth(extrapolate(z_known, labels, z_new, vis_known, vis_new, config, ranks={0: 0, 1: 1, 2: 1}))
    assert same[0].inherited in (1, 2) and not same[0].ambiguous and same[0].runner_up == 0
    # The thesis's rule alone (no ratio test) guesses.
    guess = by_truth(extrapolate(z_known, labels, z_new, vis_known, vis_new,
                                 PaternConfig(threshold=1.0, k_max=2, ambiguity_ratio=1.0), ranks={0: 0, 1: 1, 2: 2}))
    assert guess[0].inherited in (1, 2)


def test_every_member_of_an_inherited_cluster_is_retrained_with_its_label():
    # As in the thesis, the cluster's verdict is its members': leaving out the members whose own feel lay
    # nearer another terrain was tried and measured worse at the pebble night (README, PATERN).
    rng = np.random.default_rng(2)
    e = np.eye(8)
    known_c = [0.0 * e[0], 3.0 * e[0]]
    z_known, labels = _blobs(rng, known_c, spread=0.03)
    vis_known, _ = _blobs(rng, known_c, spread=0.03)
    # One cluster (k = 2: the other is far away): 60 samples that feel like known 0, and 10 that on their
    # own lie nearer known 1 (1.2 away, against 1.8 from known 0); the cluster inherits known 0.
    z_new = np.concatenate([0.3 * e[0] + rng.normal(0, 0.03, (60, 8)), 1.8 * e[0] + rng.normal(0, 0.03, (10, 8)),
                            5.0 * e[3] + rng.normal(0, 0.03, (60, 8))])
    ex = extrapolate(z_known, labels, z_new, vis_known, rng.normal(0, 1, (len(z_new), 8)),
                     PaternConfig(threshold=1.0, k_max=2))
    like0 = next(x for x in ex if 0 in x.members)
    assert like0.inherited == 0 and set(like0.members) == set(range(70))
    far = next(x for x in ex if 70 in x.members)
    assert far.needs_operator  # 5 away from both
    new = aggregate_labels(labels, len(z_new), ex)[len(labels):]
    assert (new[:70] == 0).all() and (new[70:] == -1).all()


def test_extrapolation_refuses_a_tiny_adaptation_set():
    with pytest.raises(ValueError, match="at least 4"):
        extrapolate(np.zeros((10, 8)), np.repeat([0, 1], 5), np.zeros((3, 8)), np.zeros((10, 8)), np.zeros((3, 8)),
                    PaternConfig())


def test_renormalise_puts_two_datasets_on_one_scale():
    rng = np.random.default_rng(0)
    mask = np.ones((2, 5), bool)
    mask[1, 3:] = False
    a_raw, b_raw = rng.normal(0, 1, (40, 2, 5)), rng.normal(2, 3, (30, 2, 5))
    (alo, ahi), (blo, bhi) = minmax_statistics(a_raw, mask), minmax_statistics(b_raw, mask)
    b_on_a = renormalise(minmax_normalise(b_raw, blo, bhi, mask), blo, bhi, alo, ahi)
    assert np.allclose(b_on_a, minmax_normalise(b_raw, alo, ahi, mask), atol=1e-5)


def test_review_draft_keeps_the_inferred_places_until_the_operator_changes_one():
    base = [[2], [0, 3], [1]]
    novel = [{"id": 4, "inherited": 2, "needs_operator": False}, {"id": 5, "inherited": 1, "needs_operator": False},
             {"id": 6, "inherited": None, "needs_operator": True},
             {"id": 7, "inherited": None, "needs_operator": True, "ambiguous": True, "nearest_known": 0, "runner_up": 1}]
    d = ReviewDraft(base, novel)
    assert d.unplaced() == [6, 7]
    with pytest.raises(ValueError, match="need a place"):
        d.to_ranking()
    assert "needs you" in d.describe_place(6) and "nothing known" in d.describe_place(6)
    assert "as much like known cluster 0 as like 1" in d.describe_place(7)
    d.set_place(7, 0)
    d.set_place(6, 3)  # below every known terrain
    assert d.to_ranking() == [[2, 4, 7], [0, 3], [1, 5], [6]]
    assert d.changed  # 6 had no proposal
    d.set_place(4, 1)
    assert d.to_ranking() == [[2, 7], [0, 3, 4], [1, 5], [6]]
    assert "your change" in d.describe_place(4) and "as PATERN inferred" in d.describe_place(5)
    with pytest.raises(KeyError):
        d.set_place(0, 1)  # a known cluster is not reviewed here
    with pytest.raises(ValueError):
        d.set_place(4, 9)
