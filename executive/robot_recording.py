"""Robot-state recording: ``robot.json`` (what the robot is) and ``robot.jsonl`` (where it is).

Written into the run directory whenever a run with a world records (``ambidex run``), at
``rate_hz`` (default 50 Hz, ``--robot-rate``) decimated from the ticks: a tick samples when the
run time reached the next due time, so with the default 100 Hz tick rate every second tick
samples. Files::

    robot.urdf   the robot's URDF text (what the links' poses refer to)
    robot.json   header: {"version": 1, "rate_hz": 50, "arms": {arm: {"joints": [...],
                 "urdf": "robot.urdf", "base_pose": [x,y,z,qw,qx,qy,qz]}}, "links": [keys],
                 "link_parents": {key: parent key | null}, "objects": {name: {"shape", "size"}},
                 "mjcf": null, "mujoco": {"qpos_names": [...]} | null}
    robot.jsonl  one line per sample: {"t": s, "q": {arm: [rad ...]}, "links": {key: pose},
                 "objects": {name: pose}, "qpos": [...] (MuJoCo worlds only)}

Poses are ``[x, y, z, qw, qx, qy, qz]`` in the world frame [m], rounded to 1e-5 (10 um, 1e-5
of a unit quaternion). Lines are buffered and flushed with the run's other line files
(``Recorder.end_tick``: at least every ``FLUSH_PERIOD_S`` of wall time) and when it closes.

The true object poses are also signals ``truth/<object>/x|y|z`` [m] (world frame) in
signals.jsonl, for metrics and plots (issue 13): sampled with the robot, written when the object
moved by ``TRUTH_DEADBAND_M`` since its last written sample and at least every
``TRUTH_HEARTBEAT_S`` while at rest. Ground truth is for metrics and viewers only; leaves never
see it (docs/architecture.md, "Ground truth").

Listeners (the Foxglove channels, the camera images of ``--mcap``/``--foxglove``) get every
sample on the tick thread and are closed before the world is.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, Protocol

import numpy as np

from ambidex.errors import ExecutiveError
from drivers.interfaces import World
from executive.metrics import RunMetrics
from executive.recorder import LINE_BUFFER_BYTES, dumps

if TYPE_CHECKING:  # robot_state imports pinocchio: only a run with a world needs it
    from executive.robot_state import RobotSample
    from executive.rounded_json import RoundedJson

ROBOT_VERSION = 1
"""Format version of robot.json / robot.jsonl."""

ROBOT_FILES = ("robot.json", "robot.jsonl", "robot.urdf")
"""The files a robot recording writes into the run directory."""

DEFAULT_RATE_HZ = 50.0
"""Default sampling rate of robot.jsonl [Hz] (the viewers draw at >= 30 Hz)."""

MIN_RATE_HZ = 1.0
MAX_RATE_HZ = 1000.0
"""Accepted ``--robot-rate`` range [Hz]; above the tick rate every tick samples."""

TRUTH_DEADBAND_M = 1e-4
"""Smallest object displacement that writes new ``truth/...`` signals [m]."""

TRUTH_HEARTBEAT_S = 0.1
"""Longest gap between two ``truth/...`` samples of an object at rest [s] (>= 10 Hz)."""

DECIMALS = 5
"""Decimals kept in robot.jsonl (positions 10 um, quaternions 1e-5, joints 1e-5 rad)."""


class RobotListener(Protocol):
    """Gets every robot sample (on the tick thread; must not block for long)."""

    def robot(self, recording: RobotRecording, sample: RobotSample) -> None:
        """One sample (``recording.header`` says what the robot is)."""

    def robot_done(self) -> None:
        """The robot recording ends; release what needs the world (it closes next)."""


class RobotRecording:
    """Samples a world's robot at ``rate_hz`` and writes robot.json / robot.jsonl.

    Args:
        world: the run's world.
        run_dir: the run directory (exists).
        rate_hz: sampling rate [Hz].
        metrics: where the ``truth/...`` signals go (the run's metrics), or None.
        urdf_text: the robot's URDF, written to robot.urdf (None: no file, ``"urdf": null``).

    Raises:
        ExecutiveError: ``rate_hz`` outside ``MIN_RATE_HZ .. MAX_RATE_HZ``.
    """

    def __init__(
        self,
        world: World,
        run_dir: Path,
        rate_hz: float = DEFAULT_RATE_HZ,
        metrics: RunMetrics | None = None,
        urdf_text: str | None = None,
    ) -> None:
        if not (MIN_RATE_HZ <= rate_hz <= MAX_RATE_HZ):  # also false for nan
            raise ExecutiveError(
                f"robot recording rate {rate_hz:g} Hz is outside {MIN_RATE_HZ:g} .. "
                f"{MAX_RATE_HZ:g} Hz (--robot-rate)"
            )
        self.run_dir = Path(run_dir)
        self.rate_hz = rate_hz
        from executive.robot_state import RobotSampler

        self.sampler = RobotSampler(world)
        self.metrics = metrics
        self.urdf_text = urdf_text
        self.listeners: list[RobotListener] = []
        """Told of every sample, closed before the world (``close``)."""
        self.header: dict[str, Any] = {}
        """The content of robot.json (after ``start``)."""
        self.samples = 0
        """Samples written so far."""
        from executive.rounded_json import RoundedJson  # numba: only runs that record a robot

        self._encoder = RoundedJson({})
        self._encoder.encode(np.zeros(0))  # loads (or compiles) the writer now, not in a tick
        self._shape: tuple[Any, ...] | None = None
        """The record shape ``_encoder`` writes (arms' lengths, links, objects, qpos)."""
        self._step_s = 1.0 / rate_hz
        self._next_s = 0.0
        self._stream: IO[str] | None = None
        n = len(self.sampler.objects)
        nan = math.nan
        self._truth_last: list[tuple[float, float, float]] = [(nan, nan, nan)] * n
        """Each object's last written position [m] (NaN: none yet)."""
        self._truth_t: list[float] = [-math.inf] * n
        """When each object's position was last written [s]."""
        self._truth_names = [
            tuple(f"truth/{name}/{axis}" for axis in "xyz") for name in self.sampler.objects
        ]

    def start(self) -> None:
        """Write robot.urdf and robot.json, open robot.jsonl.

        Raises:
            ExecutiveError: a file cannot be written.
        """
        s = self.sampler
        urdf = "robot.urdf" if self.urdf_text is not None else None
        joints = {a: list(self.sampler.world.robot.arms[a].joint_names) for a in s.arms}
        bases = s.base_poses()
        self.header = {
            "version": ROBOT_VERSION,
            "rate_hz": self.rate_hz,
            "arms": {a: {"joints": joints[a], "urdf": urdf, "base_pose": bases[a]} for a in s.arms},
            "links": list(s.link_keys),
            "link_parents": s.link_parents,
            "objects": s.object_shapes(),
            "mjcf": None,
            "mujoco": {"qpos_names": s.qpos_names()} if s.qpos_names() else None,
        }
        try:
            if self.urdf_text is not None:
                (self.run_dir / "robot.urdf").write_text(self.urdf_text, encoding="utf-8")
            (self.run_dir / "robot.json").write_text(
                dumps(self.header, indent=1) + "\n", encoding="utf-8"
            )
            # kept open for the whole run, closed by close()
            self._stream = open(  # noqa: SIM115
                self.run_dir / "robot.jsonl", "w", encoding="utf-8", buffering=LINE_BUFFER_BYTES
            )
        except OSError as e:
            raise ExecutiveError(
                f"cannot write the robot recording in '{self.run_dir}': {e}"
            ) from e

    def tick(self, k: int, t_s: float) -> RobotSample | None:
        """Sample when due (the first tick at or after each ``1 / rate_hz``); the sample or None.

        Raises:
            ExecutiveError: called before ``start`` or after ``close``.
        """
        if t_s + 1e-9 < self._next_s:
            return None
        self._next_s += self._step_s
        if self._next_s <= t_s:  # ticks slower than the rate: sample every tick
            self._next_s = t_s + self._step_s
        stream = self._stream
        if stream is None:
            raise ExecutiveError(f"robot recording of '{self.run_dir}' is not started (or closed)")
        sample = self.sampler.sample(t_s)
        stream.write(self._text(sample) + "\n")
        self.samples += 1
        if self.metrics is not None and len(sample.objects):
            self._truth_signals(self.metrics, sample)
        for listener in self.listeners:
            listener.robot(self, sample)
        return sample

    def _text(self, sample: RobotSample) -> str:
        """The robot.jsonl line of a sample: ``dumps(self._line(sample))``, written by the
        compiled encoder (``executive/rounded_json.py``: it rounds, the same bytes) whenever it
        can."""
        values = self._values(sample)
        t = sample.t_s
        if type(t) is float and math.isfinite(t):
            # the record's shape: the arms' lengths are the sampler's (fixed), the objects go
            # when a remote world's truth does
            shape = (values.shape[0], sample.objects.shape[0], sample.qpos is None)
            if shape != self._shape:
                self._shape = shape
                self._encoder = self._encoder_of(sample)
            body = self._encoder.encode(values)
            if body is not None:  # '{...}' of the record without "t"
                return '{"t":' + repr(t) + "," + body[1:]
        return dumps(self._line(sample, np.round(values, DECIMALS)))

    def _encoder_of(self, sample: RobotSample) -> RoundedJson:
        """The compiled encoder of the records shaped like ``sample`` (keys, list lengths)."""
        from executive.rounded_json import RoundedJson

        s = self.sampler
        template: dict[str, Any] = {
            "q": {arm: [None] * len(v) for arm, v in sample.q.items()},
            "links": {key: [None] * 7 for key in s.link_keys},
            "objects": {name: [None] * 7 for name in s.objects},
        }
        if sample.qpos is not None:
            template["qpos"] = [None] * len(sample.qpos)
        return RoundedJson(template)

    @staticmethod
    def _values(sample: RobotSample) -> np.ndarray:
        """Every number of a sample's record but ``t``, in record order, unrounded."""
        parts = [*sample.q.values(), sample.links.ravel(), sample.objects.ravel()]
        if sample.qpos is not None:
            parts.append(sample.qpos)
        return np.concatenate(parts)

    def _line(self, sample: RobotSample, rounded: np.ndarray | None = None) -> dict[str, Any]:
        """The robot.jsonl record of a sample (``rounded``: its ``_values`` rounded to
        ``DECIMALS``, if made).

        The lists are cut from one ``tolist`` of the rounded values (one ``np.round``: the same
        element-wise rounding as per array).
        """
        s = self.sampler
        q = sample.q
        if rounded is None:
            rounded = np.round(self._values(sample), DECIMALS)
        flat = rounded.tolist()
        at = 0
        q_lists: dict[str, list[float]] = {}
        for arm, values in q.items():
            q_lists[arm] = flat[at : at + len(values)]
            at += len(values)
        links: dict[str, list[float]] = {}
        for key in s.link_keys:
            links[key] = flat[at : at + 7]
            at += 7
        objects: dict[str, list[float]] = {}
        for name in s.objects:
            objects[name] = flat[at : at + 7]
            at += 7
        line: dict[str, Any] = {"t": sample.t_s, "q": q_lists, "links": links, "objects": objects}
        if sample.qpos is not None:
            line["qpos"] = flat[at:]
        return line

    def _truth_signals(self, metrics: RunMetrics, sample: RobotSample) -> None:
        """``truth/<object>/x|y|z`` of the objects that moved or were quiet too long.

        On floats: an object moved when its largest coordinate change reached the deadband (a
        NaN coordinate, as numpy's max would give NaN, counts as not moved); first samples
        (no last position) and stale ones are written whatever they moved.
        """
        t = sample.t_s
        last, stamps = self._truth_last, self._truth_t
        for i, (x, y, z) in enumerate(sample.objects[:, :3].tolist()):
            lx, ly, lz = last[i]
            dx, dy, dz = abs(x - lx), abs(y - ly), abs(z - lz)
            moved = dx == dx and dy == dy and dz == dz and max(dx, dy, dz) >= TRUTH_DEADBAND_M
            if not (moved or t - stamps[i] >= TRUTH_HEARTBEAT_S - 1e-9 or lx != lx):
                continue
            names = self._truth_names[i]
            metrics.signal(names[0], x)
            metrics.signal(names[1], y)
            metrics.signal(names[2], z)
            last[i] = (x, y, z)
            stamps[i] = t

    def flush(self) -> None:
        """Write the buffered robot.jsonl lines to the file now (nothing when closed)."""
        if self._stream is not None:
            self._stream.flush()

    def close(self) -> None:
        """Close robot.jsonl and every listener (idempotent); before the world closes."""
        listeners, self.listeners = self.listeners, []
        try:
            for listener in listeners:
                listener.robot_done()
        finally:
            if self._stream is not None:
                self._stream.close()
                self._stream = None


def urdf_of(world: World) -> str | None:
    """The URDF text a world's robot was built from, or None when it does not say.

    The MuJoCo world keeps its description (``world.description.urdf``); the remote world the
    ``info`` the world process sent (``world.info["urdf"]``).
    """
    description = getattr(world, "description", None)
    text = getattr(description, "urdf", None)
    if isinstance(text, str):
        return text
    info = getattr(world, "info", None)
    if isinstance(info, dict) and isinstance(info.get("urdf"), str):
        return str(info["urdf"])
    return None


def read_robot_lines(run_dir: Path) -> Sequence[dict[str, Any]]:
    """Every robot.jsonl line of a run directory (for tests and tools), oldest first.

    Raises:
        ExecutiveError: the file is missing or a line is not JSON (naming the line).
    """
    path = Path(run_dir) / "robot.jsonl"
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise ExecutiveError(f"cannot read '{path}': {e.strerror}") from e
    lines = []
    for n, raw in enumerate(text.splitlines(), start=1):
        try:
            lines.append(json.loads(raw))
        except ValueError as e:
            raise ExecutiveError(f"{path}:{n}: not a JSON line ({e}); the run was cut?") from e
    return lines
