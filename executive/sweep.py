"""A sweep: one tree run over many seeds in parallel, each trial in its own run directory.

::

    run = RunArguments("trees/system_b/pick_large_box.yaml", events="trees/system_b/events.yaml")
    spec = SweepSpec(run, seeds=parse_seeds("1-100"), out_dir=Path("runs/sweep-b"))
    rows = run_sweep(spec)                 # local: trials forked from a warm server
    rows = run_sweep(spec, ray="local")    # the same trials as Ray tasks (executive.sweep_ray)

Layout of ``out_dir``: ``trials/seed-NNNN/`` (each trial's run directory), ``logs/seed-NNNN.log``
(its stdout and stderr), ``trials.jsonl`` (one row per finished trial, appended as each ends, so
an interrupted sweep keeps every finished row), and the tables of ``executive.sweep_table``.

Locally, ``workers`` threads each run one trial child at a time (the children do the work; default
one per core). A child is forked from the warm server of ``executive.sweep_warm`` (the heavy
modules imported once per sweep, milliseconds of start-up per trial), or with ``warm=False``
(``--cold``) is a fresh ``ambidex run`` process (seconds of imports per trial); both run
``executive.cli.main`` with the same arguments. Ctrl-C (``KeyboardInterrupt`` in the caller's
thread) stops the queue, sends SIGINT to the running children, waits for them to complete their
recordings and returns the rows of the trials that had finished; the interrupted ones are counted,
not kept.
"""

from __future__ import annotations

import json
import os
import re
import threading
from collections import Counter
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass, field, replace
from pathlib import Path

from ambidex.errors import ConfigError
from executive.run_arguments import RunArguments
from executive.sweep_trial import RowDeriver, TrialRow, TrialSpec, run_trial

MAX_SEEDS = 100_000
"""Most trials one sweep may hold (a typo like 1-1000000000 is refused, not queued)."""

ROWS_FILE = "trials.jsonl"


@dataclass(frozen=True)
class SweepSpec:
    """A sweep: the ``ambidex run`` arguments shared by every trial and the seeds.

    Attributes:
        run: the tree, the ``ambidex run`` options and the children's working directory.
        seeds: one trial per seed, in this order.
        out_dir: the sweep's directory (run directories, logs, tables), relative to ``run.cwd``
            or absolute.
        workers: trials run at once (>= 1).
        trial_timeout_s: wall-clock limit of each trial [s]; a trial over it is killed and is
            a ``crashed`` row (None: no limit).
        warm: fork each trial from the warm server (True) or start a fresh interpreter.
    """

    run: RunArguments
    seeds: tuple[int, ...]
    out_dir: Path
    workers: int = field(default_factory=lambda: default_workers())
    trial_timeout_s: float | None = None
    warm: bool = True

    def trials(self) -> list[TrialSpec]:
        """One :class:`TrialSpec` per seed (absolute paths: a Ray task may start elsewhere)."""
        cwd = Path(self.run.cwd).resolve()
        run = replace(self.run, cwd=str(cwd))
        out_dir = self.out_dir if self.out_dir.is_absolute() else cwd / self.out_dir
        return [
            TrialSpec(
                run,
                seed,
                run_dir=str(out_dir / "trials" / f"seed-{seed:04d}"),
                log_path=str(out_dir / "logs" / f"seed-{seed:04d}.log"),
                timeout_s=self.trial_timeout_s,
            )
            for seed in self.seeds
        ]

    def builds_world(self) -> bool:
        """Whether the trials build a world (a ``scene`` here or in the tree file).

        Raises:
            TreeLoadError: the tree does not load (``ambidex sweep`` checked it already).
        """
        if self.run.scene is not None:
            return True
        from executive.loader import load_tree

        tree = load_tree(Path(self.run.cwd) / self.run.tree, list(self.run.overrides))
        return tree.scene is not None


def default_workers() -> int:
    """One worker per core this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


_RANGE = re.compile(r"^\s*(\d+)\s*(?:-\s*(\d+)\s*)?$")


def parse_seeds(text: str) -> tuple[int, ...]:
    """Seeds from ``"1-100"``, ``"3"`` or ``"1-5,9,20-22"`` (inclusive ranges), in order.

    Raises:
        ConfigError: a malformed item, a range that runs backwards, a repeated seed, or more
            than ``MAX_SEEDS``; the message names the item.
    """
    seeds: list[int] = []
    for item in text.split(","):
        m = _RANGE.match(item)
        if m is None:
            raise ConfigError(
                f"--seeds: '{item.strip()}' is not a seed or a range (use e.g. 1-100 or 1,5,7-9)"
            )
        first = int(m.group(1))
        last = int(m.group(2)) if m.group(2) is not None else first
        if last < first:
            raise ConfigError(
                f"--seeds: range '{item.strip()}' runs backwards; write {last}-{first}"
            )
        if len(seeds) + last - first + 1 > MAX_SEEDS:
            raise ConfigError(f"--seeds: more than {MAX_SEEDS} trials in '{text}'")
        seeds.extend(range(first, last + 1))
    repeated = sorted(seed for seed, n in Counter(seeds).items() if n > 1)
    if repeated:
        raise ConfigError(f"--seeds: seed(s) {repeated[:5]} appear more than once in '{text}'")
    return tuple(seeds)


@dataclass
class SweepResult:
    """The rows of the trials that finished (by seed) and the seeds that did not."""

    rows: list[TrialRow]
    interrupted: list[int]

    @property
    def complete(self) -> bool:
        """Whether every trial finished."""
        return not self.interrupted


def run_sweep(
    spec: SweepSpec,
    ray: str | None = None,
    derive: RowDeriver | None = None,
    on_row: Callable[[TrialRow], None] | None = None,
) -> SweepResult:
    """Run every trial of ``spec`` and return their rows (also appended to ``trials.jsonl``).

    Args:
        spec: the sweep.
        ray: a Ray cluster address (``auto``, ``ray://HOST:PORT``) or ``local`` (a local Ray
            instance with ``spec.workers`` CPUs); None runs the trials here.
        derive: extra per-trial metrics from each run directory (runs in the worker).
        on_row: called with each row as its trial finishes (progress output).

    Raises:
        ConfigError: ``workers`` < 1, or ``ray`` is set and Ray is not installed.
    """
    if spec.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {spec.workers}")
    spec.out_dir.mkdir(parents=True, exist_ok=True)
    writer = _RowWriter(spec.out_dir / ROWS_FILE, on_row)
    trials = spec.trials()
    world = spec.builds_world() if spec.warm else True
    if ray is not None:
        from executive.sweep_ray import run_trials_ray

        done = run_trials_ray(trials, ray, spec.workers, writer.add, derive, spec.warm, world)
    else:
        done = _run_local(trials, spec.workers, writer.add, derive, spec.warm, world)
    rows = sorted(writer.rows, key=lambda r: r.seed)
    kept = [r for r in rows if r.outcome != "interrupted"]
    finished = {r.seed for r in kept}
    interrupted = [t.seed for t in trials if t.seed not in finished]
    if done and interrupted:  # cannot happen: every trial returns a row
        raise RuntimeError(f"sweep lost the rows of seeds {interrupted}")
    return SweepResult(kept, interrupted)


def _run_local(
    trials: Sequence[TrialSpec],
    workers: int,
    add: Callable[[TrialRow], None],
    derive: RowDeriver | None,
    warm: bool,
    world: bool,
) -> bool:
    """Run the trials on ``workers`` threads (each waits on its child); False if interrupted.

    ``warm``: fork them from the warm server (its imports first: ``world`` adds a world's).
    """
    stop = threading.Event()
    pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="sweep")
    pending: set[Future[TrialRow]] = set()
    try:
        run = run_trial
        if warm:
            from executive.sweep_warm import run_trial_warm, warm_up

            warm_up(world)  # the server's imports, before any trial's wall-time limit runs
            run = run_trial_warm
        pending = {pool.submit(run, t, stop, derive) for t in trials}
        while pending:
            finished, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            for future in finished:
                add(future.result())
        return True
    except KeyboardInterrupt:
        stop.set()
        for future in pending:
            future.cancel()
        for future in pending:
            if not future.cancelled():
                add(future.result())  # 'interrupted' rows (dropped), or ones that just ended
        return False
    finally:
        stop.set()
        pool.shutdown(wait=True, cancel_futures=True)


class _RowWriter:
    """Appends each finished row to ``trials.jsonl`` (flushed), keeps it, reports it."""

    def __init__(self, path: Path, on_row: Callable[[TrialRow], None] | None) -> None:
        self.path = path
        self.rows: list[TrialRow] = []
        self._on_row = on_row
        self._lock = threading.Lock()
        path.write_text("", encoding="utf-8")

    def add(self, row: TrialRow) -> None:
        with self._lock:
            self.rows.append(row)
            if row.outcome == "interrupted":
                return
            with self.path.open("a", encoding="utf-8") as f:
                f.write(json.dumps(row.to_dict(), allow_nan=False) + "\n")
        if self._on_row is not None:
            self._on_row(row)


def read_rows(out_dir: Path) -> list[TrialRow]:
    """The rows a sweep wrote to ``out_dir/trials.jsonl`` (finished trials), by seed."""
    rows = []
    for line in (out_dir / ROWS_FILE).read_text(encoding="utf-8").splitlines():
        if line.strip():
            rows.append(TrialRow.from_dict(json.loads(line)))
    return sorted(rows, key=lambda r: r.seed)
