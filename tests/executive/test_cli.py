"""Every ``ambidex`` command through a subprocess: exit codes and output."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SCRIPT = Path(sys.executable).parent / "ambidex"
DEMO = REPO / "trees/examples/operator_demo.yaml"
DEMO_TIMELINE = REPO / "trees/examples/timelines/operator_demo.yaml"


def ambidex(*args: str | Path, cwd: Path = REPO) -> subprocess.CompletedProcess[str]:
    """Run the console script; 60 s is far above any command here."""
    return subprocess.run(
        [str(SCRIPT), *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=60
    )


def test_validate_prints_a_summary_and_exits_0() -> None:
    done = ambidex("validate", DEMO, "--set", "approach_s=2")
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"{DEMO}: ok: tree 'operator_demo', 37 nodes, 3 file(s)")
    assert "approach_s=2" in done.stdout


def test_validate_reports_every_problem_on_stderr_and_exits_2(
    write: Callable[[str, str], Path], tmp_path: Path
) -> None:
    write("bad.yaml", "root:\n  sequence:\n    children:\n      - wiat: {}\n      - wait: {}\n")
    done = ambidex("validate", "bad.yaml", cwd=tmp_path)
    assert done.returncode == 2
    assert done.stdout == ""
    assert done.stderr.splitlines() == [
        "bad.yaml:4:9: error: unknown node type 'wiat'; did you mean 'wait'?",
        "bad.yaml:5:9: error: missing required parameter 'duration_s' for 'wait'",
    ]


def test_show_draws_text_dot_and_svg(tmp_path: Path) -> None:
    text = ambidex("show", REPO / "trees/examples/retry_timeout.yaml")
    assert text.returncode == 0
    assert text.stdout.splitlines()[:3] == [
        "→ main [sequence] (memory=True)",
        "├── ◇ retry (attempts=3)",
        "│   └── • flaky [scripted] (statuses=['running', 'failure', …, eventually=None)",
    ]
    dot = ambidex("show", DEMO, "--format", "dot")
    assert dot.returncode == 0 and dot.stdout.startswith("digraph tree {")
    assert dot.stdout.count("->") == 36  # one edge per non-root node
    svg = ambidex("show", DEMO, "--format", "svg", "-o", tmp_path / "t.svg")
    assert svg.returncode == 0 and svg.stdout == ""
    assert "<svg" in (tmp_path / "t.svg").read_text()


def test_run_success_writes_summary_and_recording_then_show_and_replay_read_it(
    tmp_path: Path,
) -> None:
    run_dir, summary = tmp_path / "run", tmp_path / "out" / "summary.json"
    done = ambidex(
        "run", DEMO, "--events", DEMO_TIMELINE, "--record", run_dir, "--summary-json", summary
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1].startswith("success: root SUCCESS at 3.220 s sim")
    data = json.loads(summary.read_text())
    assert data["outcome"] == "success" and data["sim_time_s"] == pytest.approx(3.22)
    assert data["ticks"]["ticks"] == 323 and data["events_delivered"] == 4
    assert json.loads((run_dir / "summary.json").read_text())["outcome"] == "success"

    shown = ambidex("show", DEMO, "--run", run_dir, "--at", "1.2")
    assert shown.returncode == 0
    line = next(x for x in shown.stdout.splitlines() if "approach_resume" in x)
    assert "● RUNNING — waiting for 'resume'" in line

    replay = ambidex("replay", run_dir, "--at", "1.2")
    assert replay.returncode == 0
    out = replay.stdout.splitlines()
    assert any("event  pause from timeline" in x for x in out)
    assert "outcome: success" in out and "tree at t = 1.200 s:" in out
    assert any("approach_resume [wait_for_event]" in x and "● RUNNING" in x for x in out)


def test_run_exit_codes_for_failure_max_time_and_configuration_errors(
    write: Callable[[str, str], Path], tmp_path: Path
) -> None:
    failing = write("f.yaml", "root:\n  sequence: {children: [success, failure]}\n")
    done = ambidex("run", failing, "--record", tmp_path / "f", "-q")
    assert done.returncode == 1 and done.stdout.startswith("failure: root FAILURE")

    endless = write("e.yaml", "parameters:\n  d: 1.0\nroot:\n  wait: {duration_s: $d}\n")
    done = ambidex("run", endless, "--set", "d=9", "--max-time", "0.5", "--record", tmp_path / "e")
    assert done.returncode == 1 and "max_time: root RUNNING at 0.500 s sim" in done.stdout
    done = ambidex("run", endless, "--set", "d=0.2", "--record", tmp_path / "e2", "-q")
    assert done.returncode == 0 and "at 0.200 s sim" in done.stdout

    done = ambidex("run", endless, "--scene", "no_such_scene", "--record", tmp_path / "x")
    assert done.returncode == 2
    assert done.stderr.startswith("ambidex: error: unknown scene 'no_such_scene'; known scenes:")
    done = ambidex("run", endless, "--set", "d=soon")
    assert done.returncode == 2
    assert "--set:1:3: error: parameter 'd' expects a number" in done.stderr


def test_nodes_lists_every_type_with_parameters_units_and_defaults() -> None:
    done = ambidex("nodes", "wait", "retry")
    assert done.returncode == 0
    assert done.stdout.splitlines() == [
        "wait  [core, leaf]  Run for ``duration_s`` seconds of the run's clock, then succeed.",
        "    duration_s: float = required  (>=0)  — how long to wait [s, run clock]",
        "retry  [core, decorator, 1 child]  Re-run the child after a failure, up to N attempts.",
        "    attempts: int = required  (>=1)  — attempts before failing (1 = no retry) [-]",
    ]
    listing = json.loads(ambidex("nodes", "--format", "json").stdout)
    assert {"sequence", "eternal_guard", "wait_for_event"} <= {n["type"] for n in listing}
    unknown = ambidex("nodes", "wiat")
    assert unknown.returncode == 2 and "did you mean 'wait'?" in unknown.stderr


def test_sigint_halts_a_run_and_leaves_a_complete_recording(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    tree = tmp_path / "t.yaml"
    tree.write_text(
        "root:\n  parallel:\n    children:\n      - running: {name: servo}\n"
        "      - wait_for_event: {name: operator, event: never}\n"
    )
    proc = subprocess.Popen(
        [str(SCRIPT), "run", str(tree), "--record", str(run_dir)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    assert proc.stdout is not None
    started = proc.stdout.readline()  # printed after the first tick
    assert "recording in" in started, proc.stderr.read() if proc.stderr else ""
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 1, err
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["outcome"] == "interrupted" and summary["halted"] is True
    lines = [json.loads(x) for x in (run_dir / "ticks.jsonl").read_text().splitlines()]
    assert lines[0]["tick"] == 0
    assert lines[-1]["halt"] is True
    assert sorted(s for _, s, _ in lines[-1]["s"]) == ["INVALID"] * 3
    assert summary["ticks"]["ticks"] == lines[-1]["tick"] + 1
    assert "interrupted: root RUNNING" in out


def test_a_command_line_builds_only_its_command_s_options_and_help_lists_every_command() -> None:
    """``main`` parses with the invoked command's sub-parser alone: the other commands' options
    import zenoh, cryptography and the certificates module (~0.05 s of CPU a run does not
    need); ``ambidex --help`` still lists every command."""
    code = (
        "import sys\n"
        "from executive import cli\n"
        "args = cli._parser('nodes').parse_args(['nodes', '--format', 'json'])\n"
        "assert args.command == 'nodes' and args.format == 'json', args\n"
        "for m in ('executive.certs_cli', 'executive.serve_cli', 'executive.sweep_cli', 'zenoh'):\n"
        "    assert m not in sys.modules, m\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    helped = ambidex("--help")
    assert helped.returncode == 0, helped.stderr
    for command in ("validate", "run", "certs", "serve", "sweep", "view", "operator"):
        assert command in helped.stdout
