"""EMG thresholds from a short calibration recording, and their per-operator file (YAML or JSON).

The operator rests, then makes weak flexions, strong flexions and weak extensions. The level of
each segment is the median of its envelope; thresholds sit a chosen fraction of the way from one
level to the next (half-way by default), on the channel that carries the class: weak and strong
flexion on the flexor, weak extension on the extensor.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import yaml

from ambidex.errors import SkillError

CALIBRATION_SEGMENTS: tuple[str, ...] = ("rest", "weak_flexion", "strong_flexion", "weak_extension")
"""The segments a calibration recording must contain."""


@dataclass(frozen=True)
class EmgThresholds:
    """Per-operator EMG thresholds, in the envelope's unit (that of the raw EMG, e.g. mV).

    Attributes:
        operator: who was calibrated.
        channels: channel names, flexor first then extensor.
        rest_flexor: flexor envelope at rest.
        rest_extensor: extensor envelope at rest.
        weak_flexion: flexor level above which a window is (at least) weak flexion.
        strong_flexion: flexor level above which a window is strong flexion.
        weak_extension: extensor level above which a window is weak extension.
    """

    operator: str
    channels: tuple[str, str]
    rest_flexor: float
    rest_extensor: float
    weak_flexion: float
    strong_flexion: float
    weak_extension: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "channels", tuple(self.channels))
        if len(self.channels) != 2:
            raise SkillError(
                f"thresholds need two channels (flexor, extensor), got {self.channels}"
            )
        if not self.rest_flexor < self.weak_flexion < self.strong_flexion:
            raise SkillError(
                "flexor levels must rise rest < weak < strong, got "
                f"{self.rest_flexor}, {self.weak_flexion}, {self.strong_flexion}"
            )
        if not self.rest_extensor < self.weak_extension:
            raise SkillError(
                f"extensor levels must rise rest < weak, got "
                f"{self.rest_extensor}, {self.weak_extension}"
            )

    def save(self, path: Path) -> None:
        """Write the thresholds to ``path`` (``.json``, else YAML)."""
        data = asdict(self)
        data["channels"] = list(self.channels)
        text = json.dumps(data, indent=2) if path.suffix == ".json" else yaml.safe_dump(data)
        path.write_text(text)

    @classmethod
    def load(cls, path: Path) -> EmgThresholds:
        """Read thresholds written by ``save``; raises SkillError naming the file on bad data."""
        try:
            text = path.read_text()
        except OSError as e:
            raise SkillError(f"cannot read EMG calibration {path}: {e}") from e
        try:
            data = json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
        except (json.JSONDecodeError, yaml.YAMLError) as e:
            raise SkillError(
                f"{path}: not valid {'JSON' if path.suffix == '.json' else 'YAML'}: {e}"
            ) from e
        return cls.from_mapping(data, str(path))

    @classmethod
    def from_mapping(cls, data: object, where: str = "thresholds") -> EmgThresholds:
        """Build from a mapping (a loaded file or an inline timeline entry)."""
        if not isinstance(data, Mapping):
            raise SkillError(
                f"{where}: EMG thresholds must be a mapping, got {type(data).__name__}"
            )
        fields = (
            "rest_flexor",
            "rest_extensor",
            "weak_flexion",
            "strong_flexion",
            "weak_extension",
        )
        missing = [f for f in fields if f not in data]
        if missing:
            raise SkillError(f"{where}: EMG thresholds miss {', '.join(missing)}")
        unknown = sorted(set(data) - {*fields, "operator", "channels"})
        if unknown:
            raise SkillError(
                f"{where}: unknown EMG threshold keys {unknown}; known: {sorted(fields)}"
            )
        try:
            values = {f: float(data[f]) for f in fields}
        except (TypeError, ValueError) as e:
            raise SkillError(f"{where}: EMG thresholds must be numbers: {e}") from e
        channels = tuple(data.get("channels", ("flexor", "extensor")))
        return cls(str(data.get("operator", "unknown")), channels, **values)  # type: ignore[arg-type]


@dataclass(frozen=True)
class CalibrationParams:
    """Where the thresholds sit between the calibrated levels.

    Attributes:
        weak_fraction: weak thresholds at rest + f * (weak - rest). 0.5: half-way, equal
            margins against noise at rest and against a weaker-than-calibrated contraction.
        strong_fraction: strong threshold at weak + f * (strong - weak). 0.5: half-way.
        settle_s: the start of each segment skipped while the contraction builds up [s]. 0.25 s.
    """

    weak_fraction: float = 0.5
    strong_fraction: float = 0.5
    settle_s: float = 0.25

    def __post_init__(self) -> None:
        for name in ("weak_fraction", "strong_fraction"):
            if not 0.0 < getattr(self, name) < 1.0:
                raise SkillError(f"{name} must be in (0, 1), got {getattr(self, name)}")
        if self.settle_s < 0:
            raise SkillError(f"settle_s must be >= 0, got {self.settle_s}")


def calibrate_thresholds(
    envelope: np.ndarray,
    rate_hz: float,
    segments: Mapping[str, tuple[float, float]],
    operator: str = "unknown",
    channels: tuple[str, str] = ("flexor", "extensor"),
    params: CalibrationParams | None = None,
) -> EmgThresholds:
    """Thresholds from the envelope of a calibration recording.

    Args:
        envelope: envelope of the whole recording, shape (n, 2), flexor then extensor.
        rate_hz: sampling rate [Hz].
        segments: segment name (``CALIBRATION_SEGMENTS``) -> (start, end) [s] from the
            recording's first sample.
        operator: name stored with the thresholds.
        channels: channel names stored with the thresholds.
        params: where thresholds sit between the levels.

    Raises:
        SkillError: a missing or empty segment, or contractions no stronger than rest.
    """
    p = params or CalibrationParams()
    env = np.asarray(envelope, dtype=float)
    if env.ndim != 2 or env.shape[1] != 2:
        raise SkillError(f"calibration envelope must have shape (n, 2), got {env.shape}")
    missing = [s for s in CALIBRATION_SEGMENTS if s not in segments]
    if missing:
        raise SkillError(f"calibration recording lacks segments {missing}")
    levels: dict[str, np.ndarray] = {}
    for name in CALIBRATION_SEGMENTS:
        t0, t1 = segments[name]
        i0 = max(0, round((t0 + p.settle_s) * rate_hz))
        i1 = min(env.shape[0], round(t1 * rate_hz))
        if i1 - i0 < 2:
            raise SkillError(f"calibration segment '{name}' ({t0}-{t1} s) holds too few samples")
        levels[name] = np.median(env[i0:i1], axis=0)
    rest, weak_f, strong_f, weak_e = (levels[s] for s in CALIBRATION_SEGMENTS)
    if not rest[0] < weak_f[0] < strong_f[0]:
        raise SkillError(
            "flexor calibration levels do not rise rest < weak < strong: "
            f"{rest[0]:.4g}, {weak_f[0]:.4g}, {strong_f[0]:.4g}"
        )
    if not rest[1] < weak_e[1]:
        raise SkillError(
            f"extensor calibration level {weak_e[1]:.4g} is not above rest {rest[1]:.4g}"
        )
    return EmgThresholds(
        operator=operator,
        channels=channels,
        rest_flexor=float(rest[0]),
        rest_extensor=float(rest[1]),
        weak_flexion=float(rest[0] + p.weak_fraction * (weak_f[0] - rest[0])),
        strong_flexion=float(weak_f[0] + p.strong_fraction * (strong_f[0] - weak_f[0])),
        weak_extension=float(rest[1] + p.weak_fraction * (weak_e[1] - rest[1])),
    )
