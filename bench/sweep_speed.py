"""Sweep speed: system B's trials in fresh processes (``--cold``) vs forked from the warm server.

Prints one JSON line per way of starting trials::

    {"bench": "sweep", "system": "B", "mode": "cold" | "warm", "trials": N, "workers": W,
     "wall_s": ..., "cpu_s_per_trial": ..., "startup_cpu_ms_p50": ..., "startup_ms_p50": ...,
     "server_warmup_cpu_s": ..., "sweep_process_cpu_s": ..., "extrapolated_100_trials_s": ...}

Both modes run in one invocation, one after the other, on the same seeds, so they share the
machine's conditions. On a shared machine wall times say little; the CPU figures are what to
compare:

- ``cpu_s_per_trial``: mean CPU time (user + system) of a full trial's process and the children
  it waited for (the world's render process) [s], as each trial's row reports it;
- ``startup_cpu_ms_p50`` / ``startup_ms_p50``: median CPU / wall time of a trial of the same tree
  halted after its first tick (``--max-time 0.01``): start (exec or fork), imports, tree load,
  world build, node setup, one tick, recording closed [ms];
- ``loop_cpu_s_per_trial`` / ``overhead_cpu_ms_per_trial``: the split of ``cpu_s_per_trial``
  into the tick loop (the full trial's CPU less a start-up trial's) and everything else (the
  start-up trial's: what a sweep pays per trial besides the task itself) [s, ms];
- ``server_cpu_ms_per_trial``: CPU the warm server spent per trial after its imports (the fork)
  [ms] (0 cold);
- ``server_warmup_cpu_s``: CPU the warm server spent importing, once per sweep [s] (0 cold);
  ``server_threads``: its threads after the imports (1: it forks from a single thread);
- ``sweep_process_cpu_s``: CPU of the sweep process itself (its threads, the ground-truth
  metrics it derives from each recording) over the full trials [s];
- ``extrapolated_100_trials_s``: 100 trials on 2 otherwise idle cores from the CPU figures:
  (100 x (cpu_s_per_trial + sweep_process_cpu_s / trials) + server_warmup_cpu_s) / 2 [s].

Usage: ``python bench/sweep_speed.py [--trials 10] [--startup 4] [--seed 1] [--workers 2]
[--modes cold,warm] [--out DIR]``
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

import argparse
import json
import shutil
import statistics
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from executive.run_arguments import RunArguments
from executive.sweep import SweepSpec, default_workers, run_sweep
from executive.sweep_trial import TrialRow
from executive.sweep_truth import derive_truth_metrics
from executive.sweep_warm import server_pid, server_threads, warm_up

ROOT = Path(__file__).resolve().parents[1]
TREE = "trees/system_b/pick_large_box.yaml"
EVENTS = "trees/system_b/events.yaml"
MAX_TIME_S = 60.0
"""System B's limit in bench/experiments.py [s] (the task takes ~16.6 s)."""
STARTUP_MAX_TIME_S = 0.01
"""A start-up trial halts after its first tick [s]."""
STARTUP_TRIALS = 4
TRIAL_TIMEOUT_S = 1800.0


def _sweep(
    mode: str, seeds: Sequence[int], out: Path, workers: int, max_time_s: float
) -> tuple[list[TrialRow], float, float]:
    """Run one sweep; its rows, wall time [s] and the sweep process's CPU time [s]."""
    if out.exists():
        shutil.rmtree(out)
    spec = SweepSpec(
        RunArguments(tree=TREE, events=EVENTS, max_time_s=max_time_s, cwd=str(ROOT)),
        seeds=tuple(seeds),
        out_dir=out,
        workers=workers,
        trial_timeout_s=TRIAL_TIMEOUT_S,
        warm=mode == "warm",
    )
    wall0, cpu0 = time.perf_counter(), time.process_time()
    result = run_sweep(spec, derive=derive_truth_metrics)
    return result.rows, time.perf_counter() - wall0, time.process_time() - cpu0


def _process_cpu_s(pid: int | None) -> float:
    """CPU time (user + system) of a running process [s], from /proc (0 if unknown)."""
    if pid is None:
        return 0.0
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _median(values: Sequence[float | None]) -> float | None:
    known = [v for v in values if v is not None]
    return statistics.median(known) if known else None


def measure(mode: str, args: argparse.Namespace) -> dict[str, Any]:
    """One mode's figures: start-up trials first (the warm server starts with them)."""
    seeds = range(args.seed, args.seed + args.trials)
    short = range(args.seed, args.seed + args.startup)
    out = args.out / mode
    warm = mode == "warm"
    if warm:  # the server's imports apart from the start-up trials' forks
        warm_up(world=True)
    warmup_cpu_s = _process_cpu_s(server_pid()) if warm else 0.0
    first, _, _ = _sweep(mode, short, out / "startup", args.workers, STARTUP_MAX_TIME_S)
    server_before = _process_cpu_s(server_pid()) if warm else 0.0
    pid = server_pid()
    threads = server_threads(pid) if warm and pid is not None else None
    rows, wall_s, sweep_cpu_s = _sweep(mode, seeds, out / "full", args.workers, MAX_TIME_S)
    server_ms = 1000 * (_process_cpu_s(server_pid()) - server_before) / len(rows) if warm else 0
    cpu = [r.cpu_s for r in rows if r.cpu_s is not None]
    cpu_per_trial = sum(cpu) / len(cpu) if cpu else None
    startup_cpu = _median([r.cpu_s for r in first])
    startup_wall = _median([r.process_wall_s for r in first])
    loop_cpu = None if cpu_per_trial is None or startup_cpu is None else cpu_per_trial - startup_cpu
    extrapolated = (
        None
        if cpu_per_trial is None
        else (100 * (cpu_per_trial + sweep_cpu_s / len(rows)) + warmup_cpu_s) / 2
    )
    return {
        "bench": "sweep",
        "system": "B",
        "mode": mode,
        "trials": len(rows),
        "succeeded": sum(r.succeeded for r in rows),
        "workers": args.workers,
        "wall_s": round(wall_s, 1),
        "cpu_s_per_trial": None if cpu_per_trial is None else round(cpu_per_trial, 2),
        "loop_cpu_s_per_trial": None if loop_cpu is None else round(loop_cpu, 2),
        "overhead_cpu_ms_per_trial": _ms(startup_cpu),
        "server_cpu_ms_per_trial": round(server_ms, 1),
        "startup_cpu_ms_p50": None if startup_cpu is None else round(1000 * startup_cpu),
        "startup_ms_p50": None if startup_wall is None else round(1000 * startup_wall),
        "outside_loop_ms_p50": _ms(_median([r.process_wall_s - r.wall_time_s for r in rows])),
        "server_warmup_cpu_s": round(warmup_cpu_s, 2),
        "server_threads": threads,
        "sweep_process_cpu_s": round(sweep_cpu_s, 2),
        "extrapolated_100_trials_s": None if extrapolated is None else round(extrapolated),
        "load_avg_1min": round(os.getloadavg()[0], 1),
    }


def _ms(seconds: float | None) -> int | None:
    return None if seconds is None else round(1000 * seconds)


def main(argv: Sequence[str] | None = None) -> int:
    """Measure each mode and print its JSON line."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=10, help="full trials per mode (default 10)")
    p.add_argument(
        "--startup", type=int, default=STARTUP_TRIALS, help="start-up trials per mode (default 4)"
    )
    p.add_argument("--seed", type=int, default=1, help="first seed (default 1)")
    p.add_argument("--workers", type=int, default=default_workers(), help="trials at once")
    p.add_argument("--modes", default="cold,warm", help="which, in order (default cold,warm)")
    p.add_argument("--out", type=Path, default=ROOT / "runs" / "bench-sweep")
    args = p.parse_args(argv)
    modes = args.modes.split(",")
    if args.trials < 1 or args.startup < 1 or args.workers < 1 or set(modes) - {"cold", "warm"}:
        p.error("--trials, --startup and --workers must be >= 1; --modes takes cold and/or warm")
    for mode in modes:
        print(json.dumps(measure(mode, args)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
