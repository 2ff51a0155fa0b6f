"""VOILA's reward (models/voila.py): match density, demo-frame retrieval, R = F + V - lambda |a|, done at -10.

The demonstration here is a camera panning across a wide picture: frame i is the window at 24 i pixels,
so consecutive frames overlap and frames far apart share nothing."""

import cv2
import numpy as np
import pytest
from skimage import data

from alignav.models.voila import (
    DETECTORS,
    DemoReward,
    Features,
    RewardSettings,
    count_matches,
    detect,
    make_detector,
    match_density,
    retrieve,
    voila_reward,
)

PANORAMA = np.hstack([cv2.resize(img, (480, 360)) for img in (data.astronaut(), data.coffee(), data.chelsea(), data.rocket())])
STEP_PX = 24


def frame(offset_px: float, noise: float = 0.0, seed: int = 0) -> np.ndarray:
    """The 240 x 180 window at ``offset_px`` (sub-pixel shifts interpolated), with optional sensor noise."""
    m = np.array([[1.0, 0.0, offset_px], [0.0, 1.0, 90.0]])
    img = cv2.warpAffine(PANORAMA, m, (240, 180), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
    if noise:
        img = np.clip(img + np.random.default_rng(seed).normal(0, noise, img.shape), 0, 255).astype(np.uint8)
    return img


@pytest.fixture(scope="module")
def orb():
    return make_detector("orb")


@pytest.fixture(scope="module")
def demo(orb):
    return [detect(orb, frame(STEP_PX * i)) for i in range(60)]


def test_match_density_is_high_for_the_same_view_low_for_another_and_counts_over_the_second_image(orb):
    a, a_noisy, b = detect(orb, frame(100)), detect(orb, frame(100.5, noise=4)), detect(orb, frame(1200))
    same, other = match_density(a_noisy, a), match_density(a_noisy, b)
    assert 0.3 < same <= 1.0 and 0.0 <= other < 0.05
    # d(O1, O2) divides by O2's keypoints, so it is not symmetric in general.
    assert match_density(a_noisy, a) == pytest.approx(count_matches(a_noisy, a) / len(a))
    flat = detect(orb, np.full((120, 160, 3), 128, np.uint8))
    assert len(flat) == 0 and match_density(a, flat) == 0.0 and match_density(flat, a) == 0.0


def test_a_keypoint_of_the_second_image_counts_once_however_many_of_the_first_pick_it(orb):
    """A view with many more keypoints than the demo frame (grass, a repeated texture) cannot push the density
    past 1: each of O2's keypoints counts once, however many of O1's pick it."""
    b = detect(orb, frame(100))
    few = Features(b.points[:5], b.descriptors[:5], b.norm)
    many = Features(np.repeat(b.points[:5], 40, axis=0), np.repeat(b.descriptors[:5], 40, axis=0), b.norm)
    assert count_matches(many, few) <= 5 and match_density(many, few) <= 1.0
    assert count_matches(few, b) == 5 and match_density(many, b) == pytest.approx(5 / len(b))


def test_every_offered_detector_finds_the_same_view(orb):
    for name in DETECTORS:
        det = make_detector(name)
        a, b = detect(det, frame(300)), detect(det, frame(301, noise=3))
        assert match_density(b, a) > 5 * match_density(b, detect(det, frame(1500))) + 0.05, name


def test_detectors_are_named_and_not_mixed(orb):
    with pytest.raises(ValueError, match="unknown detector 'superpoint'.*offers sift, orb"):
        make_detector("superpoint")
    with pytest.raises(ValueError, match="different detectors"):
        count_matches(detect(orb, frame(0)), detect(make_detector("sift"), frame(0)))


def test_retrieval_searches_the_whole_demo_first_then_only_the_next_frames(orb, demo):
    obs = detect(orb, frame(STEP_PX * 40 + 3, noise=3))
    best, counts = retrieve(obs, demo, None)
    assert best == 40 and counts[40] >= 10 and len(counts) == len(demo)
    # From frame 10 the window reaches 13: the view of frame 40 is not found, the best of 10..13 is.
    near, counts = retrieve(obs, demo, 10, window=3)
    assert 10 <= near <= 13 and sorted(counts) == [10, 11, 12, 13]
    assert retrieve(obs, demo, 59, window=3)[0] == 59  # the window stops at the demo's end
    with pytest.raises(ValueError, match="no frames"):
        retrieve(obs, [], None)


def test_the_reward_formula_alive_and_done():
    s = RewardSettings()
    assert voila_reward(0.4, 0.1, 0.5, False, s) == pytest.approx(0.4 + 0.1 - 0.01 * 0.5)
    assert voila_reward(0.4, 0.1, -0.5, False, s) == pytest.approx(0.495)  # |a_steer|
    assert voila_reward(0.9, 0.9, 0.0, True, s) == -10.0


def test_an_episode_that_follows_the_demo_is_rewarded_and_one_that_leaves_it_is_done(orb, demo):
    reward = DemoReward(demo)
    with pytest.raises(RuntimeError, match="reset"):
        DemoReward(demo).step(demo[0], 0.0)
    assert reward.reset(detect(orb, frame(STEP_PX * 5 + 2, noise=3))) == 5
    frames, rewards = [], []
    for k in range(6, 12):  # the learner moves on along the demo
        step = reward.step(detect(orb, frame(STEP_PX * k + 2, noise=3, seed=k)), steer_change=0.1)
        frames.append(step.frame)
        rewards.append(step.reward)
        assert not step.done and step.f > 0.2
    assert frames == sorted(frames) and frames[-1] >= 10 and min(rewards) > 0
    # The retrieval takes the earliest frame within 80 % of the best: it does not run ahead of the learner.
    assert all(abs(f - k) <= 1 for f, k in zip(frames, range(6, 12)))
    # Standing still scores less than moving on: V rewards approaching J_t, the frame after I_t.
    still, moving = DemoReward(demo), DemoReward(demo)
    for r in (still, moving):
        r.reset(detect(orb, frame(STEP_PX * 20, noise=3)))
    v_still = still.step(detect(orb, frame(STEP_PX * 20, noise=3, seed=1)), 0.0).v
    v_moving = moving.step(detect(orb, frame(STEP_PX * 21, noise=3, seed=1)), 0.0).v
    assert v_moving > v_still
    # Views the demo never saw: fewer than 10 matches with I_t+1 three steps running, so done at -10.
    elsewhere = detect(orb, cv2.resize(data.hubble_deep_field(), (240, 180)))
    weak = [reward.step(elsewhere, 0.0) for _ in range(3)]
    assert [w.done for w in weak] == [False, False, True] and weak[0].matches < 10
    assert weak[-1].reason == "lost" and weak[-1].reward == -10.0 and weak[0].reward < 0.05
    once = DemoReward(demo, RewardSettings(lost_after=1))  # the thesis's rule: one such step ends it
    once.reset(demo[7])
    assert once.step(elsewhere, 0.0).reason == "lost"
    hit = DemoReward(demo)
    hit.reset(demo[3])
    crash = hit.step(demo[4], 0.0, collided=True)
    assert crash.done and crash.reason == "collision" and crash.reward == -10.0


def test_reaching_the_demos_last_frame_ends_the_episode_rewarded(orb, demo):
    reward = DemoReward(demo)
    reward.reset(detect(orb, frame(STEP_PX * 57, noise=3)))
    steps = [reward.step(detect(orb, frame(STEP_PX * k, noise=3, seed=int(2 * k))), 0.0) for k in (58, 59, 59.5)]
    end = next(st for st in steps if st.done)
    assert end.reason == "end" and end.frame >= 56 and end.reward > 0
