"""The base's velocity controller: closes the yaw-rate loop on the gyro, as a skid-steer base needs.

A skid-steer robot's turn rate for a given wheel-speed difference depends on how its tyres slip, which
changes with speed, load and ground: the simulated Husky, commanded open-loop, turns 1.1 to 1.7 times
the commanded rate (on cement, 0.9 m/s at 0.6 1/m: a 1.23 m radius for the 1.67 m planned). A planner
whose arcs are not the ones driven cuts inside every corner it planned round, so the closed loop
(``sim.navigate``, ``sim.live``) drives through this controller: an integral term on the odometry's
yaw-rate error (the fused gyro) trims the turn command. The recorder's drivers command the wheels
open-loop; their data is exploration, where no arc has to be followed.

It also reports a stall: told to move, the odometry (low-passed) says it does not, for ``stall_report_s``
(the wheels spin in a hollow between rocks, or the body is held against the fence). The planner cannot
see that (nothing it reads changes) and would command the same arc for good; ``sim.navigate`` recovers.
"""

from __future__ import annotations

from dataclasses import dataclass

from .robot import HuskyRobot


@dataclass(frozen=True)
class YawRateGains:
    integral_per_s: float = 4.0  # trim added per second per rad/s of error (time constant 0.25 s)
    max_trim_rad_s: float = 0.8  # anti-windup: a body held against a wall cannot turn, however it is told
    stall_fraction: float = 0.3  # moving slower than this fraction of the commanded speed is a stall
    stall_release_s: float = 0.5  # time constant of the trim's decay while stalled
    moving_command: float = 0.1  # commands above this (m/s, rad/s) ask for motion; below, nothing can stall
    speed_filter_s: float = 0.2  # time constant of the low-passed speed and turn rate the stall report reads
    stall_report_s: float = 2.0  # stalled this long, ``stalled`` is true (from rest the base is at speed in 0.4 s)


class BaseController:
    """Holds the planner's (v, omega) and drives the robot's wheels so that the chassis turns at omega."""

    def __init__(self, robot: HuskyRobot, gains: YawRateGains = YawRateGains()):
        self.robot, self.gains = robot, gains
        self.v, self.omega, self.trim = 0.0, 0.0, 0.0
        self.speed, self.turn_rate = 0.0, 0.0  # low-passed odometry (m/s, rad/s)
        self.stall_s = 0.0  # how long it has been told to move and has not (s)

    @property
    def stalled(self) -> bool:
        return self.stall_s >= self.gains.stall_report_s

    def set(self, v_mps: float, omega_rad_s: float) -> None:
        self.v, self.omega = float(v_mps), float(omega_rad_s)
        if self.v == 0.0 and self.omega == 0.0:
            self.trim = 0.0  # stopped: nothing to track, start the next turn from no trim
            self.stall_s = 0.0

    def clear_stall(self) -> None:
        """Forget the stall (after a recovery: the next command gets its own ``stall_report_s``)."""
        self.stall_s = 0.0

    def step(self) -> None:
        """One physics tick: update the trim from the measured yaw rate, command the wheels, integrate."""
        speed = float(self.robot.odom_twist[0])
        if abs(self.v) > self.gains.moving_command and abs(speed) < self.gains.stall_fraction * abs(self.v):
            # Stalled (a rock in front of a wheel): the turn error is not the tyres' slip, and a wound-up
            # trim would slow one side's wheels, which then cannot climb out. Let the trim go.
            self.trim *= max(0.0, 1.0 - self.robot.dt / self.gains.stall_release_s)
        elif self.v != 0.0 or self.omega != 0.0:
            error = self.omega - float(self.robot.odom_twist[2])
            limit = self.gains.max_trim_rad_s
            self.trim = min(limit, max(-limit, self.trim + self.gains.integral_per_s * error * self.robot.dt))
        self.robot.command(self.v, self.omega + self.trim)
        self.robot.step()
        self.count_stall()

    def count_stall(self) -> None:
        """Low-pass the odometry's speed and turn rate; add a tick to ``stall_s`` while they fall short of
        the command (a forward command: the speed along it; a turn in place: the turn rate), else reset it."""
        a = min(1.0, self.robot.dt / self.gains.speed_filter_s)
        self.speed += a * (float(self.robot.odom_twist[0]) - self.speed)
        self.turn_rate += a * (float(self.robot.odom_twist[2]) - self.turn_rate)
        g = self.gains
        if abs(self.v) > g.moving_command:
            short = self.speed * (1.0 if self.v > 0 else -1.0) < g.stall_fraction * abs(self.v)
        elif abs(self.omega) > g.moving_command:
            short = self.turn_rate * (1.0 if self.omega > 0 else -1.0) < g.stall_fraction * abs(self.omega)
        else:
            short = False
        self.stall_s = self.stall_s + self.robot.dt if short else 0.0
