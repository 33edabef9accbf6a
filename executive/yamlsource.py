"""YAML read as a node graph, so that every key and value keeps its line and column."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from executive.diagnostics import Mark, Problems


class YamlFile:
    """A YAML file composed into nodes (not constructed), with helpers to reach marks."""

    def __init__(self, path: Path, root: yaml.Node | None) -> None:
        self.path = path
        self.root = root
        self._constructor = yaml.SafeLoader("")

    @classmethod
    def read(cls, path: Path, problems: Problems, at: Mark | None = None) -> YamlFile | None:
        """Compose ``path``; a missing file or a syntax error is recorded and gives None."""
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as e:
            problems.add(at or Mark(path, 1, 1), f"cannot read '{path}': {e.strerror}")
            return None
        return cls.parse(path, text, problems)

    @classmethod
    def parse(cls, path: Path, text: str, problems: Problems) -> YamlFile | None:
        """Compose YAML text; a syntax error is recorded and gives None."""
        try:
            root = yaml.compose(text, Loader=yaml.SafeLoader)
        except yaml.MarkedYAMLError as e:
            mark = e.problem_mark or e.context_mark
            problem = e.problem or e.context or "invalid YAML"
            problems.add(Mark.of(path, mark), f"YAML syntax error: {problem}")
            return None
        except yaml.YAMLError as e:
            problems.add(Mark(path, 1, 1), f"YAML error: {e}")
            return None
        return cls(path, root)

    def mark(self, node: yaml.Node) -> Mark:
        """Where a node starts."""
        return Mark.of(self.path, node.start_mark)

    def value(self, node: yaml.Node) -> Any:
        """The Python value of a node (plain YAML types)."""
        return self._constructor.construct_object(node, deep=True)

    def items(
        self, node: yaml.MappingNode, problems: Problems
    ) -> list[tuple[str, yaml.Node, yaml.Node]]:
        """Key text, key node and value node of a mapping; duplicate or non-text keys recorded."""
        seen: dict[str, Mark] = {}
        out: list[tuple[str, yaml.Node, yaml.Node]] = []
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                problems.add(self.mark(key_node), "mapping keys must be plain names")
                continue
            key = str(key_node.value)
            if key in seen:
                problems.add(
                    self.mark(key_node), f"duplicate key '{key}' (first at line {seen[key].line})"
                )
                continue
            seen[key] = self.mark(key_node)
            out.append((key, key_node, value_node))
        return out


def is_null(node: yaml.Node) -> bool:
    """Whether a node is YAML null (``~``, ``null`` or empty)."""
    return isinstance(node, yaml.ScalarNode) and node.tag == "tag:yaml.org,2002:null"
