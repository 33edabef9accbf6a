"""Composites and decorators tick for tick against py_trees' own classes on the same inputs.

Each case is a tree written in YAML (leaves are ``scripted`` status lists) and the same tree
built by hand from py_trees classes; both are ticked side by side and the status of every node
(depth first) must agree on every tick, which covers halting (running children going INVALID)
and memory versus reactive behaviour.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import py_trees
import pytest
from py_trees.behaviours import StatusQueue
from py_trees.blackboard import Blackboard
from py_trees.common import Status

from behaviours.context import LeafContext
from executive.bus import EventBus
from executive.loader import load_tree
from executive.metrics import RunMetrics

S, F, R = Status.SUCCESS, Status.FAILURE, Status.RUNNING
NAMES = {S: "success", F: "failure", R: "running"}
Behaviour = py_trees.behaviour.Behaviour


def q(name: str, *statuses: Status, eventually: Status | None = None) -> tuple[str, Behaviour]:
    """A scripted leaf as YAML and as py_trees' StatusQueue."""
    text = ", ".join(NAMES[s] for s in statuses)
    tail = f", eventually: {NAMES[eventually]}" if eventually else ""
    yaml_text = f"{{scripted: {{name: {name}, statuses: [{text}]{tail}}}}}"
    return yaml_text, StatusQueue(name, queue=list(statuses), eventually=eventually)


def _preorder(node: Behaviour) -> list[Behaviour]:
    out = [node]
    for child in node.children:
        out.extend(_preorder(child))
    return out


def _ours(yaml_root: str, write: Callable[[str, str], Path]) -> Behaviour:
    root = load_tree(write("t.yaml", f"inputs: [/guard]\nroot: {yaml_root}\n")).build()
    bus = EventBus(mirror_blackboard=False)
    py_trees.trees.setup(root, context=LeafContext(None, bus, RunMetrics()))
    return root


def _compare(
    ours: Behaviour, theirs: Behaviour, ticks: int, before_tick: Callable[[int], None] | None = None
) -> list[list[str]]:
    a, b = _preorder(ours), _preorder(theirs)
    assert [n.name for n in a] == [n.name for n in b]
    history = []
    for k in range(ticks):
        if before_tick is not None:
            before_tick(k)
        ours.tick_once()
        theirs.tick_once()
        mine = [n.status.name for n in a]
        assert mine == [n.status.name for n in b], f"tick {k}: nodes {[n.name for n in a]}"
        history.append(mine)
    return history


def _case_sequence(memory: bool) -> tuple[str, Behaviour]:
    ya, a = q("a", S, S, F, S, eventually=S)
    yb, b = q("b", R, R, R, S, eventually=R)
    yc, c = q("c", S, eventually=S)
    yaml_root = f"{{sequence: {{memory: {str(memory).lower()}, children: [{ya}, {yb}, {yc}]}}}}"
    return yaml_root, py_trees.composites.Sequence("sequence", memory=memory, children=[a, b, c])


def _case_selector(memory: bool) -> tuple[str, Behaviour]:
    ya, a = q("a", F, F, S, F, eventually=F)
    yb, b = q("b", R, R, R, F, S, eventually=R)
    yc, c = q("c", R, S, eventually=F)
    yaml_root = f"{{selector: {{memory: {str(memory).lower()}, children: [{ya}, {yb}, {yc}]}}}}"
    return yaml_root, py_trees.composites.Selector("selector", memory=memory, children=[a, b, c])


def _case_parallel(policy: str, synchronise: bool) -> tuple[str, Behaviour]:
    ya, a = q("a", R, S, R, S, eventually=S)
    yb, b = q("b", R, R, R, S, R, F, eventually=R)
    yc, c = q("c", R, R, S, eventually=S)
    ours_policy: py_trees.common.ParallelPolicy.Base
    if policy == "success_on_all":
        ours_policy = py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=synchronise)
    elif policy == "success_on_one":
        ours_policy = py_trees.common.ParallelPolicy.SuccessOnOne()
    else:
        ours_policy = py_trees.common.ParallelPolicy.SuccessOnSelected([a, c], synchronise)
    selected = ", selected: [a, c]" if policy == "success_on_selected" else ""
    yaml_root = (
        f"{{parallel: {{policy: {policy}, synchronise: {str(synchronise).lower()}{selected}, "
        f"children: [{ya}, {yb}, {yc}]}}}}"
    )
    return yaml_root, py_trees.composites.Parallel("parallel", ours_policy, [a, b, c])


def _decorated(
    type_name: str, params: str, make: Callable[[Behaviour], Behaviour], *statuses: Status
) -> tuple[str, Behaviour]:
    yc, c = q("child", *statuses)
    sep = ", " if params else ""
    return f"{{{type_name}: {{{params}{sep}children: [{yc}]}}}}", make(c)


D = py_trees.decorators
CASES: dict[str, Callable[[], tuple[str, Behaviour]]] = {
    "sequence_with_memory": lambda: _case_sequence(True),
    "sequence_reactive": lambda: _case_sequence(False),
    "selector_reactive": lambda: _case_selector(False),
    "selector_with_memory": lambda: _case_selector(True),
    "parallel_success_on_all_synchronised": lambda: _case_parallel("success_on_all", True),
    "parallel_success_on_all_unsynchronised": lambda: _case_parallel("success_on_all", False),
    "parallel_success_on_one": lambda: _case_parallel("success_on_one", False),
    "parallel_success_on_selected": lambda: _case_parallel("success_on_selected", True),
    "retry": lambda: _decorated(
        "retry", "attempts: 3", lambda c: D.Retry("retry", c, 3), F, R, F, S, F, F, F, F
    ),
    "retry_gives_up": lambda: _decorated(
        "retry", "attempts: 2", lambda c: D.Retry("retry", c, 2), F, F, R, F, F
    ),
    "repeat": lambda: _decorated(
        "repeat", "count: 2", lambda c: D.Repeat("repeat", c, 2), S, R, S, S, F
    ),
    "inverter": lambda: _decorated("inverter", "", lambda c: D.Inverter("inverter", c), S, F, R),
    "oneshot_on_completion": lambda: _decorated(
        "oneshot",
        "policy: on_completion",
        lambda c: D.OneShot("oneshot", c, py_trees.common.OneShotPolicy.ON_COMPLETION),
        R,
        F,
        S,
        S,
    ),
    "oneshot_on_successful_completion": lambda: _decorated(
        "oneshot",
        "policy: on_successful_completion",
        lambda c: D.OneShot("oneshot", c, py_trees.common.OneShotPolicy.ON_SUCCESSFUL_COMPLETION),
        R,
        F,
        S,
        F,
    ),
    **{
        name: (
            lambda name=name, cls=cls: _decorated(
                name, "", lambda c: cls(name=name, child=c), S, F, R, S
            )
        )
        for name, cls in [
            ("failure_is_success", D.FailureIsSuccess),
            ("failure_is_running", D.FailureIsRunning),
            ("success_is_failure", D.SuccessIsFailure),
            ("success_is_running", D.SuccessIsRunning),
            ("running_is_success", D.RunningIsSuccess),
            ("running_is_failure", D.RunningIsFailure),
        ]
    },
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_node_type_ticks_like_py_trees(case: str, write: Callable[[str, str], Path]) -> None:
    yaml_root, theirs = CASES[case]()
    history = _compare(_ours(yaml_root, write), theirs, ticks=8)
    assert len({tuple(h) for h in history}) > 1, "the inputs must make the statuses change"


def test_eternal_guard_halts_its_child_like_py_trees_when_the_condition_fails(
    write: Callable[[str, str], Path],
) -> None:
    yc, c = q("child", R)
    ours = _ours(f"{{eternal_guard: {{key: /guard, value: true, children: [{yc}]}}}}", write)

    def condition(blackboard: py_trees.blackboard.Client) -> bool:
        return bool(blackboard.get("/guard"))

    theirs = D.EternalGuard("eternal_guard", c, condition=condition, blackboard_keys=["/guard"])
    guard = [True, True, False, True, False, False, True]
    history = _compare(ours, theirs, len(guard), lambda k: Blackboard.set("/guard", guard[k]))
    assert [h[1] for h in history] == ["RUNNING", "RUNNING", "INVALID", "RUNNING", "INVALID",
                                       "INVALID", "RUNNING"]  # fmt: skip
    assert [h[0] for h in history][2] == "FAILURE"


def test_sequence_memory_versus_reactive_on_a_table_of_statuses(
    write: Callable[[str, str], Path],
) -> None:
    """A reactive sequence re-checks its first child each tick and halts the running second."""
    rows = {}
    for memory in (True, False):
        root = _ours(
            f"{{sequence: {{memory: {str(memory).lower()}, children: ["
            "{scripted: {name: check, statuses: [success, failure], eventually: success}}, "
            "{scripted: {name: act, statuses: [running], eventually: running}}]}}",
            write,
        )
        nodes = _preorder(root)
        rows[memory] = []
        for _ in range(3):
            root.tick_once()
            rows[memory].append(tuple(n.status.name for n in nodes))
    assert rows[True] == [
        ("RUNNING", "SUCCESS", "RUNNING"),
        ("RUNNING", "SUCCESS", "RUNNING"),
        ("RUNNING", "SUCCESS", "RUNNING"),
    ]
    assert rows[False] == [
        ("RUNNING", "SUCCESS", "RUNNING"),
        ("FAILURE", "FAILURE", "INVALID"),
        ("RUNNING", "SUCCESS", "RUNNING"),
    ]
