"""The run arguments a sweep gives every trial: one record, carried unchanged into each trial."""

from __future__ import annotations

from pathlib import Path

from executive.run_arguments import RunArguments
from executive.sweep import SweepSpec


def test_every_run_argument_reaches_the_trials_command_line_in_cli_spelling() -> None:
    run = RunArguments(
        "t.yaml", scene="table", events="ev.yaml", overrides=("a=1", "b=2"),
        scene_options=("seed_objects=false",), max_time_s=12.5, rate_hz=50.0,
    )  # fmt: skip
    assert run.cli_options() == [
        "--scene", "table", "--events", "ev.yaml", "--set", "a=1", "--set", "b=2",
        "--scene-option", "seed_objects=false", "--max-time", "12.5", "--rate", "50",
    ]  # fmt: skip
    assert RunArguments("t.yaml").cli_options() == []


def test_a_sweeps_trials_share_its_run_arguments_with_the_working_directory_made_absolute(
    tmp_path: Path,
) -> None:
    run = RunArguments("t.yaml", events="ev.yaml", max_time_s=3.0, cwd=str(tmp_path))
    spec = SweepSpec(run, seeds=(2, 11), out_dir=Path("out"), workers=1, trial_timeout_s=9.0)
    trials = spec.trials()
    assert [t.seed for t in trials] == [2, 11]
    assert {t.run for t in trials} == {run}  # cwd is already absolute: the same record
    assert trials[1].run_dir == str(tmp_path / "out" / "trials" / "seed-0011")
    assert trials[1].log_path == str(tmp_path / "out" / "logs" / "seed-0011.log")
    assert trials[0].timeout_s == 9.0
    assert trials[0].cli_args() == [
        "run", "t.yaml", "--seed", "2", "--record", trials[0].run_dir, "--no-plots", "-q",
        "--events", "ev.yaml", "--max-time", "3",
    ]  # fmt: skip
    relative = SweepSpec(RunArguments("t.yaml"), seeds=(1,), out_dir=tmp_path, workers=1)
    assert Path(relative.trials()[0].run.cwd).is_absolute()
