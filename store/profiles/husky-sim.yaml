# The simulated Husky (sim/robot.py). Copy this file to describe your own robot: change the topics,
# the camera's size, intrinsics and mount, and the IPT channels your robot publishes.
name: husky-sim
description: simulated Clearpath Husky A200 with a forward camera, IMU at 200 Hz and wheel joint states at 50 Hz
topics:
  image: /camera/image/compressed      # sensor_msgs/CompressedImage or sensor_msgs/Image
  camera_info: /camera/camera_info     # sensor_msgs/CameraInfo; used when camera.K is not given
  imu: /imu                            # sensor_msgs/Imu
  odometry: /odom                      # nav_msgs/Odometry, pose of base_footprint
  joint_states: /joint_states          # sensor_msgs/JointState
  terrain: /sim/terrain                # std_msgs/String, evaluation tags only (simulator)
camera:
  width: 640
  height: 480
  K: [[380.0, 0.0, 319.5], [0.0, 380.0, 239.5], [0.0, 0.0, 1.0]]   # pixels, OpenCV convention
  xyz_m: [0.40, 0.0, 0.70]             # camera body frame (x forward) in base_footprint
  rpy_deg: [0.0, 30.0, 0.0]            # pitch down is positive
footprint_m: [0.99, 0.67]
patch:
  patch_size_m: 0.5                    # side of the ground square under the robot
  patch_px: 64
  max_views: 20
  max_distance_m: 2.0                  # views from poses at most this far from the sample
  min_move_m: 0.1                      # consecutive views at least this far apart
  min_visible: 0.5                     # fraction of the patch inside the image
  min_views: 2
  max_lookback_s: 10.0                 # views only from the recent approach, not from before a turn
  sample_spacing_m: 0.1                # distance driven between samples
ipt:
  window_s: 2.0                        # the 2 s before each sample
  channels:
    - {name: imu.wx, source: imu, field: angular_velocity.x, rate_hz: 200}
    - {name: imu.wy, source: imu, field: angular_velocity.y, rate_hz: 200}
    - {name: imu.az, source: imu, field: linear_acceleration.z, rate_hz: 200}
    - {name: front_left_wheel.velocity, source: joint_states, joint: front_left_wheel, field: velocity, rate_hz: 50}
    - {name: front_right_wheel.velocity, source: joint_states, joint: front_right_wheel, field: velocity, rate_hz: 50}
    - {name: front_left_wheel.effort, source: joint_states, joint: front_left_wheel, field: effort, rate_hz: 50}
    - {name: front_right_wheel.effort, source: joint_states, joint: front_right_wheel, field: effort, rate_hz: 50}
