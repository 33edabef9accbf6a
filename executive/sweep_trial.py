"""One trial of a sweep: an ``ambidex run`` child process with its own run directory, as a row.

A trial is a child process in its own session, so a terminal's Ctrl-C reaches only the sweep,
which forwards it. Two ways to start it run the same ``executive.cli.main(["run", TREE, "--seed",
S, "--record", DIR/trials/seed-S, ...])``: :func:`run_trial` starts a fresh interpreter (``python
-c "from executive.cli import main ..."``: seconds of imports per trial), and
``executive.sweep_warm.run_trial_warm`` forks it from a warm server that imported the heavy
modules once (milliseconds). Both are watched by :func:`supervise` (SIGINT on stop, SIGKILL of
the process group at the wall-time limit). Whatever happens to the child, the trial becomes a
:class:`TrialRow`:

- it ran: outcome, times and metrics from its ``summary.json``, and for a run that did not
  succeed the cause read from its recording (:func:`failure_cause`: the node whose FAILURE
  reached the top of the tree and its feedback, or the leaves still running at ``--max-time``,
  or the node that raised);
- it did not (exit 2 before anything ran, a crash, a kill, a wall-time limit): outcome
  ``config_error`` / ``crashed`` and the cause from the exit status and the log's last lines.

The child's threads are limited to one per math library (``OMP_NUM_THREADS=1`` etc. unless the
environment sets them), so N workers use N cores.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

from executive.diagnostics import TreeLoadError
from executive.replay import Recording
from executive.run_arguments import RunArguments

CHILD_THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
"""Thread-count variables set to 1 in each trial's environment unless already set."""

STOP_GRACE_S = 15.0
"""How long a trial has after SIGINT to halt its tree and finish its recording [s]."""

TOP_DEPTH = 2
"""A FAILURE of a node this close to the root (root 0) ends the task branch: its cause is what
the sweep reports."""

LOG_TAIL_LINES = 3
"""Lines of a crashed trial's log quoted in its cause."""

CLI_BOOT = "from executive.cli import main; raise SystemExit(main())"


@dataclass(frozen=True)
class TrialSpec:
    """How to run one trial (picklable: sent to Ray tasks as it is).

    Attributes:
        run: the tree, the ``ambidex run`` options and the working directory (the sweep's).
        seed: the run's seed.
        run_dir: the trial's run directory (``--record``), relative to ``run.cwd`` or absolute.
        log_path: file for the child's stdout and stderr, relative to ``run.cwd`` or absolute.
        timeout_s: wall-clock limit of the child [s]; it is killed after it (None: no limit).
    """

    run: RunArguments
    seed: int
    run_dir: str
    log_path: str
    timeout_s: float | None = None

    def argv(self, python: str = sys.executable) -> list[str]:
        """The command line of a fresh child process: ``python -c CLI_BOOT`` + :meth:`cli_args`."""
        return [python, "-c", CLI_BOOT, *self.cli_args()]

    def cli_args(self) -> list[str]:
        """The ``ambidex`` arguments of the trial (``run TREE --seed S --record DIR ...``)."""
        argv = ["run", self.run.tree, "--seed", str(self.seed)]
        argv += ["--record", self.run_dir, "--no-plots", "-q"]
        return argv + self.run.cli_options()


@dataclass
class TrialRow:
    """What one trial did: one row of the sweep's tables.

    Attributes:
        seed: the trial's seed.
        outcome: the run's outcome (``success``, ``failure``, ``max_time``, ``error``,
            ``interrupted``, ...) or ``config_error`` (exit 2, nothing ran) / ``crashed``
            (killed, or no summary).
        exit_code: the child's exit code; negative: killed by that signal.
        sim_time_s: simulated time of the run [s] (0 when it did not run).
        wall_time_s: wall time of the run's loop from its summary [s] (0 when it did not run).
        process_wall_s: wall time of the whole child process, start-up included [s].
        realtime_factor: sim_time_s / wall_time_s [-] (None when either is 0).
        cause: why the trial did not succeed ('' when it did).
        run_dir: the trial's run directory.
        metrics: the summary's task metrics flattened to ``name.field`` numbers and booleans,
            plus the metrics the sweep derives from the recording (``pickup.*``).
        cpu_s: CPU time (user + system) of the trial's process and the children it waited
            for (e.g. a world's render process) [s]; None when it is not known (a killed
            forked trial, a Ray task that was lost, a row of an older sweep).
    """

    seed: int
    outcome: str
    exit_code: int
    sim_time_s: float
    wall_time_s: float
    process_wall_s: float
    realtime_factor: float | None
    cause: str
    run_dir: str
    metrics: dict[str, float | bool] = field(default_factory=dict)
    cpu_s: float | None = None

    @property
    def succeeded(self) -> bool:
        """Whether the run's root succeeded."""
        return self.outcome == "success"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (the ``trials.jsonl`` line)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrialRow:
        """Inverse of :meth:`to_dict`."""
        return cls(**data)


RowDeriver = Callable[[Path], dict[str, float | bool]]
"""Derives extra metrics from a finished trial's run directory (e.g. ground-truth pick-up)."""


class TrialProcess(Protocol):
    """A started trial process as :func:`supervise` watches it (fresh or forked)."""

    @property
    def pid(self) -> int:
        """The process id (also its process group's: the trial runs in its own session)."""

    def poll(self) -> int | None:
        """The exit code once the process has ended (negative: killed by that signal), else None."""

    def wait(self, timeout_s: float) -> int | None:
        """Wait up to ``timeout_s`` [s] for the end; the exit code, or None if still running."""

    def signal_group(self, sig: int) -> None:
        """Send ``sig`` to the trial's process group, only while the process has not ended."""


def trial_env() -> dict[str, str]:
    """The environment of a trial: this process's, math libraries limited to one thread."""
    env = dict(os.environ)
    for name in CHILD_THREAD_ENV:
        env.setdefault(name, "1")
    return env


def prepare_dirs(spec: TrialSpec) -> None:
    """Create the directories of the trial's log and run directory."""
    Path(spec.log_path).parent.mkdir(parents=True, exist_ok=True)
    Path(spec.run_dir).parent.mkdir(parents=True, exist_ok=True)


def supervise(
    child: TrialProcess, timeout_s: float | None, stop: threading.Event | None = None
) -> str:
    """Wait for a trial process to end; why it was stopped ('' when it ended by itself).

    ``stop`` set: SIGINT to the trial's group (the run halts and completes its recording),
    SIGKILL after ``STOP_GRACE_S``; returns ``interrupted``. Over ``timeout_s`` [s] of wall
    time: SIGKILL to the group; returns the limit's text. The process has always ended when
    this returns (also when this thread is interrupted by an exception).
    """
    deadline = None if timeout_s is None else time.perf_counter() + timeout_s
    try:
        while child.wait(0.2) is None:
            if stop is not None and stop.is_set():
                child.signal_group(signal.SIGINT)
                if child.wait(STOP_GRACE_S) is None:
                    child.signal_group(signal.SIGKILL)
                    child.wait(STOP_GRACE_S)
                return "interrupted"
            if deadline is not None and time.perf_counter() > deadline:
                child.signal_group(signal.SIGKILL)
                child.wait(STOP_GRACE_S)
                return f"killed after the trial's wall-time limit of {timeout_s:g} s"
        return ""
    finally:
        if child.poll() is None:  # an exception in this thread: leave no child behind
            child.signal_group(signal.SIGKILL)
            child.wait(STOP_GRACE_S)


def run_trial(
    spec: TrialSpec,
    stop: threading.Event | None = None,
    derive: RowDeriver | None = None,
) -> TrialRow:
    """Run one trial in a fresh ``ambidex run`` process and make its row; never raises for
    what the child did.

    Args:
        spec: the trial.
        stop: when set, the child gets SIGINT (it halts and completes its recording), then
            SIGKILL after ``STOP_GRACE_S``; its row's outcome is then ``interrupted``.
        derive: extra metrics from the run directory (called only when the run has a summary).
    """
    prepare_dirs(spec)
    start = time.perf_counter()
    with Path(spec.log_path).open("wb") as log:
        child = _Subprocess(
            subprocess.Popen(
                spec.argv(),
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                cwd=spec.run.cwd,
                env=trial_env(),
                start_new_session=True,
            )
        )
        killed_why = supervise(child, spec.timeout_s, stop)
    process_wall_s = time.perf_counter() - start
    code = child.poll()
    if code is None:  # cannot happen: supervise returns once the child has ended
        raise RuntimeError(f"trial of seed {spec.seed} (pid {child.pid}) did not end")
    return trial_row(spec, code, process_wall_s, killed_why, derive, cpu_s=child.cpu_s)


class _Subprocess:
    """A fresh trial process, reaped with ``wait4`` so that its CPU time is known."""

    def __init__(self, proc: subprocess.Popen[bytes]) -> None:
        self._proc = proc
        self.cpu_s: float | None = None
        """CPU time of the ended process and its waited-for children [s]."""

    @property
    def pid(self) -> int:
        return self._proc.pid

    def poll(self) -> int | None:
        if self._proc.returncode is not None:
            return self._proc.returncode
        pid, status, usage = os.wait4(self._proc.pid, os.WNOHANG)
        if pid == 0:
            return None
        self._proc.returncode = os.waitstatus_to_exitcode(status)
        self.cpu_s = usage.ru_utime + usage.ru_stime
        return self._proc.returncode

    def wait(self, timeout_s: float) -> int | None:
        end = time.monotonic() + timeout_s
        while (code := self.poll()) is None and time.monotonic() < end:
            time.sleep(min(_WAIT_POLL_S, max(0.0, end - time.monotonic())))
        return code

    def signal_group(self, sig: int) -> None:
        """Signal the group only while the leader is not reaped: once it is, its pid may be
        reused by an unrelated process (another sweep's world, a user's server)."""
        if self.poll() is not None:
            return
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self._proc.pid, sig)


_WAIT_POLL_S = 0.05
"""How often a waiting sweep thread looks whether its fresh child has ended [s]."""


def trial_row(
    spec: TrialSpec,
    exit_code: int,
    process_wall_s: float,
    killed_why: str = "",
    derive: RowDeriver | None = None,
    cpu_s: float | None = None,
) -> TrialRow:
    """The row of a finished child from its exit code and its run directory.

    Args:
        spec: the trial.
        exit_code: the child's exit code (negative: killed by that signal).
        process_wall_s: wall time of the whole child [s].
        killed_why: what :func:`supervise` returned.
        derive: extra metrics from the run directory.
        cpu_s: the child's CPU time [s] if known.
    """
    run_dir = Path(spec.run.cwd) / spec.run_dir
    summary = _read_summary(run_dir / "summary.json")
    if summary is None:
        outcome = (
            "interrupted"
            if killed_why == "interrupted"
            else ("config_error" if exit_code == 2 and not killed_why else "crashed")
        )
        cause = killed_why or _exit_text(exit_code)
        tail = _log_tail(Path(spec.run.cwd) / spec.log_path)
        return TrialRow(
            spec.seed, outcome, exit_code, 0.0, 0.0, process_wall_s, None,
            f"{cause}: {tail}" if tail else cause, spec.run_dir, cpu_s=cpu_s,
        )  # fmt: skip
    outcome = "interrupted" if killed_why == "interrupted" else str(summary.get("outcome"))
    sim_s = _number(summary.get("sim_time_s"))
    wall_s = _number(summary.get("wall_time_s"))
    metrics = flatten_metrics(summary.get("metrics") or {})
    if derive is not None:
        metrics.update(derive(run_dir))
    cause = "" if outcome == "success" else (killed_why or run_cause(run_dir, summary))
    return TrialRow(
        seed=spec.seed,
        outcome=outcome,
        exit_code=exit_code,
        sim_time_s=sim_s,
        wall_time_s=wall_s,
        process_wall_s=process_wall_s,
        realtime_factor=sim_s / wall_s if sim_s > 0 and wall_s > 0 else None,
        cause=cause,
        run_dir=spec.run_dir,
        metrics=metrics,
        cpu_s=cpu_s,
    )


def run_cause(run_dir: Path, summary: dict[str, Any]) -> str:
    """Why a recorded run did not succeed, in one line.

    ``error``: the node that raised and what; ``failure``: :func:`failure_cause`; ``max_time``
    and other halts: the leaves still running and their feedback.
    """
    outcome = str(summary.get("outcome"))
    if outcome == "error" or "error" in summary:
        node = summary.get("error_node")
        return f"{node}: {summary.get('error')}" if node else str(summary.get("error"))
    try:
        recording = Recording.read(run_dir)
    except TreeLoadError as e:
        return f"{outcome}; the recording cannot be read: {e}"
    if outcome == "failure":
        return failure_cause(recording)
    running = running_leaves(recording)
    head = f"{outcome} at {recording.end_time_s():.2f} s"
    return f"{head}; running: {running}" if running else head


def _paths(recording: Recording) -> tuple[list[str], list[int]]:
    """Every node's path (``/root/branch/leaf``) and depth (root 0), by id."""
    paths: list[str] = []
    depths: list[int] = []
    for row in recording.rows:  # parents come before their children in the table
        if row.parent is None:
            paths.append(f"/{row.name}")
            depths.append(0)
        else:
            paths.append(f"{paths[row.parent]}/{row.name}")
            depths.append(depths[row.parent] + 1)
    return paths, depths


def failure_cause(recording: Recording) -> str:
    """The failing node and its feedback: what made the task branch fail.

    The first tick at which a node within ``TOP_DEPTH`` of the root turned FAILURE is the
    tick the task failed; the leaves that turned FAILURE in that tick (deepest first, those
    with feedback) are the cause. Without such a tick, the last leaf FAILURE with feedback.
    """
    paths, depths = _paths(recording)
    leaves = {r.id for r in recording.rows if r.kind == "leaf"}
    last_leaf: tuple[str, str, float] | None = None
    for line in recording.ticks:
        if line.get("halt"):
            break
        failed = [(i, str(msg)) for i, status, msg in line["s"] if status == "FAILURE"]
        for i, msg in failed:
            if i in leaves and msg:
                last_leaf = (paths[i], msg, float(line["t"]))
        if any(depths[i] <= TOP_DEPTH for i, _ in failed):
            named = sorted(
                ((i, m) for i, m in failed if i in leaves and m), key=lambda im: -depths[im[0]]
            )
            if named:
                return f"at {line['t']:.2f} s " + "; ".join(
                    f"{paths[i]}: {m}" for i, m in named[:3]
                )
            if last_leaf is not None:
                return f"at {last_leaf[2]:.2f} s {last_leaf[0]}: {last_leaf[1]}"
            return f"at {line['t']:.2f} s " + ", ".join(paths[i] for i, _ in failed[:3])
    if last_leaf is not None:
        return f"at {last_leaf[2]:.2f} s {last_leaf[0]}: {last_leaf[1]}"
    return "failure (no failing node recorded)"


def running_leaves(recording: Recording) -> str:
    """The leaves RUNNING at the end of the recording with their feedback, '; '-joined."""
    paths, _ = _paths(recording)
    statuses, feedback = recording.state_at(None)
    leaves = [r.id for r in recording.rows if r.kind == "leaf" and statuses[r.id] == "RUNNING"]
    return "; ".join(f"{paths[i]}: {feedback[i]}" if feedback[i] else paths[i] for i in leaves[:3])


def flatten_metrics(metrics: dict[str, Any], prefix: str = "") -> dict[str, float | bool]:
    """Nested summary metrics as ``a.b.c`` -> finite number or bool; lists and text are left out."""
    out: dict[str, float | bool] = {}
    for key, value in metrics.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten_metrics(value, f"{name}."))
        elif isinstance(value, bool):
            out[name] = value
        elif isinstance(value, int | float) and math.isfinite(value):
            out[name] = float(value)
    return out


def _read_summary(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _number(value: Any) -> float:
    return float(value) if isinstance(value, int | float) and math.isfinite(value) else 0.0


def _exit_text(exit_code: int) -> str:
    if exit_code < 0:
        with contextlib.suppress(ValueError):
            return f"killed by {signal.Signals(-exit_code).name}"
        return f"killed by signal {-exit_code}"
    if exit_code == 2:
        return "exit 2 (configuration error, nothing ran)"
    return f"exit {exit_code} without a summary"


def _log_tail(path: Path) -> str:
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").strip().splitlines()
    except OSError:
        return ""
    return " | ".join(line.strip() for line in lines[-LOG_TAIL_LINES:] if line.strip())
