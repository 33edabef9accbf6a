"""The three papers' experiment tables, ours beside the papers', built on ``ambidex sweep``.

One JSON line per table row::

    {"bench": "experiments", "system": "A|B|C", "metric": ..., "ours": ..., "paper": ...,
     "goal": ..., "trials": ..., "ci95": [lo, hi], "unit": ..., "note": ...}

``ours`` is the mean over trials with the 95 % t-interval, or a rate with its Wilson interval;
``paper`` and ``goal`` are the papers' figures and issue 13's goals (null where there is none).
Usage::

    python bench/experiments.py [--trials N] [--seed S] [--workers N] [--systems ABC]
                                [--out DIR] [--reuse] [--cold]

Each system is one sweep of seeds S .. S+N-1 (default 10 trials from seed 1) into
``DIR/<system>`` (default ``runs/experiments``); ``--reuse`` tabulates sweeps already there
(e.g. a longer ``ambidex sweep`` run by hand with the same tree and timeline) instead of
running new ones. The trials:

- A: ``trees/system_a/box_task.yaml`` with ``trees/system_a/operator_sinusoid.yaml`` (the
  operator's hands follow 0.1 m at 0.2 Hz vertically from 24 s to 39 s). ``phase_delay_s`` and
  ``amplitude_ratio``: least-squares fits at 0.2 Hz (``skills.metrics.sine_phase_delay``) of the
  box command the robot received (``move_box.box_target_m``) and the box's true height
  (``truth/box/z``) over that window. ``squeeze_force_n_left`` / ``_right``: each palm's force
  along the squeeze line while the operator moves the box (``move_box.force_n_per_arm``), with
  the std and the overshoot over f_d = 10 N. ``grasp_losses``: trials in which a slip or crush
  guard tripped or the run failed.
- B: ``trees/system_b/pick_large_box.yaml`` with ``trees/system_b/events.yaml``. ``success``:
  the true box lifted >= 0.9 x the commanded 0.1 m, held without slipping > 5 mm, put down
  within 2 cm of where it stood (``executive.sweep_truth``), and the run succeeded.
  ``tracking_rmse_m_*``: the reach's tip tracking error. ``median_jerk_*``: the reach's
  executed and planned tip paths, both resampled at 100 Hz [m/s^3].
- C: ``trees/system_c/emg_grasp.yaml`` with the closed-loop operator model
  (``trees/system_c/operator_emg_closed_loop.yaml``: a simulated person who sees the true
  hand-can depth with 3 mm noise after a 0.2-0.3 s reaction and corrects it with weak
  flexion / extension, rendered as synthetic EMG and decoded) for ``success``, and the same
  operator without correction (``operator_emg_no_correction.yaml``: the blind 5 cm standoff,
  then grasp) into ``DIR/C_without_emg`` for ``success_without_emg``: the can's true lift
  >= 8 cm held >= 2 s. ``emg_accuracy_position_<k>``: the decoder with the calibration-posture
  thresholds (``trees/system_c/operator_calibration.yaml``) on a session of ``--emg-trials``
  trials per class (rest, weak flexion, weak extension, strong flexion) performed in arm
  posture k (``skills.operator.emg_limb_position``: a modelled limb-position effect, no
  recorded data), ``drivers.operator.emg_position_accuracy``.

Every system: ``realtime_factor``, the run's simulated over wall time (the tick loop; process
start-up excluded), one process per trial, on whatever load the machine carries.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from executive.plots import read_signals
from executive.replay import Recording
from executive.run_arguments import RunArguments
from executive.sweep import SweepSpec, default_workers, read_rows, run_sweep
from executive.sweep_stats import rate, t_interval
from executive.sweep_trial import TrialRow
from executive.sweep_truth import derive_truth_metrics, read_truth
from skills.metrics import LiftRecord, sine_phase_delay

ROOT = Path(__file__).resolve().parents[1]

SINE_HZ = 0.2
SINE_WINDOW_S = (24.0, 39.0)
"""The operator's sinusoid in ``operator_sinusoid.yaml``: frequency [Hz] and span [s]."""

FORCE_N = 10.0
"""f_d of system A's squeeze [N]."""

C_MIN_LIFT_M = 0.08
C_MIN_HELD_S = 2.0
"""System C's grasp success: the object up >= 8 cm for >= 2 s (tests/trees/test_system_c.py)."""

GUARD_TYPES = ("slip_guard", "crush_guard")
"""Node types whose FAILURE is a grasp loss in system A."""


@dataclass(frozen=True)
class System:
    """One system's sweep: tree, operator timeline, time limit."""

    tree: str
    events: str
    max_time_s: float | None = None


SYSTEMS = {
    "A": System("trees/system_a/box_task.yaml", "trees/system_a/operator_sinusoid.yaml", 90.0),
    "B": System("trees/system_b/pick_large_box.yaml", "trees/system_b/events.yaml", 60.0),
    "C": System(
        "trees/system_c/emg_grasp.yaml", "trees/system_c/operator_emg_closed_loop.yaml", 70.0
    ),
}

C_SHAKY_STRENGTH_STD = 0.25
"""System C's EMG accuracy is also given for an operator whose contraction levels spread 25 %
around the calibrated ones (the closed-loop operator's spread 10 %)."""

C_WITHOUT_EMG = "C_without_emg"
CONDITIONS = {
    C_WITHOUT_EMG: System(
        "trees/system_c/emg_grasp.yaml", "trees/system_c/operator_emg_no_correction.yaml", 70.0
    ),
}
"""Second sweeps of a system, run beside it into ``DIR/<name>`` (C without EMG correction)."""

REALTIME_GOAL = ">= 10 (one core)"


def line(
    system: str,
    metric: str,
    ours: float | None,
    trials: int,
    ci95: Sequence[float] | None,
    paper: Any = None,
    goal: Any = None,
    unit: str = "",
    **extra: Any,
) -> dict[str, Any]:
    """One table row as the bench prints it."""
    return {
        "bench": "experiments",
        "system": system,
        "metric": metric,
        "ours": None if ours is None else round(float(ours), 6),
        "paper": paper,
        "goal": goal,
        "trials": trials,
        "ci95": None if ci95 is None else [round(float(v), 6) for v in ci95],
        "unit": unit,
        **extra,
    }


def mean_line(system: str, metric: str, values: Sequence[float], **kw: Any) -> dict[str, Any]:
    """A mean over trials with its t-interval (ours null when no trial has the value)."""
    vs = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    if not vs:
        return line(system, metric, None, 0, None, **kw)
    est = t_interval(vs)
    return line(system, metric, est.mean, est.n, est.ci95, std=round(est.std, 6), **kw)


def rate_line(system: str, metric: str, flags: Sequence[bool], **kw: Any) -> dict[str, Any]:
    """A rate over trials with its Wilson interval."""
    if not flags:
        return line(system, metric, None, 0, None, **kw)
    r = rate(sum(bool(f) for f in flags), len(flags))
    return line(system, metric, r.rate, r.trials, r.ci95, successes=r.successes, **kw)


def _rtf(system: str, rows: Sequence[TrialRow]) -> dict[str, Any]:
    return mean_line(
        system, "realtime_factor", [r.realtime_factor for r in rows if r.realtime_factor],
        goal=REALTIME_GOAL, unit="x",
        note="tick loop only, one process per trial, on a shared loaded machine",
    )  # fmt: skip


def sine_response(run_dir: Path) -> tuple[float, float] | None:
    """(delay [s], amplitude ratio) of the true box height behind the command at 0.2 Hz."""
    traces = {t.name: t for t in read_signals(run_dir)}
    command = traces.get("move_box.box_target_m")
    truth = read_truth(run_dir, "box")
    if command is None or truth is None:
        return None
    t = np.array(command.t_s)
    z_cmd = np.array([v[2] for v in command.values])
    inside = (t >= SINE_WINDOW_S[0]) & (t <= SINE_WINDOW_S[1])
    if inside.sum() < 100:  # teleoperation began too late or ended early
        return None
    z_box = np.interp(t[inside], truth.t_s, truth.positions_m[:, 2])
    fit = sine_phase_delay(t[inside], z_cmd[inside], z_box, SINE_HZ)
    return fit.delay_s, fit.amplitude_ratio


def guard_trips(run_dir: Path) -> int:
    """How many times a slip or crush guard turned FAILURE in the recording."""
    recording = Recording.read(run_dir)
    guards = {r.id for r in recording.rows if r.type in GUARD_TYPES}
    return sum(
        1
        for tick in recording.ticks
        if not tick.get("halt")
        for i, status, _ in tick["s"]
        if i in guards and status == "FAILURE"
    )


def system_a(rows: Sequence[TrialRow]) -> list[dict[str, Any]]:
    """System A's rows: sinusoid delay and amplitude, squeeze per arm, grasp losses."""
    delays, ratios, losses = [], [], []
    for r in rows:
        fit = sine_response(Path(r.run_dir))
        if fit is not None:
            delays.append(fit[0])
            ratios.append(fit[1])
        losses.append(guard_trips(Path(r.run_dir)) > 0 or not r.succeeded)
    out = [
        mean_line("A", "phase_delay_s", delays, paper=0.5, goal="<= 0.3", unit="s",
                  note="least-squares fit at 0.2 Hz, true box height vs the command received"),
        mean_line("A", "amplitude_ratio", ratios, unit="-",
                  note="true box amplitude / commanded amplitude at 0.2 Hz"),
    ]  # fmt: skip
    for side in ("left", "right"):
        key = f"move_box.force_n_per_arm.{side}"
        means = [r.metrics.get(f"{key}.mean") for r in rows]
        stds = [r.metrics.get(f"{key}.std") for r in rows]
        over = [r.metrics.get(f"{key}.overshoot") for r in rows]
        row = mean_line(
            "A", f"squeeze_force_n_{side}", [float(m) for m in means if m is not None],
            paper=None, goal=f"{FORCE_N:g} (f_d)", unit="N",
            note="palm force along the squeeze line while the operator moves the box",
        )  # fmt: skip
        finite_std = [float(s) for s in stds if s is not None]
        finite_over = [float(o) for o in over if o is not None]
        row["std_within_trial"] = round(float(np.mean(finite_std)), 4) if finite_std else None
        row["overshoot_max"] = round(max(finite_over), 4) if finite_over else None
        out.append(row)
    pushing = max(out[-2:], key=lambda d: d.get("overshoot_max") or -math.inf)
    pushing["pushing_side"] = True
    out.append(
        line("A", "grasp_losses", float(sum(losses)), len(losses),
             rate(sum(losses), len(losses)).ci95 if losses else None, goal=0, unit="trials",
             note="trials with a slip/crush guard trip or a failed run; ci95: Wilson of the rate")
    )  # fmt: skip
    out.append(_rtf("A", rows))
    return out


def system_b(rows: Sequence[TrialRow]) -> list[dict[str, Any]]:
    """System B's rows: pick-up success, tracking RMSE per arm, jerk executed and planned."""
    # scored again from each recording (the definition may be newer than the sweep's rows)
    flags = [bool(derive_truth_metrics(Path(r.run_dir)).get("pickup.success")) and r.succeeded
             for r in rows]  # fmt: skip
    out = [
        rate_line("B", "success", flags, paper=round(17 / 18, 4), goal=">= 0.99", unit="-",
                  note="true box lifted >= 0.9 x 0.1 m, no slip > 5 mm held, down within 2 cm"),
    ]  # fmt: skip
    for side in ("left", "right"):
        out.append(
            mean_line("B", f"tracking_rmse_m_{side}",
                      [r.metrics[f"reach.{side}.tracking_rmse_m"] for r in rows
                       if f"reach.{side}.tracking_rmse_m" in r.metrics],
                      paper=0.022, goal="<= 0.01", unit="m")
        )  # fmt: skip
    for kind in ("executed", "planned"):

        def arms_mean(r: TrialRow, kind: str = kind) -> float | None:
            vs = [r.metrics.get(f"reach.{s}.{kind}_median_jerk_m_s3") for s in ("left", "right")]
            got = [float(v) for v in vs if v is not None]
            return float(np.mean(got)) if got else None

        out.append(
            mean_line("B", f"median_jerk_{kind}", [v for r in rows if (v := arms_mean(r))],
                      unit="m/s^3",
                      note="reach tip path, both resampled at 100 Hz; mean of the two arms")
        )  # fmt: skip
    out.append(_rtf("B", rows))
    return out


def c_grasped(run_dir: Path) -> bool:
    """Whether some object's true height rose >= 8 cm and stayed up >= 2 s."""
    for name in ("can", "box_a", "box_b"):
        truth = read_truth(run_dir, name)
        if truth is None:
            continue
        record = LiftRecord(C_MIN_LIFT_M)
        z0 = truth.positions_m[0, 2]
        for t, z in zip(truth.t_s, truth.positions_m[:, 2], strict=True):
            record.update(float(t), float(z - z0))
        if record.held_s >= C_MIN_HELD_S:
            return True
    return False


def c_contractions(run_dir: Path) -> tuple[int, int] | None:
    """(weak, strong) contractions the operator model made in a run (None: no model events)."""
    path = run_dir / "events.jsonl"
    if not path.is_file():
        return None
    intents = [e["payload"]["emg_class"] for line in path.read_text().splitlines()
               if (e := json.loads(line)).get("name") == "operator_intent"]  # fmt: skip
    if not intents:
        return None
    strong = sum(c == "strong_flexion" for c in intents)
    return len(intents) - strong, strong


def _c_success(rows: Sequence[TrialRow], metric: str, **kw: Any) -> dict[str, Any]:
    row = rate_line("C", metric, [c_grasped(Path(r.run_dir)) for r in rows], unit="-", **kw)
    counts = [n for r in rows if (n := c_contractions(Path(r.run_dir))) is not None]
    row["weak_contractions_mean"] = (
        round(float(np.mean([w for w, _ in counts])), 3) if counts else None
    )
    row["failures"] = [r.seed for r in rows if not c_grasped(Path(r.run_dir))]
    return row


def system_c(rows: Sequence[TrialRow]) -> list[dict[str, Any]]:
    """System C's rows of the with-EMG sweep: grasp success and the real-time factor."""
    return [
        _c_success(rows, "success", paper=0.9529, goal=">= 0.99",
                   note="can up >= 8 cm for >= 2 s; closed-loop operator model, EMG correction"),
        _rtf("C", rows),
    ]  # fmt: skip


def system_c_extras(args: argparse.Namespace) -> list[dict[str, Any]]:
    """C's rows beside its sweep: success without EMG correction, EMG accuracy per posture."""
    from drivers.operator.emg_position_accuracy import PositionSession, position_accuracy
    from skills.operator.emg_calibration import EmgThresholds
    from skills.operator.emg_limb_position import LIMB_POSITIONS

    out = [
        _c_success(sweep_rows(C_WITHOUT_EMG, args), "success_without_emg", paper=0.8666,
                   note="same operator without depth correction: blind 5 cm standoff, grasp"),
    ]  # fmt: skip
    thresholds = EmgThresholds.load(ROOT / "trees" / "system_c" / "operator_calibration.yaml")
    session = PositionSession(trials_per_class=args.emg_trials)
    for position in LIMB_POSITIONS:
        report = position_accuracy(position, thresholds, args.seed, session)
        row = rate_line(
            "C", f"emg_accuracy_position_{position.key}",
            [True] * report.correct + [False] * (report.trials - report.correct), unit="-",
            note=f"{position.description}; calibrated in position 1; modelled posture effect",
        )  # fmt: skip
        row["per_class"] = {r.emg_class.value: {"correct": r.correct, "errors": r.errors,
                            "missed": r.no_detections, "trials": r.trials}
                            for r in report.rows}  # fmt: skip
        shaky = replace(session, strength_std=C_SHAKY_STRENGTH_STD)
        row[f"accuracy_strength_std_{C_SHAKY_STRENGTH_STD:g}"] = round(
            position_accuracy(position, thresholds, args.seed, shaky).accuracy, 4
        )
        out.append(row)
    return out


TABLES: dict[str, Callable[[Sequence[TrialRow]], list[dict[str, Any]]]] = {
    "A": system_a,
    "B": system_b,
    "C": system_c,
}


def sweep_rows(name: str, args: argparse.Namespace) -> list[TrialRow]:
    """The trials of one system: a new sweep, or (``--reuse``) the one already in its dir."""
    out = args.out / name
    if args.reuse and (out / "trials.jsonl").is_file():
        return read_rows(out)
    system = SYSTEMS[name] if name in SYSTEMS else CONDITIONS[name]
    spec = SweepSpec(
        RunArguments(
            tree=system.tree, events=system.events, max_time_s=system.max_time_s, cwd=str(ROOT)
        ),
        seeds=tuple(range(args.seed, args.seed + args.trials)),
        out_dir=out,
        workers=args.workers,
        trial_timeout_s=1800.0,
        warm=not args.cold,
    )
    return run_sweep(spec, derive=derive_truth_metrics).rows


def main(argv: Sequence[str] | None = None) -> int:
    """Run (or reuse) each system's sweep and print its table rows as JSON lines."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=10, help="trials per system (default 10)")
    p.add_argument("--seed", type=int, default=1, help="first seed (default 1)")
    p.add_argument("--workers", type=int, default=default_workers(), help="trials at once")
    p.add_argument("--systems", default="ABC", help="which systems (default ABC)")
    p.add_argument("--out", type=Path, default=ROOT / "runs" / "experiments")
    p.add_argument("--reuse", action="store_true", help="tabulate sweeps already in --out")
    p.add_argument(
        "--cold", action="store_true", help="a fresh process per trial (ambidex sweep --cold)"
    )
    p.add_argument(
        "--emg-trials",
        type=int,
        default=25,
        help="system C's EMG accuracy: trials per class and arm posture (default 25)",
    )
    args = p.parse_args(argv)
    if args.trials < 1 or args.workers < 1:
        p.error("--trials and --workers must be >= 1")
    unknown = set(args.systems) - set(SYSTEMS)
    if unknown:
        p.error(f"--systems: unknown {sorted(unknown)}; choose from A, B, C")
    for name in args.systems:
        rows = sweep_rows(name, args)
        extras = system_c_extras(args) if name == "C" else []
        for item in TABLES[name](rows) + extras:
            print(json.dumps(item, allow_nan=False), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
