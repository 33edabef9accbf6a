"""Tree views: unicode text (with statuses after a run) and Graphviz dot / svg (through pydot)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import pydot

from ambidex.errors import ExecutiveError
from executive.nodetable import NodeRow, children_of

SYMBOLS = {"sequence": "→", "selector": "?", "parallel": "⇉"}
KIND_SYMBOLS = {"decorator": "◇", "leaf": "•", "composite": "□"}
STATUS_MARKS = {"SUCCESS": "✔", "FAILURE": "✘", "RUNNING": "●", "INVALID": "-"}
STATUS_COLOURS = {"SUCCESS": "#8fd18f", "FAILURE": "#f08080", "RUNNING": "#f5d76e"}
_MAX_PARAM_TEXT = 60


def _symbol(row: NodeRow) -> str:
    return SYMBOLS.get(row.type, KIND_SYMBOLS.get(row.kind, "•"))


def _params_text(row: NodeRow) -> str:
    parts = [f"{k}={_short(v)}" for k, v in row.params.items()]
    text = ", ".join(parts)
    return text if len(text) <= _MAX_PARAM_TEXT else text[: _MAX_PARAM_TEXT - 1] + "…"


def _short(value: Any) -> str:
    text = str(value)
    return text if len(text) <= 24 else text[:23] + "…"


def render_text(
    rows: Sequence[NodeRow],
    statuses: Sequence[str] | None = None,
    feedback: Sequence[str] | None = None,
    show_params: bool = True,
) -> str:
    """A unicode drawing of the tree, one node per line, with statuses when given."""
    kids = children_of(list(rows))
    lines: list[str] = []

    def label(row: NodeRow) -> str:
        text = f"{_symbol(row)} {row.name}"
        if row.name != row.type:
            text += f" [{row.type}]"
        if show_params and row.params:
            text += f" ({_params_text(row)})"
        if statuses is not None:
            status = statuses[row.id]
            text += f"  {STATUS_MARKS.get(status, '?')} {status}"
            if feedback is not None and feedback[row.id]:
                text += f" — {feedback[row.id]}"
        return text

    def walk(node_id: int, prefix: str, last: bool, root: bool) -> None:
        row = rows[node_id]
        if root:
            lines.append(label(row))
            child_prefix = ""
        else:
            lines.append(prefix + ("└── " if last else "├── ") + label(row))
            child_prefix = prefix + ("    " if last else "│   ")
        children = kids.get(node_id, [])
        for i, child in enumerate(children):
            walk(child, child_prefix, i == len(children) - 1, False)

    for root_id in kids[None]:
        walk(root_id, "", True, True)
    return "\n".join(lines) + "\n"


def to_dot(rows: Sequence[NodeRow], statuses: Sequence[str] | None = None) -> pydot.Dot:
    """A Graphviz graph of the tree (top to bottom), nodes coloured by status when given."""
    graph = pydot.Dot("tree", graph_type="digraph", rankdir="TB")
    graph.set_node_defaults(fontname="Helvetica", fontsize="11")
    shapes = {"composite": "box", "decorator": "hexagon", "leaf": "ellipse"}
    for row in rows:
        label = f"{_symbol(row)} {row.name}"
        if row.name != row.type:
            label += f"\\n[{row.type}]"
        attrs: dict[str, Any] = {"label": label, "shape": shapes.get(row.kind, "ellipse")}
        if statuses is not None and statuses[row.id] in STATUS_COLOURS:
            attrs.update(style="filled", fillcolor=STATUS_COLOURS[statuses[row.id]])
        graph.add_node(pydot.Node(f"n{row.id}", **attrs))
        if row.parent is not None:
            graph.add_edge(pydot.Edge(f"n{row.parent}", f"n{row.id}"))
    return graph


def render_dot(rows: Sequence[NodeRow], statuses: Sequence[str] | None = None) -> str:
    """The dot source of the tree."""
    return str(to_dot(rows, statuses).to_string())


def render_svg(rows: Sequence[NodeRow], statuses: Sequence[str] | None = None) -> str:
    """The tree drawn as SVG by Graphviz ``dot``.

    Raises:
        ExecutiveError: Graphviz is not installed (install the Debian ``graphviz`` package).
    """
    try:
        data = to_dot(rows, statuses).create(format="svg")
    except FileNotFoundError as e:
        raise ExecutiveError(
            "drawing svg needs Graphviz 'dot'; install the Debian package 'graphviz'"
        ) from e
    return data.decode("utf-8") if isinstance(data, bytes) else str(data)
