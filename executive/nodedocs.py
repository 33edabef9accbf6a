"""``ambidex nodes``: every node type with its parameters, read from the parameter models."""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

from pydantic import BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from ambidex.errors import ConfigError
from behaviours.registry import BLACKBOARD_EXTRA, NodeSpec
from executive.discovery import load_node_types
from executive.parameters import suggest

_CONSTRAINTS = ("gt", "ge", "lt", "le", "min_length", "max_length", "multiple_of")


def parameter_rows(model: type[BaseModel]) -> list[dict[str, Any]]:
    """One mapping per parameter: name, type, default, constraints, blackboard, description."""
    rows = []
    for name, info in model.model_fields.items():
        rows.append(
            {
                "name": name,
                "type": _type_text(info),
                "required": info.is_required(),
                "default": None if info.is_required() else _default(info),
                "constraints": _constraints(info),
                "blackboard": _blackboard(info),
                "description": info.description or "",
            }
        )
    return rows


def _default(info: FieldInfo) -> Any:
    if info.default is PydanticUndefined and info.default_factory is not None:
        return info.get_default(call_default_factory=True)
    value = info.default
    return getattr(value, "value", value)


def _type_text(info: FieldInfo) -> str:
    annotation = info.annotation
    if annotation is None:
        return "any"
    text = getattr(annotation, "__name__", None) if isinstance(annotation, type) else None
    if text is None:
        text = str(annotation).replace("typing.", "")
    if isinstance(annotation, type) and hasattr(annotation, "__members__"):
        text = "|".join(str(m.value) for m in annotation.__members__.values())
    return text


def _constraints(info: FieldInfo) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for meta in info.metadata:
        for name in _CONSTRAINTS:
            value = getattr(meta, name, None)
            if value is not None:
                out[name] = value
    return out


def _blackboard(info: FieldInfo) -> str:
    extra = info.json_schema_extra
    if isinstance(extra, dict) and BLACKBOARD_EXTRA in extra:
        return str(extra[BLACKBOARD_EXTRA])
    return ""


def _selected(types: Sequence[str]) -> list[NodeSpec]:
    specs = load_node_types()
    if not types:
        return specs
    by_name = {s.type_name: s for s in specs}
    missing = [t for t in types if t not in by_name]
    if missing:
        raise ConfigError(f"unknown node type '{missing[0]}'{suggest(missing[0], list(by_name))}")
    return [by_name[t] for t in types]


def describe(types: Sequence[str], fmt: str) -> str:
    """Documentation of the node types (all when ``types`` is empty) as text, json or markdown."""
    specs = _selected(types)
    if fmt == "json":
        data = [
            {
                "type": s.type_name,
                "kind": str(s.kind),
                "category": s.category,
                "summary": s.summary,
                "parameters": parameter_rows(s.params),
            }
            for s in specs
        ]
        return json.dumps(data, indent=1, default=str) + "\n"
    lines: list[str] = []
    for spec in specs:
        kind = {"composite": "composite, 1+ children", "decorator": "decorator, 1 child"}.get(
            str(spec.kind), "leaf"
        )
        if fmt == "markdown":
            lines.append(f"### `{spec.type_name}` ({spec.category}, {kind})\n\n{spec.summary}\n")
            rows = parameter_rows(spec.params)
            if rows:
                lines.append("| parameter | type | default | constraints | description |")
                lines.append("|---|---|---|---|---|")
                for r in rows:
                    lines.append(
                        f"| `{r['name']}` | {r['type']} | {_default_text(r)} | "
                        f"{_constraint_text(r)} | {r['description']} |"
                    )
                lines.append("")
            continue
        lines.append(f"{spec.type_name}  [{spec.category}, {kind}]  {spec.summary}")
        for r in parameter_rows(spec.params):
            extra = _constraint_text(r)
            lines.append(
                f"    {r['name']}: {r['type']} = {_default_text(r)}"
                + (f"  ({extra})" if extra else "")
                + (f"  — {r['description']}" if r["description"] else "")
            )
    return "\n".join(lines) + "\n"


def _default_text(row: dict[str, Any]) -> str:
    return "required" if row["required"] else repr(row["default"])


def _constraint_text(row: dict[str, Any]) -> str:
    symbols = {"gt": ">", "ge": ">=", "lt": "<", "le": "<="}
    parts = [f"{symbols.get(k, k + ' ')}{v}" for k, v in row["constraints"].items()]
    if row["blackboard"]:
        parts.append(f"blackboard {row['blackboard']}")
    return ", ".join(parts)
