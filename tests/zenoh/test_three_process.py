"""Three processes, all with ``--security``: a world, an executive and an operator, as in README.

``ambidex certs DIR --operator demo``; ``ambidex serve torso_dual_arm --name a --security DIR``;
``ambidex operator timeline trees/system_a/operator_demo.yaml --publish demo --security DIR
--wait-executive ...`` (paced on the wall clock); ``ambidex run trees/system_a/box_task.yaml
--world zenoh:a --events zenoh:demo --security DIR`` (lock-step). The run must record exactly
what the same tree, seed and timeline record in one process: the operator's watermarks let the
lock-step run deliver every decoded gesture and box-pose command at the tick of its time. The
run is cut with
``--max-time`` (the start gesture at 0.77 s, the box localised from the wrist cameras, the
visual servo under way), which on a loaded 2-core machine takes 20-40 s per run; the full runs
of systems A, B and C were done by hand (README, "Three processes").

Every process runs on 127.0.0.1 and is stopped by the context managers of
``tests/zenoh/processes.py``, also on failure (terminate, then kill); every wait has a timeout.
"""

from __future__ import annotations

import json
from pathlib import Path

from executive.cli import main as ambidex
from tests.zenoh.processes import REPO, START_TIMEOUT_S, operator_process, secured_world

TREE = "trees/system_a/box_task.yaml"
TIMELINE = "trees/system_a/operator_demo.yaml"
SEED = 1
MAX_TIME_S = 2.0
"""Run time each run is cut at [s]: start gesture, box localised, visual servo started."""


def _recorded(path: Path) -> bytes:
    """A recording file's bytes (the ``truth/...`` signals included: the served world sends
    its true object poses with every step)."""
    return path.read_bytes()


def _first_difference(a: bytes, b: bytes) -> str:
    for k, (x, y) in enumerate(zip(a.splitlines(), b.splitlines(), strict=False)):
        if x != y:
            return f"from line {k + 1}: {x[:200]!r} vs {y[:200]!r}"
    return "in length"


def test_system_a_world_executive_and_operator_processes_with_security_record_as_in_process(
    tmp_path: Path,
) -> None:
    with (
        secured_world(tmp_path / "certs", "torso_dual_arm", "a", SEED) as world,
        operator_process(
            "timeline", str(REPO / TIMELINE), "--publish", "demo", "--seed", str(SEED),
            "--connect", world.endpoint, "--security", str(world.certs), "--wait-executive",
            str(START_TIMEOUT_S), "--duration", f"{MAX_TIME_S + 1:g}",
        ) as operator,
    ):  # fmt: skip
        endpoint, certs = world.endpoint, world.certs
        remote = ambidex(
            ["run", str(REPO / TREE), "--seed", str(SEED), "--world", "zenoh:a",
             "--connect", endpoint, "--security", str(certs), "--events", "zenoh:demo",
             "--max-time", f"{MAX_TIME_S:g}", "--record", str(tmp_path / "remote"),
             "--no-plots", "-q"]
        )  # fmt: skip
        assert operator.wait(START_TIMEOUT_S) == 0, operator.lines[-20:]
    local = ambidex(
        ["run", str(REPO / TREE), "--seed", str(SEED), "--events", str(REPO / TIMELINE),
         "--max-time", f"{MAX_TIME_S:g}", "--record", str(tmp_path / "local"), "--no-plots", "-q"]
    )  # fmt: skip
    assert remote == local == 1  # cut by --max-time, as in process
    for name in ("ticks.jsonl", "events.jsonl", "signals.jsonl"):
        a = _recorded(tmp_path / "local" / name)
        b = _recorded(tmp_path / "remote" / name)
        assert a == b, f"{name} differs with three processes {_first_difference(a, b)}"
    summary = json.loads((tmp_path / "remote" / "summary.json").read_text())
    assert summary["outcome"] == "max_time"
    received = summary["event_sources"]["zenoh:demo"]
    assert received["clock"] == "lockstep" and received["delivered"] > 0
    assert received["lost"] == 0 and received["late"] == 0 and received["stalls"] == 0
    ticks = [json.loads(line) for line in (tmp_path / "remote" / "ticks.jsonl").open()]
    started = [s for row in ticks for s in row["s"] if "'kick' from gesture" in s[2]]
    assert started, "the operator's start gesture did not reach the tree"
    run = json.loads((tmp_path / "remote" / "run.json").read_text())
    command = run["command"]
    for flag, value in (
        ("--world", "zenoh:a"),
        ("--connect", endpoint),
        ("--security", str(certs)),
        ("--events", "zenoh:demo"),
    ):
        assert command[command.index(flag) + 1] == value, f"run.json command lacks {flag}"
