"""The flat node table shared by recordings, replay and the views (depth-first order = ids)."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from executive.tree import LoadedTree, NodeDecl


@dataclass(frozen=True)
class NodeRow:
    """One node of a tree as drawn and recorded.

    Attributes:
        id: depth-first index (the root is 0).
        name: unique node name.
        type: node type name.
        kind: leaf, composite or decorator.
        parent: parent id, or None for the root.
        params: parameter values (JSON).
        file: the tree file the node was written in.
        line: line of its type key in that file.
    """

    id: int
    name: str
    type: str
    kind: str
    parent: int | None
    params: dict[str, Any]
    file: str
    line: int


def node_table(tree: LoadedTree) -> list[NodeRow]:
    """Rows for every node of a loaded tree, depth first."""
    rows: list[NodeRow] = []

    def walk(decl: NodeDecl, parent: int | None) -> None:
        index = len(rows)
        rows.append(
            NodeRow(
                id=index,
                name=decl.name,
                type=decl.type_name,
                kind=str(decl.kind),
                parent=parent,
                params=decl.params.model_dump(mode="json"),
                file=str(decl.mark.path),
                line=decl.mark.line,
            )
        )
        for child in decl.children:
            walk(child, index)

    walk(tree.root, None)
    return rows


def children_of(rows: list[NodeRow]) -> dict[int | None, list[int]]:
    """Child ids of every id (and of None: the root)."""
    out: dict[int | None, list[int]] = {None: []}
    for row in rows:
        out.setdefault(row.id, [])
        out.setdefault(row.parent, []).append(row.id)
    return out


def write_table(rows: list[NodeRow], path: Path) -> None:
    """Write rows as JSON."""
    path.write_text(json.dumps([asdict(r) for r in rows], indent=1) + "\n", encoding="utf-8")


def read_table(path: Path) -> list[NodeRow]:
    """Read rows written by ``write_table``."""
    return [NodeRow(**row) for row in json.loads(path.read_text(encoding="utf-8"))]
