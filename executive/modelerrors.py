"""Pydantic validation errors mapped onto YAML positions (the key's or the value's mark)."""

from __future__ import annotations

from typing import Any

import yaml
from pydantic import ValidationError

from executive.diagnostics import Mark, Problems
from executive.parameters import suggest
from executive.yamlsource import YamlFile


def report_validation(
    problems: Problems,
    yf: YamlFile,
    error: ValidationError,
    mark: Mark,
    key_marks: dict[str, Mark],
    value_nodes: dict[str, yaml.Node],
    what: str,
    known: list[str],
    skip: set[str] | None = None,
) -> None:
    """Record one problem per pydantic error.

    Args:
        mark: where the validated mapping is named (a node's type key); missing fields go here.
        key_marks: mark of each key as written; unknown fields are reported there.
        value_nodes: YAML node of each value; wrong values are reported at the (nested) value.
        what: how the validated thing is named in messages, e.g. ``'wait'``.
        known: the model's field names (for "did you mean").
        skip: fields whose problems are already reported (an undefined ``$name``).
    """
    for err in error.errors(include_url=False):
        loc = err["loc"]
        field_name = str(loc[0]) if loc else ""
        if skip and field_name in skip:
            continue
        message = err["msg"].removeprefix("Value error, ")
        if not loc:
            problems.add(mark, f"{what}: {message}")
        elif err["type"] == "extra_forbidden":
            problems.add(
                key_marks.get(field_name, mark),
                f"unknown parameter '{field_name}' for {what}{suggest(field_name, known)}",
            )
        elif err["type"] == "missing":
            problems.add(mark, f"missing required parameter '{field_name}' for {what}")
        else:
            where = value_mark(yf, value_nodes.get(field_name), loc[1:], mark)
            dotted = ".".join(str(p) for p in loc) or "parameters"
            problems.add(where, f"parameter '{dotted}' of {what}: {message} (got {err['input']!r})")


def value_mark(yf: YamlFile, node: yaml.Node | None, rest: tuple[Any, ...], default: Mark) -> Mark:
    """The mark of the value at path ``rest`` inside ``node`` (as deep as it exists)."""
    if node is None:
        return default
    for part in rest:
        if isinstance(node, yaml.SequenceNode) and isinstance(part, int):
            if part >= len(node.value):
                break
            node = node.value[part]
        elif isinstance(node, yaml.MappingNode):
            match = [v for k, v in node.value if getattr(k, "value", None) == part]
            if not match:
                break
            node = match[0]
        else:
            break
    return yf.mark(node)
