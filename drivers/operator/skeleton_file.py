"""Recorded skeleton files (JSON lines or CSV) and the source that plays them back.

JSON lines (``.jsonl``): one JSON object per line. An optional first line is a header
``{"format": "ambidex-skeleton", "version": 1, "tracker": "kinect"}`` naming the joint table
(``canonical`` by default; ``kinect`` for Kinect v2 names, ``mediapipe`` for MediaPipe Pose
landmark names). Every other line is one frame::

    {"t": 12.033, "joints": {"HandLeft": [0.41, 0.21, 1.12], ...}, "confidence": {"HandLeft": 1.0}}

with ``t`` the capture time [s], positions [m] in the tracker frame and confidences in [0, 1]
(missing confidences count as 1). A frame with no joints means tracking was lost.

CSV (``.csv``): optional comment lines ``# tracker: kinect``, then a header row ``t`` followed by
``<joint>_x, <joint>_y, <joint>_z`` and optionally ``<joint>_c`` (confidence) per joint; one
frame per row; an empty cell leaves that joint out of the frame.

Joint names are mapped to canonical names (``skills.operator.skeleton``) when the file is read.
"""

from __future__ import annotations

import csv
import itertools
import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ambidex.errors import DriverError, SkillError
from drivers.interfaces import SkeletonFrame
from skills.operator.skeleton import canonical_skeleton

FORMAT_NAME = "ambidex-skeleton"


def frame_from_record(record: Mapping[str, Any], tracker: str, where: str) -> SkeletonFrame | None:
    """A canonical frame from one JSON-lines record; None for a frame without joints."""
    if "t" not in record:
        raise DriverError(f"{where}: frame has no 't' (time [s])")
    joints = record.get("joints") or {}
    if not isinstance(joints, Mapping):
        raise DriverError(f"{where}: 'joints' must map joint names to [x, y, z]")
    if not joints:
        return None
    try:
        sk = canonical_skeleton(
            float(record["t"]),
            {k: np.asarray(v, dtype=float) for k, v in joints.items()},
            {k: float(v) for k, v in (record.get("confidence") or {}).items()},
            tracker,
        )
    except (SkillError, TypeError, ValueError) as e:
        raise DriverError(f"{where}: {e}") from e
    return SkeletonFrame(sk.stamp_s, sk.joints_m, sk.confidence)


def record_of_line(line: str, where: str) -> dict[str, Any] | None:
    """The JSON object of one line (a header or a frame), None for a blank line."""
    if not line.strip():
        return None
    try:
        record = json.loads(line)
    except json.JSONDecodeError as e:
        raise DriverError(f"{where}: not JSON: {e.msg}") from e
    if not isinstance(record, dict):
        raise DriverError(f"{where}: each line must be a JSON object")
    return record


def read_skeleton_jsonl(path: Path, tracker: str | None = None) -> list[SkeletonFrame]:
    """Frames of a JSON-lines file (lost-tracking frames left out), in file order."""
    frames: list[SkeletonFrame] = []
    table = tracker
    try:
        lines = path.read_text().splitlines()
    except OSError as e:
        raise DriverError(f"cannot read skeleton file {path}: {e}") from e
    for number, line in enumerate(lines, start=1):
        where = f"{path}:{number}"
        record = record_of_line(line, where)
        if record is None:
            continue
        if record.get("format") == FORMAT_NAME:
            table = tracker or str(record.get("tracker", "canonical"))
            continue
        frame = frame_from_record(record, table or "canonical", where)
        if frame is not None:
            frames.append(frame)
    return frames


def read_skeleton_csv(path: Path, tracker: str | None = None) -> list[SkeletonFrame]:
    """Frames of a CSV file (rows without joints left out), in file order."""
    try:
        text = path.read_text().splitlines()
    except OSError as e:
        raise DriverError(f"cannot read skeleton file {path}: {e}") from e
    table = tracker
    body: list[str] = []
    for line in text:
        if line.startswith("#"):
            key, _, value = line[1:].partition(":")
            if key.strip() == "tracker" and tracker is None:
                table = value.strip()
        elif line.strip():
            body.append(line)
    reader = csv.DictReader(body)
    columns = reader.fieldnames or []
    if "t" not in columns:
        raise DriverError(f"{path}: CSV header must start with 't', got {columns[:3]}")
    names = sorted({c[:-2] for c in columns if c.endswith("_x")})
    frames: list[SkeletonFrame] = []
    for number, row in enumerate(reader, start=2):
        joints: dict[str, list[float]] = {}
        conf: dict[str, float] = {}
        try:
            for n in names:
                cells = [row.get(f"{n}_{a}") or "" for a in "xyz"]
                if any(not c.strip() for c in cells):
                    continue
                joints[n] = [float(c) for c in cells]
                c = (row.get(f"{n}_c") or "").strip()
                if c:
                    conf[n] = float(c)
            record = {"t": float(row["t"]), "joints": joints, "confidence": conf}
        except ValueError as e:
            raise DriverError(f"{path}:{number}: bad number: {e}") from e
        frame = frame_from_record(record, table or "canonical", f"{path}:{number}")
        if frame is not None:
            frames.append(frame)
    return frames


def read_skeleton_file(path: Path, tracker: str | None = None) -> list[SkeletonFrame]:
    """Frames of a ``.jsonl`` / ``.json`` or ``.csv`` skeleton file."""
    if path.suffix == ".csv":
        return read_skeleton_csv(path, tracker)
    if path.suffix in (".jsonl", ".json", ".ndjson"):
        return read_skeleton_jsonl(path, tracker)
    raise DriverError(f"{path}: unknown skeleton file type '{path.suffix}'; use .jsonl or .csv")


def write_skeleton_jsonl(
    path: Path, frames: Iterable[SkeletonFrame], tracker: str = "canonical"
) -> None:
    """Write frames as JSON lines with a header (the format ``read_skeleton_jsonl`` reads)."""
    lines = [json.dumps({"format": FORMAT_NAME, "version": 1, "tracker": tracker})]
    for f in frames:
        lines.append(
            json.dumps(
                {
                    "t": f.stamp_s,
                    "joints": {k: [float(x) for x in v] for k, v in f.joints_m.items()},
                    "confidence": {k: float(v) for k, v in f.confidence.items()},
                }
            )
        )
    path.write_text("\n".join(lines) + "\n")


def write_skeleton_csv(
    path: Path, frames: Sequence[SkeletonFrame], tracker: str = "canonical"
) -> None:
    """Write frames as CSV (the format ``read_skeleton_csv`` reads)."""
    names = sorted({n for f in frames for n in f.joints_m})
    header = ["t"] + [f"{n}_{a}" for n in names for a in ("x", "y", "z", "c")]
    rows = []
    for f in frames:
        row = [repr(f.stamp_s)]
        for n in names:
            if n in f.joints_m:
                row += [repr(float(x)) for x in f.joints_m[n]] + [
                    repr(float(f.confidence.get(n, 1.0)))
                ]
            else:
                row += ["", "", "", ""]
        rows.append(",".join(row))
    path.write_text("\n".join([f"# tracker: {tracker}", ",".join(header), *rows]) + "\n")


@dataclass
class RecordedSkeletonSource:
    """A ``SkeletonSource`` replaying recorded frames on the run's clock.

    Attributes:
        frames: in time order.
        start_s: run time at which the first frame plays [s]; each frame keeps its offset from
            the first, and is re-stamped on the run's clock.
    """

    frames: Sequence[SkeletonFrame]
    start_s: float = 0.0
    _next: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        stamps = [f.stamp_s for f in self.frames]
        if any(b < a for a, b in itertools.pairwise(stamps)):
            raise DriverError("recorded skeleton frames are not in time order")
        self._offset = self.start_s - (stamps[0] if stamps else 0.0)

    @classmethod
    def from_file(
        cls, path: Path, start_s: float = 0.0, tracker: str | None = None
    ) -> RecordedSkeletonSource:
        """Play the frames of a skeleton file."""
        return cls(read_skeleton_file(path, tracker), start_s)

    def read(self, now_s: float) -> list[SkeletonFrame]:
        """Frames due since the last call, up to ``now_s`` [s], on the run's clock."""
        out: list[SkeletonFrame] = []
        while (
            self._next < len(self.frames)
            and self.frames[self._next].stamp_s + self._offset <= now_s
        ):
            f = self.frames[self._next]
            out.append(SkeletonFrame(f.stamp_s + self._offset, f.joints_m, f.confidence))
            self._next += 1
        return out
