"""How fast a running tree notices that its world process died (SIGKILL) or froze (SIGSTOP).

Each trial serves a world (``ambidex serve SCENE``, its own process, lock-step) on a free
loopback port, connects the executive's remote world to it in this process and runs a tree
(a long ``wait`` with a fallback that waits for ``driver_lost``) with the runner. Once the tree
has ticked ``KILL_AFTER_TICKS`` times the world process is signalled; every span is measured
from the signal on ``time.monotonic`` [ms]:

- ``exit_ms`` (SIGKILL only): until the kernel has ended the world process (its pidfd became
  readable; a thread blocked on it stamps the time). The kernel frees the process's memory
  before it closes its sockets, so nothing of the death reaches the network before this.
  ``exit_cpu_ms`` is the CPU the dying process used for it (``wait4`` rusage minus the
  threads' ``schedstat`` before the signal).
- ``token_ms``: until zenoh withdrew the world's liveliness token here (the watcher's callback,
  ``LivelinessWatcher.lost_since``).
- ``detect_ms``: until the runner's driver guard saw the loss (``DriverLoss.seen_s``), the
  figure of issue 10 (SIGKILL <= 100 ms, SIGSTOP <= 1000 ms: the world's zenoh lease
  ``drivers.zenoh.liveliness.LEASE_S``).
- ``failed_ms``: until the end of the tick on which the running leaf returned FAILURE.
- ``after_token_ms``: ``detect_ms - token_ms``, from the watcher's callback to the guard (both
  stamped in this process: the executive's own share, exactly).
- ``after_exit_ms`` (SIGKILL only): ``detect_ms - exit_ms``, the executive's share with zenoh's
  (the exit stamp waits for its thread to be scheduled, so under load it can come after the
  token's callback and this span reads below zero).

Prints one JSON line per signal with the maximum and median of each span::

    {"bench": "zenoh_loop", "kill": "SIGKILL", "detect_ms_max": ..., "trials": 10, ...}

``bench/zenoh_loop.py`` prints the transport figures; this script prints the liveliness ones
with the same ``"bench"`` name so both land in one table. Run:
``MUJOCO_GL=osmesa .venv/bin/python bench/zenoh_liveliness.py [--trials 10] [--stop-trials 3]``.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from executive.loader import load_tree
from executive.runner import Outcome, Runner, RunOptions
from executive.serve_cli import connect_remote
from tests.zenoh.processes import ExitWatch, serve

KILL_AFTER_TICKS = 50

SPANS = (
    "exit_ms", "exit_cpu_ms", "token_ms", "detect_ms", "failed_ms", "after_token_ms",
    "after_exit_ms",
)  # fmt: skip

TREE = """
root:
  selector:
    name: task_or_fallback
    memory: true
    children:
      - wait: {name: task, duration_s: 100000}
      - wait_for_event: {name: fallback, event: driver_lost}
"""


def trial(scene: str, sig: signal.Signals, tree_file: Path, k: int) -> dict[str, float]:
    """One world served, one tree run, one signal: the spans of the module docstring [ms]."""
    served = serve(scene, 1, f"bench{k}")
    watch: ExitWatch | None = None
    try:
        watch = ExitWatch(served.process)
        world = connect_remote(f"zenoh:{served.name}", [served.endpoint], None)
        runner = Runner(load_tree(tree_file), world, (), RunOptions(max_time_s=10_000.0))
        sent: list[float] = []
        failed: list[float] = []

        def signal_world(r: Runner) -> None:
            if r.tick_index == KILL_AFTER_TICKS:
                sent.append(watch.signal(sig))
            elif r.guard is not None and r.guard.lost:
                if not failed:
                    failed.append(time.monotonic())  # the task leaf's FAILURE tick
                if sig is signal.SIGSTOP:
                    watch.kill()  # else zenoh's close waits ~10 s on the frozen world's socket

        runner.on_tick = signal_world
        result = runner.run()
        loss = runner.guard.loss if runner.guard is not None else None
        if result.outcome is not Outcome.SUCCESS or loss is None or not sent or not failed:
            raise RuntimeError(f"trial {k} ({sig.name}): {result.outcome}, loss {loss}")
    finally:
        if watch is not None:
            watch.reap()
        served.background.stop()
    sent_s = sent[0]
    spans = {
        "token_ms": (loss.seen_s - loss.detect_ms / 1000.0 - sent_s) * 1000.0,
        "detect_ms": (loss.seen_s - sent_s) * 1000.0,
        "failed_ms": (failed[0] - sent_s) * 1000.0,
        "after_token_ms": loss.detect_ms,
    }
    exit_cpu_ms = watch.exit_cpu_ms()
    if watch.killed and watch.exited_s is not None and exit_cpu_ms is not None:
        spans["exit_ms"] = (watch.exited_s - sent_s) * 1000.0
        spans["exit_cpu_ms"] = exit_cpu_ms
        spans["after_exit_ms"] = spans["detect_ms"] - spans["exit_ms"]
    return spans


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="dual_panda")
    parser.add_argument("--trials", type=int, default=10, help="SIGKILL trials")
    parser.add_argument("--stop-trials", type=int, default=3, help="SIGSTOP trials")
    parser.add_argument("--each", action="store_true", help="print every trial's spans too")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tree_file = Path(tmp) / "tree.yaml"
        tree_file.write_text(TREE, encoding="utf-8")
        k = 0
        for sig, trials in ((signal.SIGKILL, args.trials), (signal.SIGSTOP, args.stop_trials)):
            if trials <= 0:
                continue
            rows = []
            for _ in range(trials):
                rows.append(trial(args.scene, sig, tree_file, k))
                k += 1
                if args.each:
                    print(json.dumps({"trial": k, **{s: round(v, 2) for s, v in rows[-1].items()}}))
            figure: dict[str, object] = {"bench": "zenoh_loop", "kill": sig.name}
            for span in SPANS:
                values = [row[span] for row in rows if span in row]
                if values:
                    stem = span.removesuffix("_ms")
                    figure[f"{stem}_ms_max"] = round(max(values), 2)
                    figure[f"{stem}_ms_median"] = round(statistics.median(values), 2)
            figure.update(trials=trials, scene=args.scene, load_1min=round(os.getloadavg()[0], 1))
            print(json.dumps(figure), flush=True)


if __name__ == "__main__":
    main()
