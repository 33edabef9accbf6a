"""A deferred feedback message reads exactly as the f-string it replaces, once per setting."""

from __future__ import annotations

import py_trees

from behaviours.feedback import DeferredFeedback


class _Leaf(DeferredFeedback, py_trees.behaviour.Behaviour):
    def update(self) -> py_trees.common.Status:
        return py_trees.common.Status.RUNNING


def test_deferred_feedback_reads_as_the_f_string_and_a_plain_set_replaces_it() -> None:
    leaf = _Leaf("leaf")
    assert leaf.feedback_message == ""
    e_p, angle, force = 0.0123456, -0.0, 9.96
    leaf.feedback_later(
        "moving box: {:.1f} mm, {:.1f} deg, squeeze {:.1f} N", e_p * 1000, angle, force
    )
    assert (
        leaf.feedback_message
        == f"moving box: {e_p * 1000:.1f} mm, {angle:.1f} deg, squeeze {force:.1f} N"
    )
    leaf.feedback_later("offset {:+.3f} m, {} retargets, '{}'", 0.05, 3, "box_pose")
    leaf.feedback_message = "replaced"
    assert leaf.feedback_message == "replaced"
    leaf.feedback_later("clear (evaluated at t={:.3f} s)", 1.23456)
    first = leaf.feedback_message
    assert first == "clear (evaluated at t=1.235 s)" and leaf.feedback_message is first
