"""Every example tree that names a scene runs to success in-process on that scene."""

from __future__ import annotations

from pathlib import Path

import pytest

from drivers.scenes import build_world
from executive.diagnostics import Problems
from executive.loader import load_tree
from executive.recorder import Recorder
from executive.runner import Outcome, Runner, RunOptions
from executive.timeline import load_timeline

EXAMPLES = Path(__file__).resolve().parents[2] / "trees" / "examples"
SCENE_EXAMPLES = sorted(p for p in EXAMPLES.glob("*.yaml") if load_tree(p).scene is not None)


def test_the_examples_include_trees_on_a_scene() -> None:
    assert {p.name for p in SCENE_EXAMPLES} >= {"box_squeeze_lift.yaml", "panda_move_to_pose.yaml"}


@pytest.mark.parametrize("path", SCENE_EXAMPLES, ids=lambda p: p.stem)
def test_every_example_tree_with_a_scene_runs_to_success(path: Path, tmp_path: Path) -> None:
    tree = load_tree(path)
    assert tree.scene is not None
    timeline = EXAMPLES / "timelines" / path.name
    problems = Problems()
    sources = load_timeline(timeline, 1, problems) if timeline.is_file() else []
    assert not problems
    options = RunOptions(max_time_s=60.0, exit_event=tree.exit_event, seed=1)
    with build_world(tree.scene, 1, {}) as world, Recorder(tmp_path / path.stem) as recorder:
        result = Runner(tree, world, sources, options, recorder).run()
    assert result.outcome is Outcome.SUCCESS, result.summary()
