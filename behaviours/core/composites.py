"""Composite node types: sequence, selector (fallback) and parallel, over py_trees' own classes."""

from __future__ import annotations

from collections.abc import Sequence
from enum import StrEnum
from typing import cast

import py_trees
from pydantic import BaseModel, ConfigDict, Field

from behaviours.registry import NodeKind, NodeSpec, register


class SequenceParams(BaseModel):
    """Parameters of ``sequence``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    memory: bool = Field(
        True,
        description="true: resume at the running child (BT.CPP Sequence); "
        "false: re-tick every child from the first on each tick (ReactiveSequence)",
    )


class SelectorParams(BaseModel):
    """Parameters of ``selector``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    memory: bool = Field(
        False,
        description="false: re-try higher-priority children on each tick (ReactiveFallback); "
        "true: resume at the running child (BT.CPP Fallback)",
    )


class ParallelPolicy(StrEnum):
    """When a parallel succeeds."""

    SUCCESS_ON_ALL = "success_on_all"
    SUCCESS_ON_ONE = "success_on_one"
    SUCCESS_ON_SELECTED = "success_on_selected"


class ParallelParams(BaseModel):
    """Parameters of ``parallel``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    policy: ParallelPolicy = Field(
        ParallelPolicy.SUCCESS_ON_ALL,
        description="success_on_all, success_on_one or success_on_selected; any child failing "
        "fails the parallel and halts the others",
    )
    synchronise: bool = Field(
        True,
        description="success_on_all / success_on_selected: children that succeeded are not "
        "ticked again until the parallel finishes",
    )
    selected: tuple[str, ...] = Field(
        (),
        description="success_on_selected: names of the children whose success is the "
        "parallel's success",
    )


def _sequence(
    name: str, params: BaseModel, children: Sequence[py_trees.behaviour.Behaviour]
) -> py_trees.behaviour.Behaviour:
    p = cast(SequenceParams, params)
    return py_trees.composites.Sequence(name, memory=p.memory, children=list(children))


def _selector(
    name: str, params: BaseModel, children: Sequence[py_trees.behaviour.Behaviour]
) -> py_trees.behaviour.Behaviour:
    p = cast(SelectorParams, params)
    return py_trees.composites.Selector(name, memory=p.memory, children=list(children))


def _parallel(
    name: str, params: BaseModel, children: Sequence[py_trees.behaviour.Behaviour]
) -> py_trees.behaviour.Behaviour:
    p = cast(ParallelParams, params)
    policy: py_trees.common.ParallelPolicy.Base
    if p.policy is ParallelPolicy.SUCCESS_ON_ONE:
        policy = py_trees.common.ParallelPolicy.SuccessOnOne()
    elif p.policy is ParallelPolicy.SUCCESS_ON_ALL:
        policy = py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=p.synchronise)
    else:
        chosen = [c for c in children if c.name in p.selected]
        policy = py_trees.common.ParallelPolicy.SuccessOnSelected(chosen, synchronise=p.synchronise)
    return py_trees.composites.Parallel(name, policy=policy, children=list(children))


register(
    NodeSpec(
        "sequence",
        NodeKind.COMPOSITE,
        SequenceParams,
        _sequence,
        "Tick children in order; fail on the first failure, succeed when all succeed.",
        "core",
    )
)
register(
    NodeSpec(
        "selector",
        NodeKind.COMPOSITE,
        SelectorParams,
        _selector,
        "Fallback: tick children in order until one succeeds or runs; fail when all fail.",
        "core",
    )
)
register(
    NodeSpec(
        "parallel",
        NodeKind.COMPOSITE,
        ParallelParams,
        _parallel,
        "Tick every child on each tick; succeed by policy, fail when any child fails.",
        "core",
    )
)
