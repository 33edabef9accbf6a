"""Operator leaves: wait for gestures and EMG commands, follow the hands, EMG correction."""
