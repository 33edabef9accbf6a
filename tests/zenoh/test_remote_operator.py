"""System C's closed-loop operator against a served world records as in-process, in lock-step.

The closed-loop operator (``trees/system_c/operator_emg_closed_loop.yaml``: a simulated person
watching the true hand and can, rendered as EMG) runs in two places against ``ambidex serve
arm_hand``, and both runs must record exactly what the in-process run records:

- in the executive (``--events FILE``): it binds to the ``RemoteWorld``, whose step replies carry
  the true object poses and whose arms give the hand's frame pose;
- as its own process (``ambidex operator timeline FILE --publish demo --world c --security
  DIR``): it reads the world's truth key ``ambidex/c/truth`` (the one key of a world an operator
  identity may read) and publishes the decoded EMG to the run (``--events zenoh:demo``).

Seed 0 is cut at 9 s: the operator's first decision (a weak flexion at 7.0-7.4 s,
``operator_intent``) and the tree's reaction to its decoded ``adjust`` (1.3 s later) lie inside.
Every process is stopped in a ``finally``; every wait is bounded.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest
import zenoh

from ambidex.errors import ConfigError
from drivers.operator.emg_operator_model import ClosedLoopEmgOperator
from drivers.zenoh import keys
from drivers.zenoh.security import config_for
from executive.cli import main as ambidex
from executive.operator_publish_cli import build_sources, watch_worlds
from tests.zenoh.processes import (
    REPO,
    START_TIMEOUT_S,
    operator_process,
    secured_world,
    serve,
)

# lock-step runs: deterministic whatever the load, so they run on the xdist workers
pytestmark = pytest.mark.untimed

TREE = "trees/system_c/emg_grasp.yaml"
TIMELINE = "trees/system_c/operator_emg_closed_loop.yaml"
SEED = 0
MAX_TIME_S = 9.0
COMPARED = ("ticks.jsonl", "events.jsonl", "signals.jsonl")


def run_c(out: Path, *extra: str) -> int:
    return ambidex(
        ["run", str(REPO / TREE), "--seed", str(SEED), "--max-time", f"{MAX_TIME_S:g}",
         "--record", str(out), "--no-plots", "-q", *extra]
    )  # fmt: skip


@pytest.fixture(scope="module")
def in_process(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The in-process run of the closed-loop operator (once for the module's tests)."""
    out = tmp_path_factory.mktemp("closed_loop") / "local"
    assert run_c(out, "--events", str(REPO / TIMELINE)) == 1  # cut by --max-time
    events = (out / "events.jsonl").read_text()
    assert '"operator_intent"' in events and '"adjust"' in events, (
        f"the {MAX_TIME_S:g} s cut misses the operator's first intent or adjust: raise MAX_TIME_S "
        "past the first adjust of events.jsonl"
    )
    return out


def assert_recorded_alike(local: Path, remote: Path) -> None:
    for name in COMPARED:
        a, b = (local / name).read_bytes(), (remote / name).read_bytes()
        pairs = zip(a.splitlines(), b.splitlines(), strict=False)
        first = next((k for k, (x, y) in enumerate(pairs) if x != y), None)
        assert a == b, f"{name} differs from line {first + 1 if first is not None else 'end'}"


def test_a_closed_loop_operator_process_needs_the_world_it_watches() -> None:
    args = argparse.Namespace(
        tracker="emg", file=REPO / TIMELINE, seed=SEED, world=None, rate=100.0
    )
    sources, last_s = build_sources(args)  # ``emg FILE`` takes a closed-loop timeline too
    assert last_s is None and [type(s) for s in sources] == [ClosedLoopEmgOperator]
    with pytest.raises(ConfigError, match="give --world NAME"):
        watch_worlds(sources, None, args)


def test_the_closed_loop_operator_in_the_executive_watches_a_served_world(
    in_process: Path, tmp_path: Path
) -> None:
    served = serve("arm_hand", SEED, "c")
    try:
        code = run_c(
            tmp_path / "remote", "--events", str(REPO / TIMELINE),
            "--world", "zenoh:c", "--connect", served.endpoint,
        )  # fmt: skip
    finally:
        served.background.stop()
    assert code == 1
    assert_recorded_alike(in_process, tmp_path / "remote")


def test_the_closed_loop_operator_as_its_own_process_reads_only_the_world_s_truth(
    in_process: Path, tmp_path: Path
) -> None:
    with (
        secured_world(tmp_path / "certs", "arm_hand", "c", SEED) as world,
        operator_process(
            "timeline", str(REPO / TIMELINE), "--publish", "demo", "--world", "c",
            "--seed", str(SEED), "--connect", world.endpoint, "--security", str(world.certs),
            "--wait-executive", str(START_TIMEOUT_S), "--unpaced",
        ) as operator,
    ):  # fmt: skip
        endpoint, certs = world.endpoint, world.certs
        with zenoh.open(
            config_for("operator", certs, connect=[endpoint], mode="client",
                       identity="operator-demo")
        ) as session:  # fmt: skip
            state = list(session.get(keys.world_state("c"), timeout=2.0))
            truth = list(session.get(keys.world_truth("c"), timeout=10.0))
        assert state == [], "an operator identity read the world's state"
        assert len(truth) == 1 and truth[0].ok is not None, "the operator cannot read the truth"
        code = run_c(
            tmp_path / "remote", "--world", "zenoh:c", "--connect", endpoint,
            "--security", str(certs), "--events", "zenoh:demo",
        )  # fmt: skip
        # unpaced, it ends when the run that listened to it ends (the world steps no more)
        assert operator.wait(START_TIMEOUT_S) == 0, operator.lines[-20:]
    assert code == 1
    ended = [line for line in operator.lines if line.endswith("; done")]
    assert ended and "the run listening to operator 'demo' ended" in ended[0], operator.lines[-5:]
    assert_recorded_alike(in_process, tmp_path / "remote")
    summary = json.loads((tmp_path / "remote" / "summary.json").read_text())
    received = summary["event_sources"]["zenoh:demo"]
    assert received["delivered"] >= 2 and received["lost"] == 0 and received["stalls"] == 0
    assert any(
        "refused operator-demo (" in line and "on ambidex/c/state" in line for line in world.lines
    ), "the world did not log the operator's refused state query"
