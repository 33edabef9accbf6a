"""Operator-signal decoders: skeleton gestures, the two-hand box-pose command and the EMG chain."""
