"""A leaf's ``feedback_message`` formatted when it is read, not on every tick that sets it.

A running leaf sets its feedback on every tick ("moving box: 3.1 mm, 0.4 deg, squeeze 10.0 N"),
but the runner reads it only when the leaf's status changes (``executive/runner.py``: the
recording keeps status changes), so most of those strings are formatted for nobody: 0.5-1.2 us
each with two or three floats. :meth:`DeferredFeedback.feedback_later` stores the template and
its arguments (the numbers of that tick: floats, ints and strings, which do not change
afterwards); the ``feedback_message`` property formats them on the first read. The text read is
exactly the f-string's: ``str.format`` and an f-string call the same ``__format__`` with the
same format spec. Setting ``feedback_message`` directly works as on any py_trees behaviour.
"""

from __future__ import annotations

from typing import Any


class DeferredFeedback:
    """Mixin (before ``py_trees.behaviour.Behaviour``): ``feedback_message`` as a property."""

    _feedback_text: str = ""
    _feedback_template: str | None = None
    _feedback_args: tuple[Any, ...] = ()

    @property
    def feedback_message(self) -> str:
        """The feedback text (a deferred one is formatted now, once)."""
        template = self._feedback_template
        if template is not None:
            self._feedback_text = template.format(*self._feedback_args)
            self._feedback_template = None
        return self._feedback_text

    @feedback_message.setter
    def feedback_message(self, text: str) -> None:
        self._feedback_text = text
        self._feedback_template = None

    def feedback_later(self, template: str, *args: Any) -> None:
        """Set the feedback to ``template.format(*args)``, formatted when it is read.

        ``args`` must be values that do not change later (numbers, strings, tuples of them).
        """
        self._feedback_template = template
        self._feedback_args = args
