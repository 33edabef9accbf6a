"""Recorded EMG: CSV files and OpenSignals HDF5 (PLUX amplifiers), and their playback source.

CSV: optional comment lines (``# rate_hz: 1500``), a header row of channel names, optionally
with a first column ``t`` [s] (the rate is then taken from it), one sample per row, values in mV.

OpenSignals HDF5: one group per device (named by its MAC address) with attributes
``sampling rate`` and ``resolution``, and datasets ``raw/channel_<n>`` of unsigned ADC codes;
EMG channels (attribute ``sensor`` = ``EMG``) are converted to mV with PLUX's EMG transfer
function ``(ADC / 2**resolution - 1/2) * VCC / G * 1000`` (VCC 3 V, gain 1000).
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ambidex.errors import DriverError
from drivers.interfaces import EmgChunk

PLUX_VCC_V = 3.0
"""Supply voltage of PLUX (biosignalsplux / BITalino) EMG sensors [V], from their datasheet."""
PLUX_EMG_GAIN = 1000.0
"""Gain of the PLUX EMG sensor, from its datasheet."""


@dataclass(frozen=True)
class EmgRecording:
    """A whole EMG recording.

    Attributes:
        rate_hz: sampling rate [Hz].
        samples: shape (n, channels) [mV].
        channels: channel names.
    """

    rate_hz: float
    samples: np.ndarray
    channels: tuple[str, ...]

    @property
    def duration_s(self) -> float:
        """Length of the recording [s]."""
        return self.samples.shape[0] / self.rate_hz


def _rate_of(text: str, path: Path) -> float:
    try:
        return float(text)
    except ValueError as e:
        raise DriverError(
            f"{path}: '# rate_hz:' must be a number [Hz], got '{text.strip()}'"
        ) from e


def read_emg_csv(path: Path, rate_hz: float | None = None) -> EmgRecording:
    """Read a CSV EMG file (format in the module docstring)."""
    try:
        lines = path.read_text().splitlines()
    except OSError as e:
        raise DriverError(f"cannot read EMG file {path}: {e}") from e
    rate = rate_hz
    body = []
    for line in lines:
        if line.startswith("#"):
            key, _, value = line[1:].partition(":")
            if key.strip() == "rate_hz" and rate is None:
                rate = _rate_of(value, path)
        elif line.strip():
            body.append(line)
    rows = list(csv.reader(body))
    if len(rows) < 2:
        raise DriverError(f"{path}: needs a header row and at least one sample")
    header = [h.strip() for h in rows[0]]
    try:
        data = np.array([[float(c) for c in r] for r in rows[1:]], dtype=float)
    except ValueError as e:
        raise DriverError(f"{path}: bad number: {e}") from e
    if data.shape[1] != len(header):
        raise DriverError(f"{path}: {len(header)} columns in the header, {data.shape[1]} in rows")
    if header[0] == "t":
        if rate is None and data.shape[0] > 1:
            rate = 1.0 / float(np.median(np.diff(data[:, 0])))
        data, header = data[:, 1:], header[1:]
    if rate is None or rate <= 0:
        raise DriverError(f"{path}: no sampling rate (add '# rate_hz: ...' or a 't' column)")
    return EmgRecording(float(rate), data, tuple(header))


def write_emg_csv(path: Path, recording: EmgRecording) -> None:
    """Write a recording as CSV with a ``# rate_hz`` line (the format ``read_emg_csv`` reads)."""
    lines = [f"# rate_hz: {recording.rate_hz!r}", ",".join(recording.channels)]
    lines += [",".join(repr(float(v)) for v in row) for row in recording.samples]
    path.write_text("\n".join(lines) + "\n")


def read_opensignals_h5(path: Path, sensor: str | None = "EMG") -> EmgRecording:
    """Read the channels of an OpenSignals HDF5 file, converted to mV.

    Args:
        path: the ``.h5`` file.
        sensor: keep only channels whose ``sensor`` attribute is this (None: every channel,
            left in ADC codes unless it is an EMG channel).
    """
    import h5py

    try:
        h5 = h5py.File(path, "r")
    except OSError as e:
        raise DriverError(f"cannot open OpenSignals file {path}: {e}") from e
    with h5:
        devices = [k for k in h5 if isinstance(h5[k], h5py.Group) and "raw" in h5[k]]
        if not devices:
            raise DriverError(f"{path}: no OpenSignals device group with 'raw' data")
        dev = h5[devices[0]]
        if "sampling rate" not in dev.attrs:
            raise DriverError(f"{path}: device '{devices[0]}' has no 'sampling rate' attribute")
        rate = float(np.asarray(dev.attrs["sampling rate"]).reshape(-1)[0])
        resolution = np.asarray(dev.attrs.get("resolution", [16])).reshape(-1)
        columns: list[np.ndarray] = []
        names: list[str] = []
        for k, name in enumerate(sorted(n for n in dev["raw"] if n.startswith("channel_"))):
            ds = dev["raw"][name]
            kind = str(ds.attrs.get("sensor", ""))
            if sensor is not None and kind != sensor:
                continue
            bits = int(resolution[min(k, resolution.size - 1)])
            x = np.asarray(ds[:], dtype=float).reshape(-1)
            if kind == "EMG":
                x = (x / 2**bits - 0.5) * PLUX_VCC_V / PLUX_EMG_GAIN * 1000.0
            columns.append(x)
            names.append(str(ds.attrs.get("label", name)))
    if not columns:
        raise DriverError(f"{path}: no channel with sensor '{sensor}'")
    return EmgRecording(rate, np.column_stack(columns), tuple(names))


def read_emg_file(path: Path) -> EmgRecording:
    """Read a ``.csv`` or OpenSignals ``.h5`` EMG file."""
    if path.suffix == ".csv":
        return read_emg_csv(path)
    if path.suffix in (".h5", ".hdf5"):
        return read_opensignals_h5(path)
    raise DriverError(f"{path}: unknown EMG file type '{path.suffix}'; use .csv or .h5")


@dataclass
class RecordedEmgSource:
    """An ``EmgSource`` replaying a recording on the run's clock.

    Attributes:
        recording: what to play.
        start_s: run time of the first sample [s].
        channels: names to report instead of the recording's (e.g. ("flexor", "extensor")).
    """

    recording: EmgRecording
    start_s: float = 0.0
    channels: Sequence[str] | None = None
    _next: int = field(default=0, init=False)

    def read(self, now_s: float) -> list[EmgChunk]:
        """One chunk with every sample due up to ``now_s`` not yet read."""
        rec = self.recording
        end = min(rec.samples.shape[0], int(np.floor((now_s - self.start_s) * rec.rate_hz)) + 1)
        if end <= self._next:
            return []
        first = self._next
        self._next = end
        names = tuple(self.channels) if self.channels is not None else rec.channels
        return [
            EmgChunk(self.start_s + first / rec.rate_hz, rec.rate_hz, rec.samples[first:end], names)
        ]
