"""Importing the EMG modules does not load scipy.signal (about a CPU second of start-up that
systems without EMG would pay through the timeline sections) nor numba (the compiled moving
means); building a filter does."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]


def test_the_emg_modules_load_scipy_signal_only_when_a_filter_is_built() -> None:
    code = (
        "import sys\n"
        "import drivers.operator.timeline_sections\n"
        "from skills.operator.emg_envelope import EmgEnvelope\n"
        "assert 'scipy.signal' not in sys.modules, 'imported at module load'\n"
        "assert 'numba' not in sys.modules, 'numba imported at module load'\n"
        "EmgEnvelope(2)\n"
        "assert 'scipy.signal' in sys.modules\n"
        "assert 'skills.operator.emg_smoothing' in sys.modules\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
