"""VOILA's reward (dissertation chapter 3): keypoint match density against one demonstration video.

The demonstration is a sequence of frames ``I_1 .. I_n`` from a physically different agent (a person
filming with a phone, a camera far higher than the robot's). The learner's reward for a transition
``(O_t, a_t, O_t+1)`` compares its views with the demo frame most like them:

- match density ``d(O1, O2)`` = keypoint matches between O1 and O2 / keypoints detected in O2
  (local features, 2-nearest-neighbour ratio test), in [0, 1];
- ``I_t``: the demo frame with the most matches to ``O_t``, found by linear search over the whole demo at
  the start of an episode and afterwards among the frames from the previous ``I`` to 3 frames on;
  ``J_t``: the frame after ``I_t``;
- ``R = F + V - lambda |a_steer|`` while alive, ``-10`` when done (a collision, or fewer than 10 matches
  with ``I_t+1``), with ``F = d(O_t+1, I_t+1)`` and ``V = gamma d(O_t+1, J_t) - d(O_t, J_t)``; an episode
  whose retrieved frame comes within ``window`` of the demo's last frame has finished the route.

The thesis used SuperPoint; here OpenCV's SIFT, ORB or AKAZE (no weights to fetch), chosen by
measurement (``alignav bench voila-features``). Pure functions on images and arrays: no files, no simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

# AKAZE left OpenCV's main modules in 5.0 (it is in opencv-contrib there); it is offered where the build has it.
DETECTORS = ("sift", "orb", *(("akaze",) if hasattr(cv2, "AKAZE_create") else ()))


@dataclass(frozen=True)
class RewardSettings:
    """VOILA's reward constants (the thesis's values).

    gamma: discount in the shaping term V; steer_penalty: lambda, per unit of |steering change|;
    done_reward: the reward of a done transition; min_matches: fewer matches with the retrieved demo
    frame than this for ``lost_after`` steps in a row ends the episode; window: how many frames past the
    previous I_t the retrieval looks; advance_margin, advance_tie_sd: the retrieval takes the earliest
    candidate with at least ``advance_margin * best - advance_tie_sd * sqrt(best)`` matches; ratio: Lowe's
    2-NN ratio test threshold.

    Two choices differ from the thesis's words (``alignav bench voila-features``: a driver steered along
    the demonstrated hallway route by its true pose). The thesis's argmax retrieval can only move on, and
    noisy counts ratchet it ahead of the robot: with the walker's demo a median lead of 4.2 m, and 21 m by
    the end, where it ends the episode early; the earliest frame within 80 % of the best lags instead with
    the robot's own demo (5.4 m behind at the end). So candidates within one Poisson spread of the best
    count (``best - sqrt(best)``) are ties, and the earliest is taken: with the walker's demo 0.7 m behind
    (median and at the end), with the robot's exactly on (as the argmax). And one weak step alone does not
    end an episode, three in a row do: across the phone's viewpoint ORB finds fewer than 10 matches on 15 %
    of the steps even on the demonstrated path (with the robot's own demo, on none).
    """

    gamma: float = 0.99
    steer_penalty: float = 0.01
    done_reward: float = -10.0
    min_matches: int = 10
    lost_after: int = 3
    window: int = 3
    advance_margin: float = 1.0
    advance_tie_sd: float = 1.0
    ratio: float = 0.75


@dataclass(frozen=True)
class Features:
    """Keypoints ``[N, 2]`` (pixels) and their descriptors ``[N, D]`` of one image, and the descriptor norm."""

    points: np.ndarray
    descriptors: np.ndarray
    norm: int  # cv2.NORM_L2 (float descriptors) or cv2.NORM_HAMMING (binary)

    def __len__(self) -> int:
        return len(self.points)


def make_detector(name: str, max_features: int = 1000) -> cv2.Feature2D:
    """An OpenCV local feature detector and descriptor: ``sift``, ``orb`` or (where built) ``akaze``."""
    if name not in DETECTORS:
        raise ValueError(f"unknown detector {name!r}; this OpenCV ({cv2.__version__}) offers {', '.join(DETECTORS)}")
    # Looked up by name: OpenCV's type stubs do not list every factory its builds carry.
    factory = getattr(cv2, f"{name.upper()}_create")
    if name == "sift":
        return factory(nfeatures=max_features)
    if name == "orb":
        return factory(nfeatures=max_features, fastThreshold=7)
    return factory(threshold=0.0005)


def detect(detector: cv2.Feature2D, image: np.ndarray, max_features: int = 1000) -> Features:
    """Keypoints and descriptors of an RGB (or grey) uint8 image; the strongest ``max_features`` kept."""
    grey = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) if image.ndim == 3 else image
    keypoints, descriptors = detector.detectAndCompute(grey, None)
    binary = descriptors is not None and descriptors.dtype == np.uint8
    norm = cv2.NORM_HAMMING if binary else cv2.NORM_L2
    if descriptors is None or not keypoints:
        return Features(np.zeros((0, 2), np.float32), np.zeros((0, 32 if binary else 128), np.float32), norm)
    if len(keypoints) > max_features:  # AKAZE has no cap of its own
        keep = np.argsort([-k.response for k in keypoints])[:max_features]
        keypoints, descriptors = [keypoints[i] for i in keep], descriptors[keep]
    return Features(np.array([k.pt for k in keypoints], np.float32), descriptors, norm)


def count_matches(a: Features, b: Features, ratio: float = 0.75) -> int:
    """b's keypoints matched by a's under Lowe's ratio test (best closer than ``ratio`` x second best), each
    counted once: several of a's keypoints (a view with many more of them, grass, a repeated texture) may pick
    the same one of b's, and counting each pick would let the density pass 1 (a first 60-step run on grass
    earned 1000 a episode so)."""
    if len(a) == 0 or len(b) < 2:
        return 0
    if a.norm != b.norm:
        raise ValueError("features of two different detectors cannot be matched")
    pairs = cv2.BFMatcher(a.norm).knnMatch(a.descriptors, b.descriptors, k=2)
    return len({p[0].trainIdx for p in pairs if len(p) == 2 and p[0].distance < ratio * p[1].distance})


def match_density(o1: Features, o2: Features, ratio: float = 0.75) -> float:
    """d(O1, O2) in [0, 1]: O2's keypoints that O1's match, over the keypoints detected in O2 (0 where O2 has none)."""
    return count_matches(o1, o2, ratio) / len(o2) if len(o2) else 0.0


def retrieve(obs: Features, demo: list[Features], previous: int | None, window: int = 3, ratio: float = 0.75,
             margin: float = 1.0, tie_sd: float = 0.0) -> tuple[int, dict[int, int]]:
    """The demo frame most like ``obs`` and the match counts of every candidate: a linear search over the whole
    demo when ``previous`` is None (an episode's first view), else among frames ``previous .. previous + window``.
    The frame taken is the earliest candidate with at least ``margin * best - tie_sd * sqrt(best)`` matches
    (margin 1, tie_sd 0: the best, ties to the earlier frame). ``tie_sd`` counts candidates within that many
    of the best count's Poisson spreads as ties: a count of 9 is noisy by 3, one of 400 by 20."""
    if not demo:
        raise ValueError("the demonstration has no frames")
    last = len(demo) - 1
    candidates = range(len(demo)) if previous is None else range(previous, min(previous + window, last) + 1)
    counts = {i: count_matches(obs, demo[i], ratio) for i in candidates}
    best = max(counts.values())
    return min(i for i in candidates if counts[i] >= margin * best - tie_sd * best ** 0.5), counts


def voila_reward(f: float, v: float, steer_change: float, done: bool, settings: RewardSettings) -> float:
    """R = F + V - lambda |a_steer| while alive, the done reward otherwise."""
    return settings.done_reward if done else f + v - settings.steer_penalty * abs(steer_change)


@dataclass
class RewardStep:
    reward: float
    done: bool
    frame: int  # I_t+1, the retrieved demo frame
    matches: int
    f: float
    v: float
    reason: str = ""  # why done: "collision", "lost" (too few matches), "end" (the demo's last frame reached)


@dataclass
class DemoReward:
    """The reward of one episode against one demonstration: ``reset`` on the first view, ``step`` on each next one.

    demo: the demonstration's features, in order. Between calls it keeps the last view's features, the
    retrieved frame and the last view's match counts (each view is matched against each candidate frame
    once: a step costs the window's matches, not twice as many); nothing is learned.
    """

    demo: list[Features]
    settings: RewardSettings = field(default_factory=RewardSettings)
    frame: int = 0
    _last: Features | None = None
    _last_counts: dict[int, int] = field(default_factory=dict)
    _weak_steps: int = 0

    def _density(self, count: int, frame: int) -> float:
        return count / len(self.demo[frame]) if len(self.demo[frame]) else 0.0

    def reset(self, obs: Features) -> int:
        """Start an episode at view ``obs``: the nearest demo frame by linear search; returns its index."""
        self.frame, self._last_counts = retrieve(obs, self.demo, None, ratio=self.settings.ratio)
        self._last, self._weak_steps = obs, 0
        return self.frame

    def step(self, obs_next: Features, steer_change: float, collided: bool = False) -> RewardStep:
        """The reward of the transition from the last view to ``obs_next``."""
        if self._last is None:
            raise RuntimeError("reset() the reward on the episode's first view before step()")
        s, last = self.settings, len(self.demo) - 1
        frame, counts = retrieve(obs_next, self.demo, self.frame, s.window, s.ratio, s.advance_margin,
                                 s.advance_tie_sd)  # I_t+1
        j = min(self.frame + 1, last)  # J_t: the frame after I_t, always among the candidates
        if j not in self._last_counts:
            self._last_counts[j] = count_matches(self._last, self.demo[j], s.ratio)
        f = self._density(counts[frame], frame)
        v = s.gamma * self._density(counts[j], j) - self._density(self._last_counts[j], j)
        self._weak_steps = self._weak_steps + 1 if counts[frame] < s.min_matches else 0
        reason = "collision" if collided else "lost" if self._weak_steps >= s.lost_after else ""
        reward = voila_reward(f, v, steer_change, bool(reason), s)
        if not reason and frame >= last - s.window:
            reason = "end"  # the demo's last frames are in reach: the route is done, rewarded, and the episode ends
        self.frame, self._last, self._last_counts = frame, obs_next, counts
        return RewardStep(reward, bool(reason), frame, counts[frame], f, v, reason)
