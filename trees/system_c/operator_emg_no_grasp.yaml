# Scripted operator of trees/system_c/emg_grasp.yaml who never gives the grasp command: one weak
# flexion after the approach (the hand advances 5 cm), then rest. The correction times out
# (``emg_timeout_s``) and the task fails with the hand open and the arm held where the
# correction left it.
emg:
  profile:
    - {t: 0.0, flexor: 0.0, extensor: 0.0}
    - {t: 10.0, flexor: 0.25, extensor: 0.0}   # weak flexion: +5 cm
    - {t: 11.5, flexor: 0.0, extensor: 0.0}
  calibration: operator_calibration.yaml
