"""Operator trees run end to end: timeline skeleton / EMG sections -> sources -> bus -> leaves."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from executive.diagnostics import Problems
from executive.loader import load_tree
from executive.runner import Outcome, Runner, RunOptions
from executive.timeline import load_timeline

TELEOP_TREE = """\
name: teleop
root:
  sequence:
    name: task
    children:
      - wait_for_gesture: {name: wait_start, event: start, gesture: kick, timeout_s: 5.0}
      - parallel:
          name: teleop
          policy: success_on_one
          children:
            - follow_operator_pose: {name: follow, until_event: release, deadman_s: 0.5}
            - operator_deadman: {name: deadman, timeout_s: 0.5}
"""

TELEOP_TIMELINE = """\
skeleton:
  rate_hz: 30
  noise_m: 0.003
  keyframes:
    - {t: 0.0, pose: standing}
    - {t: 0.5, pose: standing}
    - {t: 0.7, pose: kick}
    - {t: 1.0, pose: kick}
    - {t: 1.2, pose: standing}
    - {t: 1.6, pose: hold_box}
    - {t: 2.5, pose: hold_box, joints: {left_hand: [0.5, 0.25, 1.2], right_hand: [0.5, -0.15, 1.2]}}
    - {t: 4.0, pose: hold_box, joints: {left_hand: [0.5, 0.25, 1.2], right_hand: [0.5, -0.15, 1.2]}}
%s
  box_pose: {offset_m: [0.2, 0.0, -0.2]}
"""

RELEASE = """\
    - {t: 4.5, pose: hands_apart}
    - {t: 5.5, pose: hands_apart}"""

LOST = """\
    - {t: 4.2, pose: hold_box, lost: true}
    - {t: 8.0, pose: hold_box}"""


def _run(tmp_path: Path, tree: str, timeline: str, max_time_s: float = 10.0):
    (tmp_path / "tree.yaml").write_text(tree)
    (tmp_path / "timeline.yaml").write_text(timeline)
    problems = Problems()
    sources = load_timeline(tmp_path / "timeline.yaml", 0, problems)
    problems.raise_if_any()
    runner = Runner(
        load_tree(tmp_path / "tree.yaml"), None, sources, RunOptions(max_time_s=max_time_s)
    )
    return runner.run(), runner


def test_kick_starts_teleoperation_and_hands_apart_release_it(tmp_path: Path):
    result, runner = _run(tmp_path, TELEOP_TREE, TELEOP_TIMELINE % RELEASE)
    assert result.outcome == Outcome.SUCCESS
    assert 4.5 < result.sim_time_s < 5.5
    assert result.metrics["follow.commands"] > 90
    samples = runner.metrics.samples("follow.target_m")
    # the box follows at most 0.25 m/s (the rate limit; samples are stamped at ticks, commands
    # at 30 Hz frames, hence one frame period of slack) ...
    for a, b in itertools.pairwise(samples):
        dt = b.stamp_s - a.stamp_s + 1 / 30
        assert np.linalg.norm(np.subtract(b.value, a.value)) <= 0.25 * dt + 1e-6
    # ... and settles on the hands' midpoint (0.5, 0.05, 1.2) plus the offset (0.2, 0, -0.2)
    settled = min(samples, key=lambda s: abs(s.stamp_s - 4.0))
    assert np.allclose(settled.value, [0.7, 0.05, 1.0], atol=0.01)


def test_lost_tracking_trips_the_deadman_and_fails_the_task(tmp_path: Path):
    result, _ = _run(tmp_path, TELEOP_TREE, TELEOP_TIMELINE % LOST)
    assert result.outcome == Outcome.FAILURE
    assert 4.6 < result.sim_time_s < 4.9  # 0.5 s after the last frame before 4.2 s


def test_strong_flexion_in_the_emg_timeline_completes_wait_for_emg(tmp_path: Path):
    tree = """\
name: emg
root:
  sequence:
    children:
      - wait_for_emg: {name: wait_adjust, emg_class: weak_extension, timeout_s: 5.0}
      - wait_for_emg: {name: wait_grasp, emg_class: strong_flexion, timeout_s: 5.0}
"""
    timeline = """\
emg:
  contractions:
    - {t: 1.0, class: weak_extension, duration_s: 1.5}
    - {t: 4.0, class: strong_flexion, duration_s: 1.5}
"""
    result, _ = _run(tmp_path, tree, timeline)
    assert result.outcome == Outcome.SUCCESS
    assert 4.0 < result.sim_time_s <= 5.1


def test_a_kick_meant_as_start_does_not_trigger_the_runs_exit_event(tmp_path: Path):
    tree = TELEOP_TREE.replace("name: teleop\n", "name: teleop\nexit_event: exit\n", 1)
    result, _ = _run(tmp_path, tree, TELEOP_TIMELINE % RELEASE)
    assert result.outcome == Outcome.SUCCESS
