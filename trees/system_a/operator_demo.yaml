# Scripted operator for box_task.yaml (system A): a skeleton timeline decoded into gestures and
# the box-pose command, as a Kinect-tracked operator would produce them (30 Hz, 2 mm jitter).
# Operator frame: origin between the feet, x forward, y left, z up (drivers/operator/body_poses.py).
# The box command is the midpoint of the hands mapped by `box_pose` below: the `hold_box`
# pose (hands at x 0.42 m, z 1.12 m) maps to the box's home pose (0.50, 0.0, 1.15) m.
#
# With seed 1 the task reaches teleoperation at about 19 s (localise, servo, align, squeeze to
# 10 N, home with the box); the operator stands in the hold pose from 16 s and then:
#   21-24 s  moves the box 5 cm forward and 12 cm to the left
#   25 s     hands together (pause); the box holds while the hands wander (27-29 s)
#   31 s     hands together again (resume)
#   33-37 s  lowers the box to just above the table (the workspace floor, z = 1.01 m, stops it)
#   38 s     hands far apart (release); the robot releases and homes the arms
skeleton:
  rate_hz: 30
  noise_m: 0.002
  keyframes:
    - {t: 0.0, pose: standing}
    - {t: 0.5, pose: standing}
    - {t: 0.7, pose: kick}                # start
    - {t: 1.0, pose: kick}
    - {t: 1.2, pose: standing}
    - {t: 14.0, pose: standing}
    - {t: 16.0, pose: hold_box}           # hands at (0.42, +-0.20, 1.12): box at home
    - {t: 21.0, pose: hold_box}
    - {t: 24.0, pose: hold_box, joints: {left_hand: [0.47, 0.32, 1.12], right_hand: [0.47, -0.08, 1.12]}}
    - {t: 25.0, pose: hold_box, joints: {left_hand: [0.47, 0.32, 1.12], right_hand: [0.47, -0.08, 1.12]}}
    - {t: 25.3, pose: hands_together, joints: {left_hand: [0.47, 0.15, 1.12], right_hand: [0.47, 0.09, 1.12]}}
    - {t: 26.3, pose: hands_together, joints: {left_hand: [0.47, 0.15, 1.12], right_hand: [0.47, 0.09, 1.12]}}
    - {t: 26.6, pose: hold_box, joints: {left_hand: [0.47, 0.32, 1.12], right_hand: [0.47, -0.08, 1.12]}}
    - {t: 27.0, pose: hold_box, joints: {left_hand: [0.47, 0.32, 1.12], right_hand: [0.47, -0.08, 1.12]}}
    - {t: 29.0, pose: hold_box, joints: {left_hand: [0.40, 0.10, 1.20], right_hand: [0.40, -0.30, 1.20]}}   # paused: no effect
    - {t: 30.5, pose: hold_box, joints: {left_hand: [0.47, 0.32, 1.12], right_hand: [0.47, -0.08, 1.12]}}
    - {t: 31.0, pose: hold_box, joints: {left_hand: [0.47, 0.32, 1.12], right_hand: [0.47, -0.08, 1.12]}}
    - {t: 31.3, pose: hands_together, joints: {left_hand: [0.47, 0.15, 1.12], right_hand: [0.47, 0.09, 1.12]}}
    - {t: 32.3, pose: hands_together, joints: {left_hand: [0.47, 0.15, 1.12], right_hand: [0.47, 0.09, 1.12]}}
    - {t: 32.6, pose: hold_box, joints: {left_hand: [0.47, 0.32, 1.12], right_hand: [0.47, -0.08, 1.12]}}
    - {t: 33.0, pose: hold_box, joints: {left_hand: [0.47, 0.32, 1.12], right_hand: [0.47, -0.08, 1.12]}}
    - {t: 37.0, pose: hold_box, joints: {left_hand: [0.47, 0.32, 0.96], right_hand: [0.47, -0.08, 0.96]}}
    - {t: 38.0, pose: hold_box, joints: {left_hand: [0.47, 0.32, 0.96], right_hand: [0.47, -0.08, 0.96]}}
    - {t: 38.3, pose: hands_apart, joints: {left_hand: [0.47, 0.74, 0.96], right_hand: [0.47, -0.50, 0.96]}}   # release
    - {t: 40.0, pose: hands_apart, joints: {left_hand: [0.47, 0.74, 0.96], right_hand: [0.47, -0.50, 0.96]}}
    - {t: 41.0, pose: standing}
  box_pose:
    offset_m: [0.08, 0.0, 0.03]           # hold_box midpoint (0.42, 0, 1.12) -> (0.50, 0, 1.15)
    workspace_min_m: [0.35, -0.25, 1.01]  # floor: 5 mm above the tallest box resting on the table
    workspace_max_m: [0.70, 0.25, 1.35]
    max_speed_m_s: 0.25
