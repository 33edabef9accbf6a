# System B: two torque-controlled Franka Panda arms with soft hemispherical tips, no F/T sensor.
# The drive emulates the Franka controller at 1 kHz: commanded torques are added to the gravity
# compensation; position / velocity commands are realised by libfranka's joint impedance gains
# (K = 600 600 600 600 250 150 50 N m/rad, D = 50 50 50 50 ~21 12.5 ~4 N m s/rad).
name: dual_panda
description: dual_panda
servo_rate_hz: 1000.0
physics_dt_s: 0.001
command_mode: torque
drive:
  kind: impedance
  stiffness: 600.0
  damping: 50.0
  stiffness_scale: [1.0, 1.0, 1.0, 1.0, 0.4167, 0.25, 0.0833,
                    1.0, 1.0, 1.0, 1.0, 0.4167, 0.25, 0.0833]
  armature: 0.0  # none: the momentum observer's pinocchio model has no rotor inertia either
gravity_compensation: true
groups:
  left:
    joints: [left_panda_joint1, left_panda_joint2, left_panda_joint3, left_panda_joint4,
             left_panda_joint5, left_panda_joint6, left_panda_joint7]
    frames: {tip: left_tip, gripper: left_tip}
  right:
    joints: [right_panda_joint1, right_panda_joint2, right_panda_joint3, right_panda_joint4,
             right_panda_joint5, right_panda_joint6, right_panda_joint7]
    frames: {tip: right_tip, gripper: right_tip}
  both:
    joints: [left_panda_joint1, left_panda_joint2, left_panda_joint3, left_panda_joint4,
             left_panda_joint5, left_panda_joint6, left_panda_joint7,
             right_panda_joint1, right_panda_joint2, right_panda_joint3, right_panda_joint4,
             right_panda_joint5, right_panda_joint6, right_panda_joint7]
    frames: {tip_left: left_tip, tip_right: right_tip}
cameras:
  scene: {position_m: [-0.45, 0.0, 1.15], look_at_m: [0.50, 0.0, 0.35],
          width_px: 640, height_px: 480, fovy_deg: 58.0}
