# System C: a position-controlled Franka Panda carrying an Allegro hand (16 position-servoed
# finger joints, torque-limited so closing fingers stop on contact), eye-to-hand RGB-D camera.
name: arm_hand
description: arm_hand
servo_rate_hz: 1000.0
physics_dt_s: 0.001
command_mode: position
drive:
  kind: position
  stiffness: 4000.0
  damping: 150.0
  stiffness_scale: [1.0, 1.0, 1.0, 1.0, 0.5, 0.3, 0.1]
  armature: 0.1
gravity_compensation: true
groups:
  arm:
    joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6,
             panda_joint7]
    frames: {gripper: hand_grasp, tip: hand_palm}
grippers:
  hand:
    kind: hand
    bodies: [allegro_palm_link, allegro_link_0.0, allegro_link_1.0, allegro_link_2.0,
             allegro_link_3.0, allegro_link_3.0_tip, allegro_link_4.0, allegro_link_5.0,
             allegro_link_6.0, allegro_link_7.0, allegro_link_7.0_tip, allegro_link_8.0,
             allegro_link_9.0, allegro_link_10.0, allegro_link_11.0, allegro_link_11.0_tip,
             allegro_link_12.0, allegro_link_13.0, allegro_link_14.0, allegro_link_15.0,
             allegro_link_15.0_tip]
    # index 0-3, middle 4-7, ring 8-11, thumb 12-15 [rad]
    joints: [allegro_joint_0.0, allegro_joint_1.0, allegro_joint_2.0, allegro_joint_3.0,
             allegro_joint_4.0, allegro_joint_5.0, allegro_joint_6.0, allegro_joint_7.0,
             allegro_joint_8.0, allegro_joint_9.0, allegro_joint_10.0, allegro_joint_11.0,
             allegro_joint_12.0, allegro_joint_13.0, allegro_joint_14.0, allegro_joint_15.0]
    open: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0]
    closed: [0.0, 1.4, 1.2, 1.0, 0.0, 1.4, 1.2, 1.0, 0.0, 1.4, 1.2, 1.0, 1.35, 0.8, 0.9, 1.0]
    stiffness: 2.0
    damping: 0.05
    max_torque_nm: 0.7
cameras:
  scene: {position_m: [1.10, 0.25, 0.85], look_at_m: [0.60, 0.0, 0.35],
          width_px: 640, height_px: 480, fovy_deg: 58.0}
