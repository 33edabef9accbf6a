"""Runner: determinism, overrun accounting, halting, exit event, setup failures, the world."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from drivers.scenes import build_world
from executive.diagnostics import Problems
from executive.loader import load_tree
from executive.recorder import Recorder
from executive.runner import Outcome, Runner, RunOptions, SetupError
from executive.timeline import load_timeline


def _run_demo(repo: Path, run_dir: Path) -> dict:  # type: ignore[type-arg]
    tree = load_tree(repo / "trees/examples/operator_demo.yaml")
    problems = Problems()
    sources = load_timeline(repo / "trees/examples/timelines/operator_demo.yaml", 1, problems)
    assert not problems
    result = Runner(tree, None, sources, RunOptions(seed=1), Recorder(run_dir)).run()
    return result.summary()


def test_two_sim_runs_with_a_seed_give_identical_recordings(repo: Path, tmp_path: Path) -> None:
    first = _run_demo(repo, tmp_path / "a")
    second = _run_demo(repo, tmp_path / "b")
    assert first["outcome"] == second["outcome"] == "success"
    assert first["sim_time_s"] == second["sim_time_s"]
    for name in ("ticks.jsonl", "events.jsonl", "signals.jsonl", "tree.yaml", "nodes.json"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    assert len((tmp_path / "a" / "ticks.jsonl").read_text().splitlines()) > 5


def test_overruns_count_exactly_the_ticks_slower_than_the_period(
    write: Callable[[str, str], Path],
) -> None:
    tree = load_tree(write("t.yaml", "root:\n  test_busy: {busy_s: 0.02, every: 3}\n"))
    result = Runner(tree, options=RunOptions(rate_hz=100, max_time_s=0.295)).run()
    stats = result.tick_stats
    assert result.outcome is Outcome.MAX_TIME
    assert stats["ticks"] == 30
    assert stats["overruns"] == 10  # ticks 3, 6, ..., 30 of the leaf burn 20 ms of a 10 ms period
    assert stats["max_overrun_ms"] >= 9.0
    assert stats["duration_ms"]["max"] >= 20.0


def test_max_time_halts_the_tree_and_terminates_running_leaves(
    write: Callable[[str, str], Path], terminated: list[tuple[str, str]]
) -> None:
    tree = load_tree(
        write(
            "t.yaml",
            "root:\n  parallel:\n    children:\n      - test_probe: {name: left}\n"
            "      - test_probe: {name: right}\n",
        )
    )
    result = Runner(tree, options=RunOptions(max_time_s=0.05)).run()
    assert result.outcome is Outcome.MAX_TIME and result.exit_code == 1
    assert result.sim_time_s == pytest.approx(0.05)
    assert result.tick_stats["ticks"] == 6
    assert sorted(terminated) == [("left", "INVALID"), ("right", "INVALID")]
    assert result.root_status == "RUNNING"


def test_exit_event_halts_the_run_before_the_next_tick(
    write: Callable[[str, str], Path], terminated: list[tuple[str, str]], tmp_path: Path
) -> None:
    tree = load_tree(write("t.yaml", "exit_event: exit\nroot:\n  test_probe: {name: probe}\n"))
    problems = Problems()
    sources = load_timeline(write("tl.yaml", "events:\n  - {at: 0.1, event: exit}\n"), 0, problems)
    options = RunOptions(exit_event=tree.exit_event, max_time_s=5.0)
    result = Runner(tree, None, sources, options, Recorder(tmp_path / "run")).run()
    assert result.outcome is Outcome.EXIT_EVENT
    assert result.sim_time_s == pytest.approx(0.1)
    assert result.tick_stats["ticks"] == 10  # ticks at 0.00 .. 0.09; the exit arrives for 0.10
    assert terminated == [("probe", "INVALID")]


def test_a_leaf_that_needs_a_world_fails_setup_with_a_clear_message_and_no_tick(
    write: Callable[[str, str], Path],
) -> None:
    tree = load_tree(write("t.yaml", "root:\n  test_probe: {name: grasp, needs_world: true}\n"))
    runner = Runner(tree)
    with pytest.raises(SetupError, match=r"grasp: needs a world \(a scene\) to run; pass --scene"):
        runner.run()
    assert runner.tick_index == -1


def test_setup_timeout_names_the_node_that_hung(write: Callable[[str, str], Path]) -> None:
    tree = load_tree(
        write(
            "t.yaml",
            "root:\n  sequence:\n    children:\n      - success\n"
            "      - test_probe: {name: camera_setup, hang_s: 20}\n",
        )
    )
    options = RunOptions(setup_timeout_s=0.2)
    with pytest.raises(
        SetupError, match=r"setup of node 'camera_setup' did not finish within 0\.2 s"
    ):
        Runner(tree, options=options).run()


def test_the_world_advances_one_period_between_ticks(
    write: Callable[[str, str], Path], tmp_path: Path
) -> None:
    tree = load_tree(write("t.yaml", "root:\n  test_world_time\n"))
    world = build_world("dual_panda", 0, {})
    runner = Runner(tree, world, options=RunOptions(rate_hz=50, max_time_s=0.2))
    result = runner.run()
    samples = [s.value for s in runner.metrics.samples("times_s")]
    assert result.tick_stats["ticks"] == 11
    assert [round(bus_t, 9) for bus_t, _ in samples] == [round(k * 0.02, 9) for k in range(11)]
    assert all(abs(bus_t - world_t) < 1e-6 for bus_t, world_t in samples)


def test_wall_clock_paces_ticks_and_measures_jitter(write: Callable[[str, str], Path]) -> None:
    tree = load_tree(write("t.yaml", "root:\n  running\n"))
    result = Runner(tree, options=RunOptions(rate_hz=100, realtime=True, max_time_s=0.1)).run()
    assert result.tick_stats["ticks"] == 11
    assert result.wall_time_s >= 0.1  # pacing: tick k never starts before k * period
    assert result.tick_stats["jitter_ms"]["max"] >= 0.0


@pytest.mark.parametrize("name", ["hello", "operator_demo", "retry_timeout"])
def test_every_example_tree_runs_to_success(name: str, repo: Path, tmp_path: Path) -> None:
    tree = load_tree(repo / f"trees/examples/{name}.yaml")
    timeline = repo / f"trees/examples/timelines/{name}.yaml"
    problems = Problems()
    sources = load_timeline(timeline, 0, problems) if timeline.is_file() else []
    assert not problems
    options = RunOptions(max_time_s=30.0, exit_event=tree.exit_event)
    result = Runner(tree, None, sources, options, Recorder(tmp_path / name)).run()
    assert result.outcome is Outcome.SUCCESS, result.summary()
