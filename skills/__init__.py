"""Skills: the algorithms (kinematics, control, perception, planning, operator decoders).

Plain numpy / pinocchio / open3d / ruckig / OpenCV code: no py_trees, no MuJoCo, no zenoh.
"""
