"""Base of the leaves that drive or watch one gripper or hand (not a leaf module).

``setup`` takes the gripper named by ``params.gripper`` and the context; ``ctx`` and ``gripper``
raise an error naming the leaf when it is ticked before ``setup``.
"""

from __future__ import annotations

from typing import Any

import py_trees

from ambidex.errors import BehaviourError
from behaviours.context import LeafContext, context_from_kwargs
from drivers.interfaces import Gripper


class GripperLeaf(py_trees.behaviour.Behaviour):
    """Stores the parameters (which name ``gripper``); ``setup`` takes that gripper."""

    def __init__(self, name: str, params: Any) -> None:
        super().__init__(name)
        self.params = params
        self._ctx: LeafContext | None = None
        self._gripper: Gripper | None = None

    def setup(self, **kwargs: Any) -> None:
        """Take the gripper from the context."""
        self._ctx = context_from_kwargs(kwargs, self.name)
        self._gripper = self._ctx.gripper(self.params.gripper, self.name)

    @property
    def ctx(self) -> LeafContext:
        if self._ctx is None:
            raise BehaviourError(f"{self.name}: ticked before setup()")
        return self._ctx

    @property
    def gripper(self) -> Gripper:
        if self._gripper is None:
            raise BehaviourError(f"{self.name}: ticked before setup()")
        return self._gripper
