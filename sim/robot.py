"""A Husky-like skid-steer robot and the sensors a real one carries.

Geometry (Clearpath Husky A200, rounded): chassis 0.99 x 0.67 x 0.22 m, 46 kg; wheels of radius
0.165 m, 2.6 kg, at x = +-0.256 m, y = +-0.2854 m. The base frame is ``base_footprint`` (on the ground
under the chassis centre).

Camera (the ``husky-sim`` profile says the same; a test keeps them equal): 640 x 480, fx = fy = 380 px,
principal point at the image centre, mounted at x = 0.40 m, z = 0.70 m in the base frame, pitched
down 30 degrees (camera body frame x forward). It first sees the ground about 0.77 m ahead of the
base origin.

Sensors read only the physics state:
- IMU at the chassis centre, 200 Hz: specific force (acceleration from the change of the chassis
  velocity, minus gravity, rotated into the chassis frame) and angular velocity, both with noise.
- Wheel joint states: position, velocity and motor effort of the four wheels.
- A 2-D laser scan at 10 Hz from the chassis top (360 beams, 12 m), ray cast in pybullet.
- Odometry as a fused estimator gives it: planar velocity with 1% scale error and noise, heading
  from the gyro-integrated 3-D attitude (see ``_integrate_odometry``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from alignav.models.geometry import CameraModel, transform, wrap_angle

from .scene import Scene, pybullet

CHASSIS_SIZE_M = (0.99, 0.67, 0.22)
CHASSIS_MASS_KG = 46.0
CHASSIS_Z_M = 0.25  # chassis centre above the ground at rest
WHEEL_RADIUS_M = 0.165
WHEEL_WIDTH_M = 0.11
WHEEL_MASS_KG = 2.6
WHEEL_X_M = 0.256
WHEEL_Y_M = 0.2854
TRACK_M = 2 * WHEEL_Y_M
WHEEL_MAX_TORQUE_NM = 45.0
WHEEL_NAMES = ("front_left_wheel", "front_right_wheel", "rear_left_wheel", "rear_right_wheel")
LEFT = (0, 2)
RIGHT = (1, 3)

CAMERA_WIDTH, CAMERA_HEIGHT = 640, 480
CAMERA_FX = CAMERA_FY = 380.0
CAMERA_XYZ_M = (0.40, 0.0, 0.70)
CAMERA_RPY_RAD = (0.0, float(np.radians(30.0)), 0.0)  # positive pitch about y tilts the x axis down

LASER_BEAMS = 360
LASER_HEIGHT_M = 0.45
LASER_MIN_RANGE_M = 0.1
LASER_RANGE_M = 12.0
LASER_NOISE_M = 0.01

GYRO_NOISE_RAD_S = 0.004
ACCEL_NOISE_M_S2 = 0.04
ODOM_SPEED_NOISE_MPS = 0.02
ODOM_SCALE_ERROR = 0.01  # standard deviation of the per-run speed scale error


def husky_camera() -> CameraModel:
    K = np.array([[CAMERA_FX, 0.0, (CAMERA_WIDTH - 1) / 2.0], [0.0, CAMERA_FY, (CAMERA_HEIGHT - 1) / 2.0], [0.0, 0.0, 1.0]])
    return CameraModel.from_mount(K, CAMERA_WIDTH, CAMERA_HEIGHT, list(CAMERA_XYZ_M), list(CAMERA_RPY_RAD))


@dataclass
class ImuReading:
    angular_velocity: np.ndarray  # rad/s, chassis frame
    linear_acceleration: np.ndarray  # m/s^2, chassis frame (specific force: +9.81 on z at rest)
    orientation_xyzw: np.ndarray


@dataclass
class JointReading:
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


class HuskyRobot:
    """The robot in a scene. ``command(v, omega)`` sets the wheel speeds; ``step`` advances physics by one tick."""

    def __init__(self, scene: Scene, start_xy: tuple[float, float], start_yaw: float, rng: np.random.Generator,
                 physics_hz: float = 400.0):
        self.scene = scene
        self.client = scene.client
        self.rng = rng
        self.dt = 1.0 / physics_hz
        self.camera = husky_camera()
        pybullet.setTimeStep(self.dt, physicsClientId=self.client)
        pybullet.setPhysicsEngineParameter(numSolverIterations=30, physicsClientId=self.client)
        c = self.client
        half = [s / 2 for s in CHASSIS_SIZE_M]
        chassis_col = pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half, physicsClientId=c)
        chassis_vis = pybullet.createVisualShape(pybullet.GEOM_BOX, halfExtents=half, rgbaColor=[0.95, 0.75, 0.1, 1],
                                                 physicsClientId=c)
        wheel_col = pybullet.createCollisionShape(pybullet.GEOM_CYLINDER, radius=WHEEL_RADIUS_M, height=WHEEL_WIDTH_M,
                                                  physicsClientId=c)
        wheel_vis = pybullet.createVisualShape(pybullet.GEOM_CYLINDER, radius=WHEEL_RADIUS_M, length=WHEEL_WIDTH_M,
                                               rgbaColor=[0.1, 0.1, 0.1, 1], physicsClientId=c)
        axle_z = WHEEL_RADIUS_M - CHASSIS_Z_M
        positions = [[WHEEL_X_M, WHEEL_Y_M, axle_z], [WHEEL_X_M, -WHEEL_Y_M, axle_z],
                     [-WHEEL_X_M, WHEEL_Y_M, axle_z], [-WHEEL_X_M, -WHEEL_Y_M, axle_z]]
        # Each wheel link's z axis (the cylinder's axis and the joint axis) points along the chassis +y,
        # so a positive joint speed rolls the robot forward.
        wheel_orn = pybullet.getQuaternionFromEuler([-np.pi / 2, 0, 0])
        start_orn = pybullet.getQuaternionFromEuler([0, 0, start_yaw])
        self.body = pybullet.createMultiBody(
            CHASSIS_MASS_KG, chassis_col, chassis_vis, [start_xy[0], start_xy[1], CHASSIS_Z_M + 0.03], start_orn,
            linkMasses=[WHEEL_MASS_KG] * 4, linkCollisionShapeIndices=[wheel_col] * 4,
            linkVisualShapeIndices=[wheel_vis] * 4, linkPositions=positions, linkOrientations=[wheel_orn] * 4,
            linkInertialFramePositions=[[0, 0, 0]] * 4, linkInertialFrameOrientations=[[0, 0, 0, 1]] * 4,
            linkParentIndices=[0] * 4, linkJointTypes=[pybullet.JOINT_REVOLUTE] * 4, linkJointAxis=[[0, 0, 1]] * 4,
            physicsClientId=c)
        for j in range(4):
            # Tyres slide sideways far more easily than they roll-slip: a skid-steer base cannot turn without it.
            pybullet.changeDynamics(self.body, j, lateralFriction=0.9, rollingFriction=0.0, spinningFriction=0.0,
                                    anisotropicFriction=[1.0, 1.0, 0.1],
                                    physicsClientId=c)
            pybullet.setJointMotorControl2(self.body, j, pybullet.VELOCITY_CONTROL, targetVelocity=0.0,
                                           force=WHEEL_MAX_TORQUE_NM, physicsClientId=c)
        self._wheel_friction = [None] * 4
        self._v_cmd = 0.0
        self._w_cmd = 0.0
        self._prev_lin_vel = np.zeros(3)
        self._imu_acc = np.zeros(3)
        self.time_s = 0.0
        # Odometry state (wheel speed + integrated gyro), starts at the true start pose.
        self.odom_pose = np.array([start_xy[0], start_xy[1], start_yaw], dtype=float)
        self.odom_twist = np.zeros(3)  # vx, vy (m/s, level heading frame), omega (rad/s)
        self._odom_scale_error = float(rng.normal(0.0, ODOM_SCALE_ERROR))
        self._settle()

    def _settle(self, seconds: float = 0.5) -> None:
        for _ in range(int(seconds / self.dt)):
            pybullet.stepSimulation(physicsClientId=self.client)
        self._prev_lin_vel = np.array(pybullet.getBaseVelocity(self.body, physicsClientId=self.client)[0])
        x, y, yaw = self.true_pose()
        self.odom_pose = np.array([x, y, yaw])
        self._odom_heading = yaw

    # -- actuation and physics ----------------------------------------------------------------
    def command(self, v_mps: float, omega_rad_s: float) -> None:
        """Set forward speed (m/s) and turn rate (rad/s); skid-steer wheel speeds follow."""
        self._v_cmd, self._w_cmd = float(v_mps), float(omega_rad_s)
        # Skid-steer turns need more wheel-speed difference than the ideal differential drive.
        slip = 1.5
        left = (self._v_cmd - slip * self._w_cmd * TRACK_M / 2) / WHEEL_RADIUS_M
        right = (self._v_cmd + slip * self._w_cmd * TRACK_M / 2) / WHEEL_RADIUS_M
        for j in range(4):
            pybullet.setJointMotorControl2(self.body, j, pybullet.VELOCITY_CONTROL,
                                           targetVelocity=left if j in LEFT else right,
                                           force=WHEEL_MAX_TORQUE_NM, physicsClientId=self.client)

    def step(self) -> None:
        """One physics tick: terrain friction under each wheel, terrain drag on the chassis, integrate."""
        c = self.client
        pos, orn = pybullet.getBasePositionAndOrientation(self.body, physicsClientId=c)
        lin, _ = pybullet.getBaseVelocity(self.body, physicsClientId=c)
        rot = np.array(pybullet.getMatrixFromQuaternion(orn)).reshape(3, 3)
        drag = 0.0
        for j, (wx, wy) in enumerate(((WHEEL_X_M, WHEEL_Y_M), (WHEEL_X_M, -WHEEL_Y_M), (-WHEEL_X_M, WHEEL_Y_M),
                                      (-WHEEL_X_M, -WHEEL_Y_M))):
            p = np.array(pos) + rot @ np.array([wx, wy, 0.0])
            feel = self.scene.feel_at(p[0], p[1])
            drag += feel.drag_n_per_mps / 4
            if self._wheel_friction[j] != feel.friction:
                pybullet.changeDynamics(self.body, j, lateralFriction=feel.friction, physicsClientId=c)
                self._wheel_friction[j] = feel.friction
        v = np.array(lin)
        force = -drag * np.array([v[0], v[1], 0.0])
        pybullet.applyExternalForce(self.body, -1, force.tolist(), list(pos), pybullet.WORLD_FRAME, physicsClientId=c)
        pybullet.stepSimulation(physicsClientId=c)
        self.time_s += self.dt
        lin_new, ang_new = pybullet.getBaseVelocity(self.body, physicsClientId=c)
        lin_new = np.array(lin_new)
        self._imu_acc = (lin_new - self._prev_lin_vel) / self.dt
        self._prev_lin_vel = lin_new
        self._integrate_odometry()

    def _integrate_odometry(self) -> None:
        """Odometry as a robot's fused estimator (wheels, IMU, visual odometry) gives it: planar velocity
        with a per-run scale error and noise, heading from the gyro with noise. The estimator integrates
        the full 3-D attitude (roll and pitch are held by gravity), so its heading follows the chassis's
        and only the gyro noise random-walks. Integrating the chassis-frame z rate alone, as a flat-ground
        model does, turns heading by degrees on rocks that pitch the chassis 20 degrees. Velocity is
        measured in the level heading frame for the same reason. Wheel slip shows in the joint states,
        not here: raw wheel odometry slips by tens of percent on bush and sand."""
        lin, _ = pybullet.getBaseVelocity(self.body, physicsClientId=self.client)
        _, _, heading = self.true_pose()
        c, s = np.cos(heading), np.sin(heading)
        level_v = np.array([c * lin[0] + s * lin[1], -s * lin[0] + c * lin[1]])  # forward, left (m/s)
        vx, vy = level_v * (1.0 + self._odom_scale_error) + self.rng.normal(0.0, ODOM_SPEED_NOISE_MPS, 2)
        w = float(wrap_angle(heading - self._odom_heading)) / self.dt + self.rng.normal(0.0, GYRO_NOISE_RAD_S)
        self._odom_heading = heading
        x, y, yaw = self.odom_pose
        yaw_mid = yaw + 0.5 * w * self.dt
        c, s = np.cos(yaw_mid), np.sin(yaw_mid)
        self.odom_pose = np.array([x + (c * vx - s * vy) * self.dt, y + (s * vx + c * vy) * self.dt,
                                   float(wrap_angle(yaw + w * self.dt))])
        self.odom_twist = np.array([vx, vy, w])

    # -- state and sensors --------------------------------------------------------------------
    def world_from_chassis(self) -> np.ndarray:
        pos, orn = pybullet.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        return transform(np.array(pybullet.getMatrixFromQuaternion(orn)).reshape(3, 3), pos)

    def world_from_footprint(self) -> np.ndarray:
        """The 3-D pose of base_footprint (the chassis pose, lowered to the ground)."""
        return self.world_from_chassis() @ transform(np.eye(3), [0.0, 0.0, -CHASSIS_Z_M])

    def true_pose(self) -> tuple[float, float, float]:
        """Ground-truth planar pose (m, m, rad): for drivers and evaluation, never for recorded sensors."""
        t = self.world_from_chassis()
        return float(t[0, 3]), float(t[1, 3]), float(np.arctan2(t[1, 0], t[0, 0]))

    def imu(self) -> ImuReading:
        _, orn = pybullet.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        _, ang = pybullet.getBaseVelocity(self.body, physicsClientId=self.client)
        rot = np.array(pybullet.getMatrixFromQuaternion(orn)).reshape(3, 3)
        specific_force = self._imu_acc + np.array([0.0, 0.0, 9.81])
        return ImuReading(rot.T @ np.array(ang) + self.rng.normal(0.0, GYRO_NOISE_RAD_S, 3),
                          rot.T @ specific_force + self.rng.normal(0.0, ACCEL_NOISE_M_S2, 3), np.array(orn))

    def joint_states(self) -> JointReading:
        states = pybullet.getJointStates(self.body, list(range(4)), physicsClientId=self.client)
        return JointReading(np.array([s[0] for s in states]), np.array([s[1] for s in states]),
                            np.array([s[3] for s in states]))

    def render(self) -> np.ndarray:
        return self.scene.render(self.camera, self.world_from_footprint())

    def scan(self) -> np.ndarray:
        """A 2-D laser scan from the chassis top: ranges (m) of LASER_BEAMS beams from -pi, counter-clockwise;
        inf where nothing is within LASER_RANGE_M (pybullet ray casts against every body but the robot)."""
        t = self.world_from_footprint()
        origin = t[:3, :3] @ np.array([0.0, 0.0, LASER_HEIGHT_M]) + t[:3, 3]
        angles = laser_angles()
        dirs_base = np.column_stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)])
        dirs = dirs_base @ t[:3, :3].T
        dirs[:, 2] = 0.0  # the scan plane stays level with the ground, as a gimballed laser would
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        starts = origin + dirs * LASER_MIN_RANGE_M
        ends = origin + dirs * LASER_RANGE_M
        hits = pybullet.rayTestBatch(starts.tolist(), ends.tolist(), physicsClientId=self.client)
        ranges = np.full(len(angles), np.inf)
        for i, h in enumerate(hits):
            if h[0] >= 0 and h[0] != self.body:
                ranges[i] = LASER_MIN_RANGE_M + h[2] * (LASER_RANGE_M - LASER_MIN_RANGE_M)
        noisy = ranges + self.rng.normal(0.0, LASER_NOISE_M, len(ranges))
        return np.where(np.isfinite(ranges), noisy, np.inf)


def laser_angles() -> np.ndarray:
    """Beam angles (rad) in the base frame: LASER_BEAMS from -pi, counter-clockwise."""
    return -np.pi + np.arange(LASER_BEAMS) * (2 * np.pi / LASER_BEAMS)

