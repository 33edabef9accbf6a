"""Comparison operators shared by check_blackboard, eternal_guard and timeline conditions."""

from __future__ import annotations

import operator
from collections.abc import Callable
from enum import StrEnum
from typing import Any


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
