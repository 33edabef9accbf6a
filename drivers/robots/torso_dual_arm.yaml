# System A: SDA10-like 15-DoF dual-arm torso (approximation, see drivers/descriptions/torso_dual_arm.py).
# The controller emulation is an industrial robot's: joint position corrections every 2 ms pass a
# trajectory generator with dead time (0.10-0.15 s on the real robot) and a first-order lag, then a
# stiff joint position servo with gravity compensation.
name: torso_dual_arm
description: torso_dual_arm
servo_rate_hz: 500.0
physics_dt_s: 0.001
command_mode: position
drive:
  kind: industrial
  dead_time_s: 0.12
  lag_time_constant_s: 0.03
  stiffness: 20000.0
  damping: 300.0
  armature: 0.1
  # torso, then S L E U R B T for the left and the right arm
  stiffness_scale: [2.0, 1.0, 1.0, 0.6, 0.6, 0.25, 0.25, 0.1, 1.0, 1.0, 0.6, 0.6, 0.25, 0.25, 0.1]
gravity_compensation: true
groups:
  torso:
    joints: [torso_joint_b1]
  left:
    joints: [arm_left_joint_1_s, arm_left_joint_2_l, arm_left_joint_3_e, arm_left_joint_4_u,
             arm_left_joint_5_r, arm_left_joint_6_b, arm_left_joint_7_t]
    frames: {gripper: left_gripper, camera: left_wrist_camera, ft: left_ft}
  right:
    joints: [arm_right_joint_1_s, arm_right_joint_2_l, arm_right_joint_3_e, arm_right_joint_4_u,
             arm_right_joint_5_r, arm_right_joint_6_b, arm_right_joint_7_t]
    frames: {gripper: right_gripper, camera: right_wrist_camera, ft: right_ft}
  both:
    joints: [torso_joint_b1,
             arm_left_joint_1_s, arm_left_joint_2_l, arm_left_joint_3_e, arm_left_joint_4_u,
             arm_left_joint_5_r, arm_left_joint_6_b, arm_left_joint_7_t,
             arm_right_joint_1_s, arm_right_joint_2_l, arm_right_joint_3_e, arm_right_joint_4_u,
             arm_right_joint_5_r, arm_right_joint_6_b, arm_right_joint_7_t]
    frames: {gripper_left: left_gripper, gripper_right: right_gripper,
             camera_left: left_wrist_camera, camera_right: right_wrist_camera,
             ft_left: left_ft, ft_right: right_ft}
ft_sensors:
  left_ft: {frame: left_ft}
  right_ft: {frame: right_ft}
grippers:
  left: {kind: rigid, bodies: [arm_left_palm]}
  right: {kind: rigid, bodies: [arm_right_palm]}
cameras:
  left_wrist: {frame: left_wrist_camera, width_px: 640, height_px: 480, fovy_deg: 55.0}
  right_wrist: {frame: right_wrist_camera, width_px: 640, height_px: 480, fovy_deg: 55.0}
