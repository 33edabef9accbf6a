"""``ambidex sweep``: run a tree over many seeds in parallel and tabulate the trials.

::

    ambidex sweep trees/system_b/pick_large_box.yaml --seeds 1-100 \\
        --events trees/system_b/events.yaml --out runs/sweep-b
    ambidex sweep TREE --seeds 1-20 --ray local        # the same trials as Ray tasks

Each trial is forked from a warm server that imported the heavy modules once
(``executive.sweep_warm``); ``--cold`` starts a fresh ``ambidex run`` process per trial instead.
Ctrl-C or SIGTERM halts the running trials (each completes its recording) and writes the
tables of the trials that had finished. Exit codes: 0 every trial succeeded; 1 a trial did not
(failed, crashed, timed out) or the sweep was interrupted (the finished trials' rows are kept);
2 a configuration error (nothing ran).
"""

from __future__ import annotations

import argparse
import contextlib
import shutil
import signal
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from types import FrameType
from typing import Any

from ambidex.errors import ConfigError

OUTPUT_ENTRIES = (
    "trials", "logs", "trials.jsonl", "trials.csv", "aggregate.json", "sweep.md",
)  # fmt: skip
"""What a sweep writes into its directory (``--overwrite`` removes these, nothing else)."""


def add_sweep_parser(sub: Any) -> None:
    """Register ``sweep`` on the ``ambidex`` subcommand parser."""
    p = sub.add_parser("sweep", help="run a tree over many seeds in parallel; tables of trials")
    p.add_argument("tree", type=Path, help="tree file (YAML)")
    p.add_argument("--seeds", default="1-10", help="seeds: 1-100, 7 or 1-5,9 (default 1-10)")
    p.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="NAME=VALUE",
        help="override a tree parameter in every trial (VALUE is YAML); repeatable",
    )  # fmt: skip
    p.add_argument("--scene", help="scene (default: the tree's scene:)")
    p.add_argument("--scene-option", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--events", type=Path, metavar="TIMELINE", help="operator timeline file")
    p.add_argument("--max-time", type=float, metavar="SECONDS", help="each trial halts after [s]")
    p.add_argument("--rate", type=float, metavar="HZ", help="tick rate [Hz]")
    p.add_argument(
        "--workers", type=int, metavar="N", help="trials at once (default: one per core)"
    )
    p.add_argument(
        "--cold", action="store_true",
        help="start each trial as a fresh process (seconds of imports each) instead of forking "
        "it from a warm server that imported the modules once",
    )  # fmt: skip
    p.add_argument(
        "--ray", metavar="ADDRESS",
        help="run the trials as Ray tasks: 'local' (a local instance) or a cluster address",
    )  # fmt: skip
    p.add_argument("--out", type=Path, metavar="DIR", help="sweep directory (default runs/...)")
    p.add_argument(
        "--trial-timeout", type=float, metavar="SECONDS",
        help="wall-clock limit of each trial; a trial over it is killed and listed [s]",
    )  # fmt: skip
    p.add_argument("--overwrite", action="store_true", help="replace an earlier sweep in --out")
    p.add_argument("-q", "--quiet", action="store_true", help="print only the result line")


def run_sweep_command(args: argparse.Namespace) -> int:
    """Handler of ``ambidex sweep``; exit code."""
    from executive.loader import load_tree
    from executive.run_arguments import RunArguments
    from executive.sweep import SweepSpec, default_workers, parse_seeds, run_sweep
    from executive.sweep_table import write_tables
    from executive.sweep_truth import derive_truth_metrics

    seeds = parse_seeds(args.seeds)
    for value, flag in ((args.max_time, "--max-time"), (args.trial_timeout, "--trial-timeout")):
        if value is not None and not value > 0:
            raise ConfigError(f"{flag} must be > 0 s, got {value}")
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {args.workers}")
    if args.events is not None and not args.events.is_file():
        raise ConfigError(f"--events: no such timeline file '{args.events}'")
    tree = load_tree(args.tree, args.overrides)  # a bad tree is exit 2 before any trial
    out = args.out or Path("runs") / f"sweep-{tree.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    _prepare_out(out, args.overwrite)
    run = RunArguments(
        tree=str(args.tree),
        scene=args.scene,
        events=None if args.events is None else str(args.events),
        overrides=tuple(args.overrides),
        scene_options=tuple(args.scene_option),
        max_time_s=args.max_time,
        rate_hz=args.rate,
    )
    spec = SweepSpec(
        run,
        seeds=seeds,
        out_dir=out,
        workers=args.workers or default_workers(),
        trial_timeout_s=args.trial_timeout,
        warm=not args.cold,
    )
    if not args.quiet:
        where = f"Ray ({args.ray})" if args.ray else f"{spec.workers} worker(s)"
        where += ", fresh process per trial" if args.cold else ", trials forked from a warm server"
        print(f"sweep '{tree.name}': {len(seeds)} trial(s) on {where}; in {out}", flush=True)
    start = time.perf_counter()
    count = [0]

    def progress(row: Any) -> None:
        count[0] += 1
        if not args.quiet:
            rtf = "" if row.realtime_factor is None else f", {row.realtime_factor:.2f}x real time"
            rtf += "" if row.cpu_s is None else f", {row.cpu_s:.1f} CPU-s"
            why = f" — {row.cause}" if row.cause else ""
            print(
                f"[{count[0]}/{len(seeds)}] seed {row.seed}: {row.outcome} "
                f"({row.sim_time_s:.2f} s sim{rtf}){why}",
                flush=True,
            )

    interrupted = False
    try:
        with _sigterm_as_interrupt():
            result = run_sweep(spec, ray=args.ray, derive=derive_truth_metrics, on_row=progress)
    except KeyboardInterrupt:  # a second Ctrl-C while the children were being stopped
        from executive.sweep import read_rows

        interrupted = True
        rows = read_rows(out)
        missing = sorted(set(seeds) - {r.seed for r in rows})
    else:
        rows, missing = result.rows, result.interrupted
        interrupted = bool(missing)
    agg = write_tables(out, rows, missing, title=f"sweep of {tree.name} ({args.tree})")
    wall = time.perf_counter() - start
    s = agg.success
    ok = "no trial finished" if s is None else (
        f"{s.successes}/{s.trials} succeeded (95 % Wilson {100 * s.ci95[0]:.1f}-"
        f"{100 * s.ci95[1]:.1f} %)"
    )  # fmt: skip
    cut = f", {len(missing)} interrupted" if missing else ""
    print(f"sweep: {ok}{cut} in {wall:.1f} s wall; tables in {out}/sweep.md", flush=True)
    if interrupted:
        return 1
    return 0 if s is not None and s.successes == s.trials else 1


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM stops the sweep as Ctrl-C does (the trials are halted, finished rows kept)."""

    def interrupt(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, interrupt)
    except ValueError:  # not the main thread: leave SIGTERM alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _prepare_out(out: Path, overwrite: bool) -> None:
    """Refuse a directory holding an earlier sweep unless ``overwrite`` (then remove its files)."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out: '{out}' exists and is not a directory")
    if not out.exists():
        try:
            out.mkdir(parents=True)
        except OSError as e:
            raise ConfigError(f"--out: cannot create '{out}': {e.strerror}") from e
        return
    earlier = [out / name for name in OUTPUT_ENTRIES if (out / name).exists()]
    if earlier and not overwrite:
        raise ConfigError(
            f"--out: '{out}' holds an earlier sweep ({earlier[0].name}); "
            "choose another --out or pass --overwrite"
        )
    for path in earlier:
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink()


if __name__ == "__main__":  # pragma: no cover - the console script is `ambidex sweep`
    sys.exit("use: ambidex sweep TREE --seeds 1-10")
