# System C: vision + EMG grasping. A position-controlled Panda with an Allegro hand, an
# eye-to-hand RGB-D camera, a can (23 x 8 cm) and two boxes on a table. The tree segments the
# scene and ranks antipodal grasp points, turns the best pair into a wrap-grasp hand pose on the
# arm's side, and plans a reach that keeps the hand and wrist 2 cm from the other objects' points
# (clear_approach: the approach turned about the can's axis, up to 40 deg, and raised up it, up
# to 4 cm; via poses up, across above everything and down when the straight reach is not clear);
# moves to the pre-grasp 10 cm back, approaches to 5 cm, and lets the operator correct the depth
# along the hand's approach axis with wrist EMG (weak flexion / extension move 5 cm, halved at
# each reversal; the arm follows the corrected target). Strong flexion grasps: final approach
# (1 cm further, stopping at the first touch), close the hand, lift 10 cm and hold, guarded by the
# hand's contact force; losing the contact (or failing to close on the can) opens the hand and
# retracts 10 cm up. Without a grasp command the correction times out and the task fails with the
# hand open and the arm held. Beside the lift: the grasp-success metric (the hand rose >= 8 cm
# from where it closed, holding something, and stayed there 2 s: measurements only; the tests
# check the can's own lift in the simulator). Beside the task: the EMG command counts.
# emg_grasp_straight_reach.yaml is the same task with the straight reach (no planning), for
# comparison: on its way its hand and wrist pushed a box with more than 5 N on 12 of 19 seeds.
# Run it with
#   ambidex run trees/system_c/emg_grasp.yaml --events trees/system_c/operator_emg.yaml
# or with the closed-loop operator model (a simulated person, README "Experiments")
#   ambidex run trees/system_c/emg_grasp.yaml --events trees/system_c/operator_emg_closed_loop.yaml
name: emg_grasp
description: "System C: ranked grasp points, pre-grasp, approach, EMG depth correction, grasp, lift"
scene: arm_hand
parameters:
  min_object_extent_m: {default: 0.17, description: "shortest object (along its main axis) to grasp [m]"}
  pregrasp_m: {default: 0.10, description: "pre-grasp distance back along the approach [m] (paper)"}
  approach_m: {default: 0.05, description: "where the approach stops, short of the grasp [m]"}
  emg_timeout_s: {default: 20.0, description: "fail (arm held, hand open) without a grasp command [s]"}
  final_approach_m: {default: 0.01, description: "advance after the grasp command, before closing [m]"}
  lift_m: {default: 0.10, description: "lift height [m]"}
  hold_s: {default: 2.5, description: "how long the lifted object is held [s]"}
  min_contact_n: {default: 1.0, description: "hand contact below this during lift and hold is a slip [N]"}
record: [/hand/offset_m]
root:
  parallel:
    name: system_c
    policy: success_on_selected
    selected: [task]
    children:
      - emg_monitor: {name: emg_commands}
      - sequence:
          name: task
          memory: true
          children:
            - open_hand: {name: open_at_start}
            - rank_grasp_points:  # the can (23 cm seen as ~22 cm) and not the boxes (12 cm at most)
                name: rank
                pregrasp_m: $pregrasp_m
                min_extent_m: $min_object_extent_m
                obstacles_key: /grasp/obstacles
            - hand_grasp_pose:
                name: hand_poses
                approach: robot
                pregrasp_m: $pregrasp_m
                approach_m: $approach_m
                hand_grasp_key: /hand/nominal/grasp_pose
                hand_approach_key: /hand/nominal/approach_pose
                hand_pregrasp_key: /hand/nominal/pregrasp_pose
            # the reach around the boxes: the smallest turn of the approach about the can's axis
            # whose path (up, across above everything, down to the pre-grasp, in to the grasp)
            # keeps the hand and wrist 2 cm from every point of the other objects, and which the
            # arm's controller gets through (a kinematic roll-out: at -35..-40 deg the Panda
            # ended at a singularity, 7-24 mm short); when no level approach is clear, the
            # approach tilted down 15-45 deg over a box in front of the can (seeds 33, 35, 71, 81)
            - clear_approach:
                name: reach_plan
                arm: arm
                planner: {max_pitch_rad: 0.79}
            - move_to_pose:
                {name: rise, arm: arm, target_key: /hand/rise_pose, timeout_s: 5.0}
            - move_to_pose:
                {name: above_pregrasp, arm: arm, target_key: /hand/above_pose, timeout_s: 10.0}
            - move_to_pose:
                {name: to_pregrasp, arm: arm, target_key: /hand/pregrasp_pose, timeout_s: 5.0}
            - move_to_pose:
                name: approach
                arm: arm
                target_key: /hand/approach_pose
                smoothing: {max_speed_m_s: 0.05}
                timeout_s: 5.0
            - parallel:
                name: emg_correction
                policy: success_on_selected
                selected: [correct]
                children:
                  - emg_adjust:
                      name: correct
                      start_pose_key: /hand/approach_pose
                      target_key: /hand/target_pose
                      offset_key: /hand/offset_m
                      timeout_s: $emg_timeout_s
                  - track_pose: {name: follow_target, arm: arm, target_key: /hand/target_pose}
            - selector:
                name: grasp_or_recover
                memory: true
                children:
                  - sequence:
                      name: grasp_and_lift
                      memory: true
                      children:
                        - offset_pose:
                            name: final_target
                            source_key: /hand/target_pose
                            target_key: /hand/final_pose
                            distance_m: $final_approach_m
                        - parallel:
                            name: final_approach
                            policy: success_on_one
                            children:
                              - move_to_pose:
                                  name: advance
                                  arm: arm
                                  target_key: /hand/final_pose
                                  smoothing: {max_speed_m_s: 0.05}
                                  # half the 1 cm advance is enough to close: the palm against
                                  # the can stopped seeds 40 and 89 3.9 / 4.3 mm short, untouched
                                  position_tolerance_m: 0.005
                                  timeout_s: 5.0
                              - wait_for_contact: {name: touch, gripper: hand}
                        - close_hand: {name: grasp, gripper: hand}
                        - parallel:
                            name: guarded_lift
                            policy: success_on_selected
                            selected: [lift_and_hold]
                            children:
                              - hand_contact_guard:
                                  {name: slip_guard, gripper: hand, min_force_n: $min_contact_n}
                              # the hand's rise from where it closed, while it holds
                              - lift_monitor: {name: grasp_metrics, min_lift_m: 0.08, hold_s: 2.0}
                              - sequence:
                                  name: lift_and_hold
                                  memory: true
                                  children:
                                    - move_to_pose:
                                        name: lift
                                        arm: arm
                                        target_xyz_m: [0.0, 0.0, $lift_m]
                                        relative: true
                                        smoothing: {max_speed_m_s: 0.05}
                                        timeout_s: 8.0
                                    - wait: {name: hold, duration_s: $hold_s}
                  - sequence:
                      name: recover
                      memory: true
                      children:
                        - open_hand: {name: release}
                        - move_to_pose:
                            name: retract
                            arm: arm
                            target_xyz_m: [0.0, 0.0, 0.10]
                            relative: true
                            timeout_s: 6.0
                        - failure: {name: grasp_lost}
