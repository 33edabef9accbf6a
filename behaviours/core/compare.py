"""Blackboard conditions ``<key> <op> <value>`` (check_blackboard, eternal_guard, timelines)."""

from __future__ import annotations

import operator
from collections.abc import Callable
from enum import StrEnum
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from behaviours.registry import BLACKBOARD_EXTRA


class CompareOp(StrEnum):
    """How a blackboard value is compared with the expected value."""

    EQ = "eq"
    NE = "ne"
    LT = "lt"
    LE = "le"
    GT = "gt"
    GE = "ge"
    EXISTS = "exists"


OPERATORS: dict[CompareOp, Callable[[Any, Any], bool]] = {
    CompareOp.EQ: operator.eq,
    CompareOp.NE: operator.ne,
    CompareOp.LT: operator.lt,
    CompareOp.LE: operator.le,
    CompareOp.GT: operator.gt,
    CompareOp.GE: operator.ge,
}


def compare(op: CompareOp, actual: Any, expected: Any) -> bool:
    """``actual <op> expected``; a comparison between incomparable types is False."""
    if op is CompareOp.EXISTS:
        return True
    try:
        return bool(OPERATORS[op](actual, expected))
    except TypeError:
        return False


class BlackboardCondition(BaseModel):
    """A condition on one blackboard value: ``<key> <op> <value>``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    key: str = Field(
        ...,
        min_length=1,
        description="blackboard key compared, e.g. /box/grasped (key.attr reads a field)",
        json_schema_extra={BLACKBOARD_EXTRA: "read"},
    )
    op: CompareOp = Field(CompareOp.EQ, description="comparison: eq ne lt le gt ge exists")
    value: Any = Field(True, description="value the key is compared with (same unit as the key)")

    def holds(self, read: Callable[[str], Any]) -> bool:
        """Whether the condition holds for the value ``read(key)``; a missing key does not.

        Args:
            read: a blackboard getter that raises KeyError for a key that is not set.
        """
        try:
            actual = read(self.key)
        except KeyError:
            return False
        return compare(self.op, actual, self.value)
