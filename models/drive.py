"""How a VOILA policy drives: its action changes the steering and throttle, and the state it reads.

One module for the rules both sides must share: the simulator's environment, in which a policy learns
(sim/voila_env.py), and the service, which drives a real or simulated robot with the learned policy one camera
frame or laser scan at a time (``PolicyDriver``). A policy that learned under one rule and drove under another
would steer wrong without any error.

The action is two numbers in [-1, 1]: a change of steering and a change of throttle (dissertation chapter 3,
"changes of steering and throttle"). Speed is ``throttle * max_speed_mps`` with the throttle held in
[``min_throttle``, 1] (a policy that could stop learned to stand still where the reward was high); turn rate
``steer * max_turn_rad_s``. The state: the latents of the last 3 views (or the scan), the last action and the
steering and throttle (actions change them, so the state must say where they are).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

SCAN_RANGE_M = 8.0  # the laser's range: a beam that hits nothing reads this

@dataclass(frozen=True)
class Controls:
    """control_hz: actions per second; max_speed_mps (m/s), max_turn_rad_s (rad/s): at full throttle, full
    steer; throttle_step, steer_step: the change an action of magnitude 1 makes; min_throttle: the least
    throttle (a fraction of full speed)."""

    control_hz: float = 10.0
    max_speed_mps: float = 0.8
    max_turn_rad_s: float = 1.2
    throttle_step: float = 0.25
    steer_step: float = 0.25
    min_throttle: float = 0.25


@dataclass(frozen=True)
class ControlState:
    """Steering in [-1, 1] and throttle in [min_throttle, 1]; a new drive starts straight at the least throttle."""

    steer: float
    throttle: float

    @staticmethod
    def start(c: Controls) -> ControlState:
        return ControlState(0.0, c.min_throttle)

    def as_array(self) -> np.ndarray:
        return np.array([self.steer, self.throttle], np.float32)


def apply_action(state: ControlState, action, c: Controls) -> tuple[ControlState, float]:
    """The steering and throttle after ``action`` (clipped to [-1, 1]), and the change of steering it made
    (the reward's steering penalty is on it)."""
    a = np.clip(np.asarray(action, dtype=float).reshape(2), -1.0, 1.0)
    steer_change = float(a[0]) * c.steer_step
    steer = float(np.clip(state.steer + steer_change, -1.0, 1.0))
    throttle = float(np.clip(state.throttle + float(a[1]) * c.throttle_step, c.min_throttle, 1.0))
    return ControlState(steer, throttle), steer_change


def velocity_command(state: ControlState, c: Controls) -> tuple[float, float]:
    """(v in m/s, omega in rad/s) for the steering and throttle."""
    return state.throttle * c.max_speed_mps, state.steer * c.max_turn_rad_s


def hausdorff_m(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric Hausdorff distance (m) between two paths ``[N, 2]``: how VOILA scores a drive against the
    demonstrated path (the benchmark, and a simulated robot's drive-policy summary)."""
    from scipy.spatial.distance import directed_hausdorff
    return float(max(directed_hausdorff(a, b)[0], directed_hausdorff(b, a)[0]))


def latent_state(latents: list[np.ndarray], last_action: np.ndarray, control: ControlState) -> np.ndarray:
    """The image policy's state: the stacked latents (oldest first), the last action, the steering and throttle."""
    return np.concatenate([*latents, last_action, control.as_array()]).astype(np.float32)


def scan_state(scan_m: np.ndarray, range_m: float, last_action: np.ndarray, control: ControlState) -> np.ndarray:
    """The LiDAR policy's state: the scan scaled to [0, 1] by its range, the last action, the steering and throttle."""
    scaled = np.clip(np.nan_to_num(np.asarray(scan_m, np.float32), nan=range_m, posinf=range_m), 0.0, range_m) / range_m
    return np.concatenate([scaled, last_action, control.as_array()]).astype(np.float32)


class PolicyDriver:
    """A learned policy driving one robot, an observation at a time: ``step`` takes what the policy reads
    (a view's latent, or a scan) and returns the velocity command. It keeps what the state needs between calls
    (the last 3 latents, the last action, the steering and throttle); ``reset`` starts a new drive.

    ``policy(state) -> action`` is the learned policy (deterministic); ``kind`` is ``latent`` or ``scan``."""

    def __init__(self, policy: Callable[[np.ndarray], np.ndarray], kind: str, controls: Controls = Controls(),
                 stack: int = 3, scan_range_m: float = SCAN_RANGE_M):
        if kind not in ("latent", "scan"):
            raise ValueError(f"kind is 'latent' or 'scan', got {kind!r}")
        self.policy, self.kind, self.controls, self.stack, self.scan_range_m = policy, kind, controls, stack, scan_range_m
        self.reset()

    def reset(self) -> None:
        self.latents: list[np.ndarray] = []
        self.last_action = np.zeros(2, np.float32)
        self.control = ControlState.start(self.controls)
        self.steps = 0

    def step(self, observation: np.ndarray) -> dict:
        """The command for this observation: ``v`` (m/s), ``omega`` (rad/s), the ``steer`` and ``throttle``
        it holds, the ``action`` the policy chose and the drive's ``step`` count."""
        obs = np.asarray(observation, np.float32).ravel()
        if not np.all(np.isfinite(obs)) and self.kind == "latent":
            raise ValueError("the observation has non-finite values")
        if self.kind == "latent":
            self.latents = [obs] * self.stack if not self.latents else self.latents[1:] + [obs]
            state = latent_state(self.latents, self.last_action, self.control)
        else:
            state = scan_state(obs, self.scan_range_m, self.last_action, self.control)
        action = np.clip(np.asarray(self.policy(state), np.float32).reshape(2), -1.0, 1.0)
        self.control, _ = apply_action(self.control, action, self.controls)
        self.last_action = action
        self.steps += 1
        v, omega = velocity_command(self.control, self.controls)
        return {"v": v, "omega": omega, "steer": self.control.steer, "throttle": self.control.throttle,
                "action": [float(action[0]), float(action[1])], "step": self.steps}
