"""Command line: per-operator EMG thresholds from a calibration recording (CSV or OpenSignals).

    python -m drivers.operator.calibrate session.h5 --operator alice \\
        --segment rest=0:3 --segment weak_flexion=3:6 --segment strong_flexion=8:11 \\
        --segment weak_extension=13:16 -o alice.yaml

Segment times are seconds from the recording's first sample. The recording needs two channels
(flexor, extensor), at any rate; the thresholds file is what a timeline's ``emg: {calibration:}``
or ``EmgThresholds.load`` reads.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

from ambidex.errors import AmbidexError, DriverError
from drivers.operator.emg_file import read_emg_file
from skills.operator.emg_calibration import CALIBRATION_SEGMENTS, calibrate_thresholds
from skills.operator.emg_envelope import EmgEnvelope, EmgEnvelopeParams


def _segment(text: str) -> tuple[str, tuple[float, float]]:
    name, _, span = text.partition("=")
    start, _, end = span.partition(":")
    try:
        return name, (float(start), float(end))
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"segment '{text}' is not NAME=START:END") from e


def main(argv: list[str] | None = None) -> int:
    """Calibrate and write the thresholds; 0 on success, 2 on bad input."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("recording", type=Path, help=".csv or OpenSignals .h5 recording")
    p.add_argument("--operator", default="unknown", help="who was calibrated")
    p.add_argument(
        "--segment", type=_segment, action="append", default=[], help="NAME=START:END [s]"
    )
    p.add_argument("-o", "--output", type=Path, required=True, help="thresholds file (.yaml/.json)")
    args = p.parse_args(argv)
    segments = dict(args.segment)
    try:
        rec = read_emg_file(args.recording)
        if rec.samples.shape[1] < 2:
            raise DriverError(f"{args.recording}: needs two channels, has {rec.channels}")
        env = EmgEnvelope(2, replace(EmgEnvelopeParams(), rate_hz=rec.rate_hz))
        thresholds = calibrate_thresholds(
            env.process(rec.samples[:, :2]),
            rec.rate_hz,
            segments,
            args.operator,
            (rec.channels[0], rec.channels[1]),
        )
    except AmbidexError as e:
        print(f"error: {e} (segments needed: {', '.join(CALIBRATION_SEGMENTS)})", file=sys.stderr)
        return 2
    try:
        thresholds.save(args.output)
    except OSError as e:
        print(f"error: cannot write {args.output}: {e}", file=sys.stderr)
        return 2
    print(f"{args.output}: thresholds for '{args.operator}' from {args.recording}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
