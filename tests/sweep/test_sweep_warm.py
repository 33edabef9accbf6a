"""Warm trials (forked from the sweep's warm server) against fresh ``ambidex run`` processes.

The trees tick 0.2 s of simulated time without a world, so the server imports only the core
modules (a few seconds once per test process); each forked trial then starts in milliseconds.
"""

from __future__ import annotations

import gc
import multiprocessing
import multiprocessing.connection
import os
import threading
import time
from pathlib import Path

import pytest

from executive.run_arguments import RunArguments
from executive.sweep_trial import TrialRow, TrialSpec, run_trial
from executive.sweep_warm import (
    FREEZE_MODULE,
    run_trial_warm,
    server_pid,
    server_threads,
    warm_modules,
    warm_up,
)

TREES = Path(__file__).parent / "trees"
DOOR = TREES / "door_closed.yaml"
HELLO = Path(__file__).parents[2] / "trees" / "examples" / "hello.yaml"
TRIAL_LIMIT_S = 120.0
"""Wall-clock limit of every trial here: a hung child is killed, the test fails, nothing is left."""


@pytest.fixture(scope="module")
def server() -> int:
    """The warm server of this test process (world-less: core modules only); its pid."""
    return warm_up(world=False, timeout_s=300.0)


def _spec(
    tmp_path: Path, name: str, tree: Path, seed: int, timeout_s: float,
    overrides: tuple[str, ...] = (),
) -> TrialSpec:  # fmt: skip
    return TrialSpec(
        RunArguments(str(tree), overrides=overrides), seed=seed,
        run_dir=str(tmp_path / name / "run"), log_path=str(tmp_path / name / "log"),
        timeout_s=timeout_s,
    )  # fmt: skip


def _same(row: TrialRow) -> tuple[object, ...]:
    """What a trial did, without where and how fast."""
    return (row.seed, row.outcome, row.exit_code, row.sim_time_s, row.cause, row.metrics)


def test_a_warm_trial_has_the_row_and_the_recording_of_a_fresh_process(
    tmp_path: Path, server: int
) -> None:
    cold = run_trial(_spec(tmp_path, "cold", DOOR, 7, timeout_s=TRIAL_LIMIT_S))
    warm = run_trial_warm(_spec(tmp_path, "warm", DOOR, 7, timeout_s=TRIAL_LIMIT_S))
    assert warm.outcome == "failure" and "door_open: '/door/open' is not set" in warm.cause
    assert _same(warm) == _same(cold)
    ticks = [(Path(r.run_dir) / "ticks.jsonl").read_bytes() for r in (cold, warm)]
    assert ticks[0] == ticks[1] and ticks[0]  # same seed, same ticks
    assert "failure: root FAILURE at 0.200 s sim" in Path(tmp_path / "warm" / "log").read_text()
    # the fresh process imported everything; the forked one started with it imported
    assert cold.cpu_s is not None and warm.cpu_s is not None and warm.cpu_s < cold.cpu_s
    assert server_pid() == server and server_threads(server) == 1  # forks from a single thread


def test_a_hanging_trial_is_killed_with_its_group_and_the_server_forks_the_next(
    tmp_path: Path, server: int
) -> None:
    hung = run_trial_warm(
        _spec(tmp_path, "hung", HELLO, 4, overrides=("wait_s=1000000",), timeout_s=2.0)
    )
    assert hung.outcome == "crashed" and hung.exit_code < 0
    assert hung.cause.startswith("killed after the trial's wall-time limit of 2 s")
    broken = run_trial_warm(
        _spec(tmp_path, "broken", TREES / "no_such_tree.yaml", 5, timeout_s=TRIAL_LIMIT_S)
    )
    assert (broken.outcome, broken.exit_code) == ("config_error", 2)
    assert "exit 2 (configuration error, nothing ran)" in broken.cause
    assert "no_such_tree.yaml" in broken.cause  # the log's last lines say what was wrong
    after = run_trial_warm(_spec(tmp_path, "after", DOOR, 6, timeout_s=TRIAL_LIMIT_S))
    assert after.outcome == "failure" and after.sim_time_s == pytest.approx(0.2)
    assert server_pid() == server  # neither the kill nor the exit 2 took the server down


def test_stopping_a_warm_trial_halts_it_and_keeps_its_recording(
    tmp_path: Path, server: int
) -> None:
    stop = threading.Event()
    spec = _spec(tmp_path, "stopped", HELLO, 8, overrides=("wait_s=1000000",),
                 timeout_s=TRIAL_LIMIT_S)  # fmt: skip
    rows: list[TrialRow] = []
    worker = threading.Thread(target=lambda: rows.append(run_trial_warm(spec, stop)))
    worker.start()
    deadline = time.monotonic() + 60.0
    while not (Path(spec.run_dir) / "ticks.jsonl").is_file() and time.monotonic() < deadline:
        time.sleep(0.05)  # until the run has started ticking
    stop.set()
    worker.join(TRIAL_LIMIT_S)
    assert not worker.is_alive() and rows
    row = rows[0]
    assert row.outcome == "interrupted" and row.exit_code == 1  # halted, not killed
    assert (Path(row.run_dir) / "summary.json").is_file()
    os.kill(server, 0)  # the server lives on (raises if it died)
    assert server_pid() == server


def _send_frozen(report: multiprocessing.connection.Connection) -> None:
    """A forked child's first statement: how many objects it inherited frozen."""
    report.send(gc.get_freeze_count())
    report.close()


def test_a_forked_child_inherits_the_servers_imports_frozen(server: int) -> None:
    """The server's last import freezes its heap, so a trial's collections never traverse (and
    copy) the inherited objects; the server imports what every run's parser imports too."""
    names = warm_modules(world=False)
    assert names[-1] == FREEZE_MODULE and names.count(FREEZE_MODULE) == 1
    assert {"drivers.zenoh.link", "executive.operator_publish_cli"} <= set(names)
    ctx = multiprocessing.get_context("forkserver")  # the server the fixture started
    receive, send = ctx.Pipe(duplex=False)
    child = ctx.Process(target=_send_frozen, args=(send,), name="ambidex-freeze-probe")
    child.start()
    send.close()
    try:
        assert receive.poll(TRIAL_LIMIT_S), "the forked child reported nothing"
        frozen = receive.recv()
    finally:
        receive.close()
        child.join(TRIAL_LIMIT_S)
    assert frozen > 100_000, frozen  # the imported modules' objects (a bare interpreter: ~0)
    assert child.exitcode == 0 and server_pid() == server
