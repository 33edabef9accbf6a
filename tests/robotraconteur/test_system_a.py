"""System A's box task over Robot Raconteur: ``ambidex run --world robotraconteur:URL`` against
``ambidex serve torso_dual_arm --protocol robotraconteur`` in another process (real time).

The served world free-runs on its own clock and the executive's servo manager streams position
commands at 500 Hz, so a run is real time; the full task (~45 s of the robot's clock, several
minutes on a loaded 2-core machine) is run by hand (README, "Real arms over Robot Raconteur").
Here the run is stopped (SIGINT) once the task starts carrying the box home: it has localised the
box from its tags over the served cameras, servoed to pre-grasp, aligned, approached and squeezed
it to 10 N through the served F/T sensors. The stop is by progress, not by the robot's clock: on
a loaded machine the executive's servo loop misses robot samples, so the same motions take more
of the robot's time (the carry home began at 15.6-17.3 s of 18 s allowed before); ``--max-time``
bounds a task that never gets there. A second run SIGKILLs the service mid-task: the driver
guard sees the loss (``detect_ms`` under 200 ms; the kill-to-notice time itself is measured in
``test_client.py``), the running leaves fail into the safe stop and the run fails (exit 1, a
condition of the world).
"""

from __future__ import annotations

import json
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO

import pytest

from tests.robotraconteur.conftest import RRServed
from tests.robotraconteur.test_client import detect_limit_s

REPO = Path(__file__).resolve().parents[2]
TREE = REPO / "trees/system_a/box_task.yaml"
EVENTS = REPO / "trees/system_a/operator_demo.yaml"
GRASP_TIME_S = 40.0
"""The run's bound on the robot's clock [s]: the squeeze reaches 10 N and the carry home starts
at 15.6-17.3 s on a quiet machine (the full task ends at ~40 s)."""

CARRY_PHASE = "home_with_box"
"""The phase at which the run is stopped: the box is squeezed and held."""

RUN_TIMEOUT_S = 300.0
"""Wall-time bound of one run (the robot's clock runs at 0.2-1x real time under load)."""


def _run_args(url: str, run_dir: Path, max_time_s: float) -> list[str]:
    return [
        sys.executable, "-m", "executive.cli", "run", str(TREE),
        "--world", f"robotraconteur:{url}", "--seed", "1", "--events", str(EVENTS),
        "--record", str(run_dir), "--max-time", f"{max_time_s:g}", "--no-plots",
    ]  # fmt: skip


def _phases(run_dir: Path) -> list[tuple[float, str]]:
    out = []
    for line in (run_dir / "signals.jsonl").read_text().splitlines():
        rec = json.loads(line)
        if rec.get("name") == "bb:/task/phase":
            out.append((float(rec["t"]), str(rec["value"])))
    return out


def _wait_for_phase(proc: subprocess.Popen[str], run_dir: Path, phase: str) -> bool:
    """Wait (bounded by :data:`RUN_TIMEOUT_S`) until the recording shows ``phase`` (True) or the
    run ends without it (False); the recorder flushes every line."""
    signals = run_dir / "signals.jsonl"
    deadline = time.monotonic() + RUN_TIMEOUT_S
    while time.monotonic() < deadline:
        if signals.exists() and phase in (p for _, p in _phases(run_dir)):
            return True
        try:
            proc.wait(timeout=0.2)
            return False
        except subprocess.TimeoutExpired:
            pass
    raise AssertionError(f"no phase {phase!r} within {RUN_TIMEOUT_S:g} s of wall time")


def test_box_task_squeezes_the_box_over_robotraconteur(
    rr_server_factory: Callable[..., RRServed], tmp_path: Path
) -> None:
    served = rr_server_factory("torso_dual_arm", 1)
    run_dir = tmp_path / "run"
    proc = subprocess.Popen(
        [*_run_args(served.robot_url, run_dir, GRASP_TIME_S), "-q"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        carrying = _wait_for_phase(proc, run_dir, CARRY_PHASE)
        if carrying:
            proc.send_signal(signal.SIGINT)  # the run halts before its next tick
        out, err = proc.communicate(timeout=RUN_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    summary = json.loads((run_dir / "summary.json").read_text())
    phases = [p for _, p in _phases(run_dir)]
    assert carrying and summary["outcome"] == "interrupted", (out[-2000:], err[-2000:], phases)
    # the task squeezed the box and started carrying it home; the operator's teleoperation may
    # have begun before the stop landed
    expected = ["wait_start", "localise", "approach", "align", "squeeze", CARRY_PHASE]
    assert phases[: len(expected)] == expected and phases[len(expected) :] in ([], ["teleop"]), (
        phases
    )
    assert abs(summary["metrics"]["squeeze_to_force.force_n"] - 10.0) < 1.0, summary["metrics"]
    run = json.loads((run_dir / "run.json").read_text())
    assert run["realtime"] is True  # a Robot Raconteur run is on wall time


def _lines(stream: IO[str], out: queue.Queue[str]) -> None:
    for line in stream:
        out.put(line)


def test_killing_the_service_mid_task_fails_the_run_into_the_safe_stop(
    rr_server_factory: Callable[..., RRServed], tmp_path: Path
) -> None:
    served = rr_server_factory("torso_dual_arm", 1)
    run_dir = tmp_path / "run"
    proc = subprocess.Popen(
        _run_args(served.robot_url, run_dir, 30.0),
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    lines: queue.Queue[str] = queue.Queue()
    assert proc.stdout is not None
    threading.Thread(target=_lines, args=(proc.stdout, lines), daemon=True).start()
    try:
        deadline = time.monotonic() + RUN_TIMEOUT_S
        while not lines.get(timeout=max(0.0, deadline - time.monotonic())).startswith("running"):
            pass
        with pytest.raises(queue.Empty):  # the task under way for 6 s of wall time
            while True:
                lines.get(timeout=6.0)
        assert proc.poll() is None
        served.process.send_signal(signal.SIGKILL)
        proc.wait(timeout=RUN_TIMEOUT_S)
        err = proc.stderr.read() if proc.stderr is not None else ""
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    assert proc.returncode == 1, err[-2000:]
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["outcome"] == "failure"
    lost = summary["driver_lost"]
    assert lost["detect_ms"] < 1e3 * detect_limit_s(), lost
    assert "closed" in lost["reason"] or "gone" in lost["reason"], lost
    assert lost["failed"], lost  # the running leaves failed into the fallback
    assert "safe_stop" in [p for _, p in _phases(run_dir)]
