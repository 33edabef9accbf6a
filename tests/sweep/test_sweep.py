"""Real sweeps of small trees: tables with failure causes, a killed trial, Ctrl-C, Ray.

Each trial is a real ``ambidex run`` child (forked from the warm server, or a fresh process:
several seconds of start-up on a loaded machine), so the sweeps here are 1-3 trials of trees
that tick for 0.2 s of simulated time.
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import pytest

from ambidex.errors import ConfigError
from executive.cli import main
from executive.run_arguments import RunArguments
from executive.sweep import SweepSpec, parse_seeds, read_rows, run_sweep
from executive.sweep_ray import LOCAL_START_ENV
from executive.sweep_table import write_tables
from executive.sweep_trial import TrialRow, TrialSpec, run_trial

TREES = Path(__file__).parent / "trees"
DOOR = TREES / "door_closed.yaml"
HELLO = Path(__file__).parents[2] / "trees" / "examples" / "hello.yaml"
TRIAL_LIMIT_S = 120.0
"""Wall-clock limit of every trial here: a hung child is killed, the test fails, nothing is left."""
RAY_START_S = 120
"""How long the local Ray instance may take to start and register its node, agents and workers
[s] (Ray's defaults: 60, 30 and 60). Not longer: when the raylet dies at start (below) Ray waits
this long before it says so."""


def test_seed_lists_parse_ranges_and_refuse_typos() -> None:
    assert parse_seeds("1-3,7,9-10") == (1, 2, 3, 7, 9, 10)
    assert parse_seeds("5") == (5,)
    with pytest.raises(ConfigError, match="runs backwards"):
        parse_seeds("9-2")
    with pytest.raises(ConfigError, match="more than once"):
        parse_seeds("1-3,2")
    with pytest.raises(ConfigError, match="not a seed or a range"):
        parse_seeds("1..3")


def test_sweep_cli_runs_trials_on_two_workers_and_tables_each_failure_with_its_cause(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "sweep"
    code = main(
        ["sweep", str(DOOR), "--seeds", "1-3", "--workers", "2", "--out", str(out),
         "--trial-timeout", str(TRIAL_LIMIT_S)]
    )  # fmt: skip
    assert code == 1  # trials failed (the sweep itself ran)
    assert "0/3 succeeded" in capsys.readouterr().out
    rows = read_rows(out)
    assert [r.seed for r in rows] == [1, 2, 3]
    cause = "/task_or_give_up/task/door_open: '/door/open' is not set"
    for r in rows:
        assert (r.outcome, r.exit_code) == ("failure", 1)
        assert r.cause == f"at 0.20 s {cause}"
        assert r.sim_time_s == pytest.approx(0.2)
        assert (Path(r.run_dir) / "summary.json").is_file()
    with (out / "trials.csv").open() as f:
        table = list(csv.DictReader(f))
    assert [t["seed"] for t in table] == ["1", "2", "3"] and cause in table[0]["cause"]
    agg = json.loads((out / "aggregate.json").read_text())
    assert agg["success"]["successes"] == 0 and agg["success"]["ci95"][1] == pytest.approx(
        0.5615, abs=1e-3
    )  # Wilson 95 % of 0/3
    assert [f["seed"] for f in agg["failures"]] == [1, 2, 3]
    md = (out / "sweep.md").read_text()
    assert "**0/3 succeeded**" in md and f"seed 2: **failure** — at 0.20 s {cause}" in md
    # an earlier sweep is not overwritten by accident (exit 2, nothing ran)
    assert main(["sweep", str(DOOR), "--seeds", "1", "--out", str(out)]) == 2


def test_a_killed_trial_is_a_crashed_row_with_its_cause(tmp_path: Path) -> None:
    spec = TrialSpec(
        RunArguments(str(HELLO), overrides=("wait_s=1000000",)), seed=4,
        run_dir=str(tmp_path / "run"), log_path=str(tmp_path / "log"),
        timeout_s=1.0,  # killed before it ends
    )  # fmt: skip
    row = run_trial(spec)
    assert row.outcome == "crashed" and row.exit_code < 0
    assert row.cause.startswith("killed after the trial's wall-time limit of 1 s")
    agg = write_tables(tmp_path, [row])
    assert agg.failures == [(4, "crashed", row.cause)]


def test_ctrl_c_keeps_the_rows_of_finished_trials_and_names_the_rest(tmp_path: Path) -> None:
    spec = SweepSpec(
        RunArguments(str(HELLO), overrides=("wait_s=0.1",)), seeds=(1, 2, 3), out_dir=tmp_path,
        workers=1, trial_timeout_s=TRIAL_LIMIT_S,
    )  # fmt: skip

    pressed: list[int] = []

    def interrupt(row: TrialRow) -> None:
        if not pressed:  # as one Ctrl-C would, once the first trial has finished
            pressed.append(row.seed)
            raise KeyboardInterrupt

    result = run_sweep(spec, on_row=interrupt)
    # seed 2 was running when Ctrl-C came: a forked trial of 0.1 s may finish before the SIGINT
    # reaches it (then its row is kept), or end interrupted; seed 3 had not started
    kept = [r.seed for r in result.rows]
    assert kept[0] == 1 and all(r.outcome == "success" for r in result.rows)
    assert kept in ([1], [1, 2]) and result.interrupted == [s for s in (1, 2, 3) if s not in kept]
    assert 3 in result.interrupted
    assert [r.seed for r in read_rows(tmp_path)] == kept  # on disk as well


def test_ray_backend_runs_the_same_trials_on_a_local_instance(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    ray = pytest.importorskip("ray", reason="the ray package is not installed")
    # a loaded 2-core machine starts the raylet, its agents and workers slower than Ray's
    # default waits allow: the limits of `--ray local`
    for name in LOCAL_START_ENV:
        monkeypatch.setenv(name, str(RAY_START_S * (1000 if name.endswith("_ms") else 1)))
    try:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    except Exception as e:  # Ray's own start-up, before any of our code runs
        ray.shutdown()  # the processes it did start
        if "timed out during startup" not in str(e):
            raise
        pytest.skip(  # seen at load > ~20 on 2 cores: raylet.out says "Timed out waiting for
            # file .../metrics_agent_port_..." in NodeManager::WaitForDashboardAgentPorts
            f"Ray's local node did not start at load {os.getloadavg()[0]:.0f} on "
            f"{os.cpu_count()} cores: its raylet waits a fixed 15 s for the dashboard agent's "
            f"port file and exits (ray-project/ray#65983, not configurable in Ray 2.60): {e}"
        )
    try:
        spec = SweepSpec(
            RunArguments(str(DOOR)), seeds=(5, 6), out_dir=tmp_path, workers=2,
            trial_timeout_s=TRIAL_LIMIT_S,
        )  # fmt: skip
        result = run_sweep(spec, ray="local")
    finally:
        ray.shutdown()
    assert [r.seed for r in result.rows] == [5, 6]
    for r in result.rows:
        assert r.outcome == "failure" and "door_open: '/door/open' is not set" in r.cause
        assert Path(r.run_dir).is_dir()
