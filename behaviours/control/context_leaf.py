"""Base of the control and guard leaves (not a leaf module): parameters, context, run clock.

``__init__`` stores the parameters only, so a tree loads and draws with no robot; ``setup``
takes the :class:`~behaviours.context.LeafContext` and hands it to :meth:`take_drivers`, where a
subclass picks its driver handles (an arm, several arms, a gripper, the world). ``ctx`` raises an
error naming the leaf when it is ticked before ``setup``. ``start_clock`` / ``elapsed_s`` measure
an activation on the run's clock (for timeouts).
"""

from __future__ import annotations

from typing import Any

import py_trees

from ambidex.errors import BehaviourError
from behaviours.context import LeafContext, context_from_kwargs


class ContextLeaf(py_trees.behaviour.Behaviour):
    """Stores the parameters; ``setup`` takes the context; ``take_drivers`` the handles."""

    def __init__(self, name: str, params: Any) -> None:
        super().__init__(name)
        self.params = params
        self._ctx: LeafContext | None = None
        self._start_s = 0.0

    def setup(self, **kwargs: Any) -> None:
        """Take the context and the driver handles this leaf needs."""
        self._ctx = context_from_kwargs(kwargs, self.name)
        self.take_drivers(self._ctx)

    def take_drivers(self, ctx: LeafContext) -> None:
        """Pick the driver handles from the context (override; the base takes none)."""

    @property
    def ctx(self) -> LeafContext:
        """The context from ``setup``.

        Raises:
            BehaviourError: the leaf was ticked before ``setup``.
        """
        if self._ctx is None:
            raise BehaviourError(f"{self.name}: ticked before setup()")
        return self._ctx

    def start_clock(self) -> None:
        """Remember when this activation started (call from ``initialise``)."""
        self._start_s = self.ctx.events.now_s()

    def elapsed_s(self) -> float:
        """Run time since :meth:`start_clock` [s]."""
        return self.ctx.events.now_s() - self._start_s
