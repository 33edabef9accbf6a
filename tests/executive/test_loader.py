"""Tree loading: the documented format, parameters, includes, names, examples and README."""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import py_trees
import yaml

from executive.discovery import node_type_names
from executive.loader import load_tree

CORE_TYPES = {
    "sequence", "selector", "parallel", "retry", "timeout", "inverter", "repeat", "oneshot",
    "failure_is_success", "failure_is_running", "success_is_failure", "success_is_running",
    "running_is_success", "running_is_failure", "eternal_guard", "wait", "wait_for_event",
    "event_received", "check_blackboard", "set_blackboard", "log", "success", "failure",
    "running", "scripted",
}  # fmt: skip


def test_discovery_finds_every_built_in_node_type() -> None:
    assert set(node_type_names()) >= CORE_TYPES


def test_parameters_defaults_references_and_string_interpolation(
    write: Callable[[str, str], Path],
) -> None:
    path = write(
        "t.yaml",
        "parameters:\n  arm: left\n  wait_s: {default: 0.5, description: 'pause [s]'}\n"
        "root:\n  sequence:\n    name: 'task_${arm}'\n    children:\n"
        "      - wait: {duration_s: $wait_s}\n      - log: {message: 'cost $$5 on ${arm}'}\n",
    )
    tree = load_tree(path, ["wait_s=2"])
    assert tree.parameters == {"arm": "left", "wait_s": 2}
    root, wait, log = tree.nodes()
    assert root.name == "task_left"
    assert wait.params.duration_s == 2.0  # type: ignore[attr-defined]
    assert log.params.message == "cost $5 on left"  # type: ignore[attr-defined]


def test_include_expands_the_subtree_with_overrides_and_its_own_scope(
    write: Callable[[str, str], Path],
) -> None:
    write(
        "sub/step.yaml",
        "parameters:\n  d: 1.0\n  label: step\nroot:\n  wait: {name: '${label}', duration_s: $d}\n",
    )
    path = write(
        "t.yaml",
        "parameters:\n  fast: 0.1\nroot:\n  sequence:\n    children:\n"
        "      - include: {file: sub/step.yaml, parameters: {d: $fast, label: first}}\n"
        "      - include: {file: sub/step.yaml, name: renamed}\n",
    )
    tree = load_tree(path)
    names = [(n.name, n.type_name) for n in tree.nodes()]
    assert names == [("sequence", "sequence"), ("first", "wait"), ("renamed", "wait")]
    assert [n.params.duration_s for n in tree.nodes()[1:]] == [0.1, 1.0]  # type: ignore[attr-defined]
    assert len(tree.files) == 3


def test_repeated_names_are_made_unique_in_depth_first_order(
    write: Callable[[str, str], Path],
) -> None:
    path = write(
        "t.yaml",
        "root:\n  parallel:\n    policy: success_on_selected\n    selected: [success]\n"
        "    children: [success, {sequence: {children: [success, running]}}]\n",
    )
    tree = load_tree(path)
    assert [n.name for n in tree.nodes()] == [
        "parallel", "success", "sequence", "success#2", "running",
    ]  # fmt: skip
    assert tree.root.params.selected == ("success",)  # type: ignore[attr-defined]


def test_a_tree_input_or_the_event_bus_counts_as_writing_a_key(
    write: Callable[[str, str], Path],
) -> None:
    path = write(
        "t.yaml",
        "inputs: [/box/pose]\nroot:\n  sequence:\n    children:\n"
        "      - check_blackboard: {key: /box/pose, op: exists}\n"
        "      - check_blackboard: {key: /commands/box_pose.x, op: exists}\n"
        "      - check_blackboard: {key: /events/count/start, op: ge, value: 1}\n",
    )
    assert len(load_tree(path).nodes()) == 4


def test_the_loaded_tree_written_back_loads_to_the_same_tree(
    write: Callable[[str, str], Path], repo: Path
) -> None:
    tree = load_tree(repo / "trees/examples/operator_demo.yaml")
    again = load_tree(write("expanded.yaml", yaml.safe_dump(tree.to_data(), sort_keys=False)))
    assert [(n.name, n.type_name, n.params) for n in again.nodes()] == [
        (n.name, n.type_name, n.params) for n in tree.nodes()
    ]


def test_build_gives_a_fresh_py_trees_tree_each_time(repo: Path) -> None:
    tree = load_tree(repo / "trees/examples/retry_timeout.yaml")
    first, second = tree.build(), tree.build()
    assert first is not second
    assert isinstance(first, py_trees.composites.Sequence)
    assert [n.name for n in first.iterate()] == [n.name for n in second.iterate()]


def _tree_files(repo: Path) -> list[Path]:
    return [
        p for p in sorted((repo / "trees/examples").rglob("*.yaml")) if "timelines" not in p.parts
    ]


def test_every_example_tree_loads(repo: Path) -> None:
    files = _tree_files(repo)
    assert len(files) >= 4
    for path in files:
        assert load_tree(path).nodes()


def _readme_trees(repo: Path) -> list[str]:
    text = (repo / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```yaml\n(.*?)```", text, flags=re.S)
    return [b for b in blocks if re.search(r"^root:", b, flags=re.M)]


def test_every_tree_example_in_the_readme_loads(repo: Path, tmp_path: Path) -> None:
    """Blocks that are shipped files load from there (so includes resolve), others from tmp."""
    blocks = _readme_trees(repo)
    shipped = {p.read_text(encoding="utf-8"): p for p in (repo / "trees").rglob("*.yaml")}
    assert len(blocks) >= 2, "README has no complete tree example"
    assert any(b in shipped for b in blocks), "the README's complete example is not a shipped tree"
    for i, block in enumerate(blocks):
        path = shipped.get(block)
        if path is None:
            path = tmp_path / f"readme_{i}.yaml"
            path.write_text(block, encoding="utf-8")
        assert load_tree(path).nodes()
