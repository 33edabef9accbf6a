# Move one arm of the dual-Panda scene (dual_panda) to poses: the left tip 10 cm up (a relative
# target), 10 cm along world -y, then both arms home. Arm names are the scene's
# joint groups ('left', 'right', 'both'); frame_role names a frame of the arm ('tip' or
# 'gripper' here). Neither is known to `ambidex validate`: the run's setup checks them. Run it with
#   ambidex run trees/examples/panda_move_to_pose.yaml --seed 1
name: panda_move_to_pose
scene: dual_panda
root:
  sequence:
    name: panda_move_to_pose
    children:
      - move_to_pose: {name: up, arm: left, relative: true, target_xyz_m: [0.0, 0.0, 0.1]}
      - move_to_pose: {name: sideways, arm: left, relative: true, target_xyz_m: [0.0, -0.1, 0.0]}
      - home: {name: go_home, arm: both}
