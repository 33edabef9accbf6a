"""Layer rules of DESIGN.md checked on the source: every import of every module points downward.

The check reads each module's syntax tree (nothing is imported), so it also sees imports inside
functions and under ``TYPE_CHECKING``; relative imports are resolved against the module's package.
A failure lists ``path:line: module imports 'name'`` for every offending import.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("ambidex", "skills", "drivers", "behaviours", "executive")
OTHER_LAYERS = ("skills", "drivers", "behaviours", "executive")


@dataclass(frozen=True)
class Rule:
    """What one layer may not import.

    Attributes:
        layer: top-level package the rule applies to.
        forbidden: top-level names (packages or modules) the layer must not import.
        allowed: dotted module prefixes that are exceptions to ``forbidden``.
        reason: the sentence of DESIGN.md or the team brief the rule comes from.
    """

    layer: str
    forbidden: tuple[str, ...]
    allowed: tuple[str, ...] = ()
    reason: str = ""


RULES = (
    Rule(
        "skills",
        ("py_trees", "mujoco", "zenoh", "behaviours", "executive", "drivers"),
        reason="skills are plain numerical code: no py_trees, simulator, zenoh or upper layers",
    ),
    Rule(
        "drivers",
        ("behaviours", "executive", "skills"),
        # Drivers may use kinematics, the tag layout to draw the tag textures they render, and
        # the operator decoders: an operator source decodes next to its stream (as a remote
        # source would in its own process) and publishes typed events, not raw signals.
        allowed=("skills.kinematics", "skills.perception.tag_layout", "skills.operator"),
        reason="drivers import skills only for kinematics, tag layout and operator decoding",
    ),
    Rule(
        "behaviours",
        ("executive", "mujoco", "zenoh"),
        reason="behaviours get drivers from the executive; they never open a simulator or session",
    ),
    Rule(
        "ambidex",
        OTHER_LAYERS,
        reason="ambidex (errors, events, servo records) is the bottom layer every layer imports",
    ),
)


@dataclass(frozen=True)
class ImportSite:
    """One imported module name and where it is imported.

    Attributes:
        path: source file, relative to the repository root.
        line: 1-based line of the import statement.
        module: dotted name of the importing module.
        imported: absolute dotted name of the imported module (or ``module.name`` for
            ``from module import name``, so a submodule import is seen in full).
        statement: the import statement as written, for the failure message.
    """

    path: Path
    line: int
    module: str
    imported: str
    statement: str


def module_name(path: Path) -> str:
    """Dotted module name of a source file under the repository root."""
    parts = list(path.relative_to(REPO_ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def resolve_relative(module: str, is_package: bool, level: int, target: str | None) -> str:
    """Absolute name of ``from <level dots><target> import ...`` written in ``module``."""
    package = module.split(".") if is_package else module.split(".")[:-1]
    base = package[: len(package) - (level - 1)]
    return ".".join([*base, target] if target else base)


def import_sites(path: Path) -> list[ImportSite]:
    """Every module name imported anywhere in one source file."""
    module = module_name(path)
    text = path.read_text(encoding="utf-8")
    tree = ast.parse(text, filename=str(path))
    rel = path.relative_to(REPO_ROOT)
    sites: list[ImportSite] = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Import | ast.ImportFrom):
            continue
        statement = " ".join((ast.get_source_segment(text, node) or "").split())
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            source = node.module or ""
            if node.level:
                source = resolve_relative(module, path.name == "__init__.py", node.level, source)
            names = [f"{source}.{a.name}" if source else a.name for a in node.names]
        sites.extend(ImportSite(rel, node.lineno, module, n, statement) for n in names)
    return sites


def layer_files(layer: str) -> list[Path]:
    """Every Python source file of one top-level package."""
    return sorted((REPO_ROOT / layer).rglob("*.py"))


def matches(name: str, prefix: str) -> bool:
    """True when dotted ``name`` is ``prefix`` or lies inside it."""
    return name == prefix or name.startswith(prefix + ".")


def violations(rule: Rule) -> list[str]:
    """One ``path:line: ...`` line per import statement in ``rule.layer`` that breaks the rule."""
    found: dict[tuple[Path, int], str] = {}
    for path in layer_files(rule.layer):
        for site in import_sites(path):
            bad = any(matches(site.imported, f) for f in rule.forbidden)
            if bad and not any(matches(site.imported, a) for a in rule.allowed):
                found[(site.path, site.line)] = (
                    f"{site.path}:{site.line}: {site.module}: {site.statement}"
                )
    return list(found.values())


def test_every_layer_package_exists_and_has_modules() -> None:
    for layer in LAYERS:
        assert layer_files(layer), f"no Python files under {REPO_ROOT / layer}"


def test_relative_imports_resolve_to_absolute_names() -> None:
    assert resolve_relative("drivers.mujoco.arm", False, 1, "world") == "drivers.mujoco.world"
    assert resolve_relative("drivers.mujoco", True, 1, "arm") == "drivers.mujoco.arm"
    assert resolve_relative("drivers.mujoco.arm", False, 2, None) == "drivers"
    assert resolve_relative("skills.perception.tags", False, 2, "kinematics") == (
        "skills.kinematics"
    )


def test_drivers_exception_admits_only_the_named_skills_modules() -> None:
    (rule,) = (r for r in RULES if r.layer == "drivers")
    allowed = ("skills.kinematics.model", "skills.perception.tag_layout.TagLayout")
    refused = ("skills.perception.tags", "skills.control.dls", "skills", "behaviours.registry")
    for name in allowed:
        assert any(matches(name, a) for a in rule.allowed), name
    for name in refused:
        assert any(matches(name, f) for f in rule.forbidden), name
        assert not any(matches(name, a) for a in rule.allowed), name


@pytest.mark.parametrize("rule", RULES, ids=[r.layer for r in RULES])
def test_layer_imports_only_what_its_rule_allows(rule: Rule) -> None:
    found = violations(rule)
    assert not found, f"{rule.reason}:\n" + "\n".join(found)
