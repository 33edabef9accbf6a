"""Run plots: signals and the status timeline drawn from a recorded run directory."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ambidex.errors import ExecutiveError
from executive.plots import read_signals, read_status_spans, write_run_plots


def _write_run(run_dir: Path) -> None:
    run_dir.mkdir()
    nodes = [
        {"id": 0, "name": "task", "type": "sequence"},
        {"id": 1, "name": "squeeze", "type": "squeeze_to_force"},
    ]
    (run_dir / "nodes.json").write_text(json.dumps(nodes))
    ticks = [
        {"tick": 0, "t": 0.0, "s": [[0, "RUNNING", ""], [1, "RUNNING", "closing"]]},
        {"tick": 5, "t": 0.05, "s": [[1, "SUCCESS", ""]]},
        {"tick": 9, "t": 0.09, "s": [[0, "FAILURE", ""]]},
    ]
    (run_dir / "ticks.jsonl").write_text("".join(json.dumps(t) + "\n" for t in ticks))
    signals = [{"t": 0.01 * k, "name": "squeeze.force_n", "value": 2.0 * k} for k in range(10)] + [
        {"t": 0.0, "name": "box_m", "value": [0.5, 0.0, 1.0]},
        {"t": 0.0, "name": "bb:/task/phase", "value": "squeeze"},
    ]
    lines = "".join(json.dumps(s) + "\n" for s in signals)
    (run_dir / "signals.jsonl").write_text(lines + '{"t": 0.1, "name": "cut')  # killed mid-line


def test_numeric_signals_are_read_and_text_signals_and_a_torn_last_line_are_skipped(
    tmp_path: Path,
) -> None:
    _write_run(tmp_path / "run")
    traces = {t.name: t for t in read_signals(tmp_path / "run")}
    assert set(traces) == {"squeeze.force_n", "box_m"}
    assert traces["squeeze.force_n"].values[-1] == [18.0]
    assert traces["box_m"].values == [[0.5, 0.0, 1.0]]


def test_status_spans_end_at_the_next_change_or_the_last_tick(tmp_path: Path) -> None:
    _write_run(tmp_path / "run")
    spans, end_s = read_status_spans(tmp_path / "run")
    assert end_s == pytest.approx(0.09)
    by_node = {(s.node_id, s.status): (s.start_s, s.end_s) for s in spans}
    assert by_node[(1, "RUNNING")] == pytest.approx((0.0, 0.05))
    assert by_node[(1, "SUCCESS")] == pytest.approx((0.05, 0.09))
    assert by_node[(0, "RUNNING")] == pytest.approx((0.0, 0.09))


def test_plots_are_written_as_png_files(tmp_path: Path) -> None:
    _write_run(tmp_path / "run")
    plots = write_run_plots(tmp_path / "run")
    for png in (plots.signals_png, plots.timeline_png):
        assert png is not None
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_directory_that_is_not_a_run_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(ExecutiveError, match="not a run directory"):
        write_run_plots(tmp_path)


def test_run_draws_the_plots_into_the_run_directory_unless_told_not_to(tmp_path: Path) -> None:
    from executive.cli import main

    tree = Path(__file__).resolve().parents[2] / "trees" / "examples" / "hello.yaml"
    assert main(["run", str(tree), "--record", str(tmp_path / "a"), "-q"]) == 0
    assert (tmp_path / "a" / "plots" / "timeline.png").read_bytes()[:4] == b"\x89PNG"
    assert main(["run", str(tree), "--record", str(tmp_path / "b"), "-q", "--no-plots"]) == 0
    assert not (tmp_path / "b" / "plots").exists()
    assert main(["replay", str(tmp_path / "b"), "--plots", "--no-history"]) == 0
    assert (tmp_path / "b" / "plots" / "timeline.png").exists()
