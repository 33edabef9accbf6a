# Scripted operator of trees/system_c/emg_grasp.yaml who converges on the depth by bisection:
# weak flexion (advance 5 cm), weak extension (back 2.5 cm: the step halves on the reversal),
# weak flexion (advance 1.25 cm), then strong flexion (grasp): offset +3.75 cm from the approach
# pose. Synthetic two-channel EMG from a piecewise-constant activation profile [fraction of MVC],
# decoded with the operator's calibration file; the first contraction comes after the approach.
emg:
  profile:
    - {t: 0.0, flexor: 0.0, extensor: 0.0}
    - {t: 10.0, flexor: 0.25, extensor: 0.0}   # weak flexion: +5 cm
    - {t: 11.5, flexor: 0.0, extensor: 0.0}
    - {t: 12.5, flexor: 0.0, extensor: 0.25}   # weak extension: -2.5 cm
    - {t: 14.0, flexor: 0.0, extensor: 0.0}
    - {t: 15.0, flexor: 0.25, extensor: 0.0}   # weak flexion: +1.25 cm
    - {t: 16.5, flexor: 0.0, extensor: 0.0}
    - {t: 17.5, flexor: 0.7, extensor: 0.0}    # strong flexion: grasp
    - {t: 19.0, flexor: 0.0, extensor: 0.0}
  calibration: operator_calibration.yaml
