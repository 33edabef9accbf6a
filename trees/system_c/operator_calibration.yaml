# EMG thresholds of the synthetic operator of system C (envelope units: mV), from the synthetic
# calibration session (drivers.operator.emg_synthetic.CALIBRATION_PROTOCOL: rest, weak flexion,
# strong flexion, weak extension, 3 s each) with its own seed (1001), so the decoded signals are
# never the calibration's. Regenerate with:
#   python -c "from pathlib import Path; from drivers.operator.emg_synthetic import calibrate_synthetic;
#   calibrate_synthetic(None, 1001, 'synthetic_operator_c').save(Path('trees/system_c/operator_calibration.yaml'))"
# (a real operator: python -m drivers.operator.calibrate session.h5 --segment ... -o FILE)
channels:
- flexor
- extensor
operator: synthetic_operator_c
rest_extensor: 0.012992841310037754
rest_flexor: 0.012924349420453061
strong_flexion: 0.3785580691874017
weak_extension: 0.1070595962583629
weak_flexion: 0.1074991016178744
