"""Registry of node types: for each type its builder, parameter model and blackboard keys.

A leaf type is a ``py_trees.behaviour.Behaviour`` subclass whose ``__init__`` takes
``(name: str, params: <its pydantic model>)`` and stores them (no robot access; see STYLE.md 4).
It registers with::

    class SqueezeParams(BaseModel):
        model_config = ConfigDict(extra="forbid", frozen=True)
        arm: str = Field("both", description="joint group that squeezes")
        force_n: float = Field(10.0, gt=0, description="squeeze force [N]")
        box_pose: str = bb_read("/box/pose", "box pose in the world (4x4) [m]")

    @register_leaf("squeeze", SqueezeParams, category="control")
    class Squeeze(py_trees.behaviour.Behaviour): ...

The model is the single source for validation, ``ambidex nodes`` and the docs: field types,
``Field`` constraints (gt, ge, le...), defaults and descriptions (with units) all come from it.
Parameters that name blackboard keys are declared with ``bb_read`` / ``bb_write`` so the validator
can check that every key read is written by some node or tree input.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, TypeVar

import py_trees
from pydantic import BaseModel, Field

from ambidex.errors import ConfigError


class NodeKind(StrEnum):
    """Structural kind of a node type: how many children it takes."""

    LEAF = "leaf"
    COMPOSITE = "composite"
    DECORATOR = "decorator"


BuildFn = Callable[
    [str, BaseModel, Sequence[py_trees.behaviour.Behaviour]], py_trees.behaviour.Behaviour
]


@dataclass(frozen=True)
class NodeSpec:
    """Everything the executive knows about one node type.

    Attributes:
        type_name: the name used in tree files.
        kind: leaf, composite (one or more children) or decorator (exactly one child).
        params: the pydantic model of its parameters.
        build: ``build(name, params, children)`` returns the py_trees node.
        summary: one line for ``ambidex nodes`` (the class docstring's first line).
        category: grouping for docs ("core", "control", "perception", "operator", "guards").
    """

    type_name: str
    kind: NodeKind
    params: type[BaseModel]
    build: BuildFn
    summary: str
    category: str


_REGISTRY: dict[str, NodeSpec] = {}

B = TypeVar("B", bound=type[py_trees.behaviour.Behaviour])

BLACKBOARD_EXTRA = "blackboard"


def bb_read(default: Any, description: str) -> Any:
    """A parameter holding a blackboard key that the node reads (e.g. ``"/box/pose"``)."""
    return Field(default, description=description, json_schema_extra={BLACKBOARD_EXTRA: "read"})


def bb_write(default: Any, description: str) -> Any:
    """A parameter holding a blackboard key that the node writes."""
    return Field(default, description=description, json_schema_extra={BLACKBOARD_EXTRA: "write"})


def blackboard_keys(params: BaseModel) -> tuple[list[str], list[str]]:
    """Keys a configured node reads and writes, from its ``bb_read`` / ``bb_write`` fields."""
    reads: list[str] = []
    writes: list[str] = []
    for field_name, info in type(params).model_fields.items():
        extra = info.json_schema_extra
        if not isinstance(extra, dict) or BLACKBOARD_EXTRA not in extra:
            continue
        value = getattr(params, field_name)
        if not value:
            continue
        (reads if extra[BLACKBOARD_EXTRA] == "read" else writes).append(str(value))
    return reads, writes


def _summary(obj: object) -> str:
    doc = (getattr(obj, "__doc__", None) or "").strip()
    return doc.splitlines()[0] if doc else ""


def register(spec: NodeSpec) -> NodeSpec:
    """Add a node type; a second type with the same name is a configuration error."""
    if spec.type_name in _REGISTRY:
        raise ConfigError(f"node type '{spec.type_name}' is registered twice")
    _REGISTRY[spec.type_name] = spec
    return spec


def register_leaf(type_name: str, params: type[BaseModel], category: str) -> Callable[[B], B]:
    """Class decorator registering a leaf behaviour built as ``cls(name, params)``."""

    def decorate(cls: B) -> B:
        def build(
            name: str, p: BaseModel, children: Sequence[py_trees.behaviour.Behaviour]
        ) -> py_trees.behaviour.Behaviour:
            return cls(name, p)  # type: ignore[call-arg]

        register(NodeSpec(type_name, NodeKind.LEAF, params, build, _summary(cls), category))
        return cls

    return decorate


def get(type_name: str) -> NodeSpec | None:
    """The spec of a node type, or None if unknown."""
    return _REGISTRY.get(type_name)


def all_specs() -> list[NodeSpec]:
    """Every registered node type, sorted by category then name."""
    return sorted(_REGISTRY.values(), key=lambda s: (s.category, s.type_name))
