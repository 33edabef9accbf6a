"""Malformed tree files: every problem at once, each at the exact line and column."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from executive.diagnostics import TreeLoadError
from executive.loader import load_tree

SUB = "parameters:\n  duration_s: 1.0\nroot:\n  wait: {duration_s: $duration_s}\n"

# (case id, {file name: text}, expected lines "FILE:LINE:COL: error: MESSAGE"); t.yaml is loaded.
CASES: list[tuple[str, dict[str, str], list[str]]] = [
    (
        "yaml_syntax_error",
        {"t.yaml": "root:\n  sequence: {children: [success\n"},
        ["t.yaml:3:1: error: YAML syntax error: expected ',' or ']', but got '<stream end>'"],
    ),
    (
        "yaml_bad_indentation",
        {"t.yaml": "root:\n  wait:\n    duration_s: 1\n   bad: 2\n"},
        [
            "t.yaml:4:4: error: YAML syntax error: expected <block end>, but found "
            "'<block mapping start>'"
        ],
    ),
    (
        "empty_file",
        {"t.yaml": ""},
        ["t.yaml:1:1: error: empty tree file; it needs at least 'root:'"],
    ),
    (
        "no_root",
        {"t.yaml": "name: x\n"},
        ["t.yaml:1:1: error: tree file has no 'root:' node"],
    ),
    (
        "unknown_top_level_key_with_suggestion",
        {"t.yaml": "name: x\nparamters: {a: 1}\nroot: success\n"},
        ["t.yaml:2:1: error: unknown top-level key 'paramters'; did you mean 'parameters'?"],
    ),
    (
        "unknown_node_type_with_suggestion",
        {"t.yaml": "root:\n  sequnce:\n    children: [success]\n"},
        ["t.yaml:2:3: error: unknown node type 'sequnce'; did you mean 'sequence'?"],
    ),
    (
        "unknown_node_type_without_close_name",
        {"t.yaml": "root:\n  frobnicate_widget: {}\n"},
        [
            "t.yaml:2:3: error: unknown node type 'frobnicate_widget'; "
            "run 'ambidex nodes' for the list"
        ],
    ),
    (
        "unknown_parameter_at_its_key",
        {"t.yaml": "root:\n  wait: {duration_s: 1.0, duraton: 2}\n"},
        ["t.yaml:2:27: error: unknown parameter 'duraton' for 'wait'; did you mean 'duration_s'?"],
    ),
    (
        "missing_required_parameter_at_the_type",
        {"t.yaml": "root:\n  sequence:\n    children:\n      - wait_for_event: {timeout_s: 2}\n"},
        ["t.yaml:4:9: error: missing required parameter 'event' for 'wait_for_event'"],
    ),
    (
        "wrong_type_at_the_value",
        {"t.yaml": "root:\n  wait:\n    duration_s: soon\n"},
        [
            "t.yaml:3:17: error: parameter 'duration_s' of 'wait': Input should be a valid "
            "number, unable to parse string as a number (got 'soon')"
        ],
    ),
    (
        "out_of_range_value",
        {"t.yaml": "root:\n  retry:\n    attempts: 0\n    children: [failure]\n"},
        [
            "t.yaml:3:15: error: parameter 'attempts' of 'retry': Input should be greater than "
            "or equal to 1 (got 0)"
        ],
    ),
    (
        "bad_enum_value",
        {"t.yaml": "root:\n  parallel:\n    policy: all\n    children: [success]\n"},
        [
            "t.yaml:3:13: error: parameter 'policy' of 'parallel': Input should be "
            "'success_on_all', 'success_on_one' or 'success_on_selected' (got 'all')"
        ],
    ),
    (
        "wrong_item_in_a_list_at_the_item",
        {"t.yaml": "root:\n  scripted:\n    statuses: [running, sucess]\n"},
        [
            "t.yaml:3:25: error: parameter 'statuses.1' of 'scripted': Input should be "
            "'success', 'failure' or 'running' (got 'sucess')"
        ],
    ),
    (
        "model_validator_message",
        {"t.yaml": "root:\n  repeat: {count: 0, children: [success]}\n"},
        [
            "t.yaml:2:19: error: parameter 'count' of 'repeat': count must be -1 (forever) "
            "or at least 1 (got 0)"
        ],
    ),
    (
        "composite_without_children",
        {"t.yaml": "root:\n  selector: {memory: true}\n"},
        ["t.yaml:2:3: error: composite 'selector' needs at least one child under 'children:'"],
    ),
    (
        "composite_with_empty_children",
        {"t.yaml": "root:\n  sequence:\n    children: []\n"},
        ["t.yaml:3:5: error: composite 'sequence' needs at least one child under 'children:'"],
    ),
    (
        "decorator_with_two_children",
        {"t.yaml": "root:\n  inverter:\n    children: [success, failure]\n"},
        ["t.yaml:3:5: error: decorator 'inverter' needs exactly one child, got 2"],
    ),
    (
        "decorator_without_child",
        {"t.yaml": "root:\n  timeout: {duration_s: 1}\n"},
        ["t.yaml:2:3: error: decorator 'timeout' needs exactly one child, got 0"],
    ),
    (
        "leaf_with_children",
        {"t.yaml": "root:\n  success:\n    children: [failure]\n"},
        ["t.yaml:3:5: error: leaf 'success' takes no children"],
    ),
    (
        "parameters_not_indented_under_the_type",
        {"t.yaml": "root:\n  sequence:\n    children:\n      - wait:\n        duration_s: 1\n"},
        [
            "t.yaml:4:9: error: a node has exactly one key, its type; found 'wait' and "
            "'duration_s' (indent parameters under 'wait:')"
        ],
    ),
    (
        "duplicate_key",
        {"t.yaml": "root:\n  wait:\n    duration_s: 1\n    duration_s: 2\n"},
        ["t.yaml:4:5: error: duplicate key 'duration_s' (first at line 3)"],
    ),
    (
        "undefined_parameter_reference",
        {"t.yaml": "parameters:\n  wait_s: 1.0\nroot:\n  wait: {duration_s: $wiat_s}\n"},
        ["t.yaml:4:22: error: undefined parameter '$wiat_s'; did you mean 'wait_s'?"],
    ),
    (
        "undefined_reference_inside_a_string",
        {"t.yaml": "root:\n  log: {message: 'arm ${arm} ready'}\n"},
        ["t.yaml:2:18: error: undefined parameter '$arm'"],
    ),
    (
        "missing_subtree_file",
        {"t.yaml": "root:\n  include: {file: sub/missing.yaml}\n"},
        [
            "t.yaml:2:19: error: subtree file 'sub/missing.yaml' not found "
            "(looked for sub/missing.yaml)"
        ],
    ),
    (
        "include_cycle",
        {
            "t.yaml": "root:\n  include: {file: a.yaml}\n",
            "a.yaml": "root:\n  sequence:\n    children:\n      - include: {file: t.yaml}\n",
        },
        ["a.yaml:4:25: error: include cycle: t.yaml -> a.yaml -> t.yaml"],
    ),
    (
        "error_inside_an_included_file_points_into_it",
        {
            "t.yaml": "root:\n  include: {file: sub.yaml}\n",
            "sub.yaml": "# a subtree\nroot:\n  wait: {duration_s: -2}\n",
        },
        [
            "sub.yaml:3:22: error: parameter 'duration_s' of 'wait': Input should be greater "
            "than or equal to 0 (got -2)"
        ],
    ),
    (
        "unknown_include_override",
        {
            "t.yaml": "root:\n  include:\n    file: sub.yaml\n    parameters: {speed: 2}\n",
            "sub.yaml": SUB,
        },
        ["t.yaml:4:18: error: subtree 'sub.yaml' has no parameter 'speed'; known: duration_s"],
    ),
    (
        "include_override_of_the_wrong_type",
        {
            "t.yaml": "root:\n  include:\n    file: sub.yaml\n    parameters: {duration_s: long}\n",
            "sub.yaml": SUB,
        },
        [
            "t.yaml:4:30: error: parameter 'duration_s' expects a number like its default 1.0, "
            "got 'long'"
        ],
    ),
    (
        "blackboard_key_read_but_never_written",
        {"t.yaml": "root:\n  check_blackboard: {key: /box/grasped, value: true}\n"},
        [
            "t.yaml:2:27: error: blackboard key '/box/grasped' is read by 'check_blackboard' but "
            "no node writes it and no tree lists it under 'inputs:'"
        ],
    ),
    (
        "blackboard_key_read_but_never_written_suggests_the_nearest_written_key",
        {"t.yaml": "inputs: [/box/pos]\nroot:\n  check_blackboard: {key: /box/pose, value: 1}\n"},
        [
            "t.yaml:3:27: error: blackboard key '/box/pose' is read by 'check_blackboard' but "
            "no node writes it and no tree lists it under 'inputs:'; did you mean '/box/pos'?"
        ],
    ),
    (
        "guard_key_read_but_never_written",
        {
            "t.yaml": "root:\n  eternal_guard:\n    key: /operator/deadman\n"
            "    children: [running]\n"
        },
        [
            "t.yaml:3:10: error: blackboard key '/operator/deadman' is read by 'eternal_guard' "
            "but no node writes it and no tree lists it under 'inputs:'"
        ],
    ),
    (
        "parallel_selected_child_that_does_not_exist",
        {
            "t.yaml": "root:\n  parallel:\n    policy: success_on_selected\n    selected: [arm]\n"
            "    children: [success]\n"
        },
        [
            "t.yaml:4:15: error: parallel 'parallel': selected child 'arm' is not one of its "
            "children (success)"
        ],
    ),
    (
        "several_problems_reported_at_once_in_position_order",
        {
            "t.yaml": "root:\n  sequence:\n    children:\n      - wiat: {duration_s: 1}\n"
            "      - wait: {duration_s: -1}\n      - retry: {children: [success]}\n"
        },
        [
            "t.yaml:4:9: error: unknown node type 'wiat'; did you mean 'wait'?",
            "t.yaml:5:28: error: parameter 'duration_s' of 'wait': Input should be greater than "
            "or equal to 0 (got -1)",
            "t.yaml:6:9: error: missing required parameter 'attempts' for 'retry'",
        ],
    ),
]


def _problems(overrides: list[str] | None = None) -> list[str]:
    """The diagnostics of loading ``t.yaml`` (in the current directory) with ``--set`` items."""
    with pytest.raises(TreeLoadError) as raised:
        load_tree("t.yaml", overrides)
    return [str(d) for d in raised.value.diagnostics]


@pytest.mark.parametrize(("files", "expected"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_malformed_tree_reports_every_problem_at_its_position(
    files: dict[str, str],
    expected: list[str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    write: Callable[[str, str], Path],
) -> None:
    for name, text in files.items():
        write(name, text)
    monkeypatch.chdir(tmp_path)
    assert _problems() == expected


def test_set_overrides_are_type_checked_and_must_name_declared_parameters(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, write: Callable[[str, str], Path]
) -> None:
    write("t.yaml", "parameters:\n  wait_s: 1.0\nroot:\n  wait: {duration_s: $wait_s}\n")
    monkeypatch.chdir(tmp_path)
    assert _problems(["wait_s=later", "wiat_s=2", "novalue"]) == [
        "--set:1:8: error: parameter 'wait_s' expects a number like its default 1.0, got 'later'",
        "--set:2:1: error: tree 't.yaml' has no parameter 'wiat_s'; did you mean 'wait_s'?",
        "--set:3:1: error: expected NAME=VALUE, got 'novalue'",
    ]


def test_a_repeated_set_name_is_an_error_at_its_second_use_saying_to_merge_the_values(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, write: Callable[[str, str], Path]
) -> None:
    write("t.yaml", "parameters:\n  wait_s: 1.0\nroot:\n  wait: {duration_s: $wait_s}\n")
    monkeypatch.chdir(tmp_path)
    assert _problems(["wait_s=2", "wait_s=3"]) == [
        "--set:2:1: error: 'wait_s' is given again (first at --set:1:1); give it once, with the "
        "values merged into one YAML value, e.g. --set 'wait_s={a: 1, b: 2}'",
    ]


def test_a_dotted_set_name_is_reported_as_a_bad_name_with_the_nested_yaml_form(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, write: Callable[[str, str], Path]
) -> None:
    write("t.yaml", "parameters:\n  wait_s: 1.0\nroot:\n  wait: {duration_s: $wait_s}\n")
    monkeypatch.chdir(tmp_path)
    assert _problems(["faults.latency_s=0.01"]) == [
        "--set:1:1: error: expected NAME=VALUE with NAME a plain name (letters, digits, _),"
        " got 'faults.latency_s' (nested values go in VALUE as YAML: key={sub: value})",
    ]


def test_set_value_that_passes_the_type_check_is_still_range_checked_by_the_node(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, write: Callable[[str, str], Path]
) -> None:
    write("t.yaml", "parameters:\n  wait_s: 1.0\nroot:\n  wait: {duration_s: $wait_s}\n")
    monkeypatch.chdir(tmp_path)
    assert _problems(["wait_s=-3"]) == [
        "t.yaml:4:22: error: parameter 'duration_s' of 'wait': Input should be greater than or "
        "equal to 0 (got -3)"
    ]


def test_case_table_has_at_least_twenty_malformed_files() -> None:
    assert len(CASES) >= 20
