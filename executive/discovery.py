"""Node-type discovery: import every module under the ``behaviours`` package, read the registry.

There is no central list of node types: a leaf module registers its types when imported.
"""

from __future__ import annotations

import importlib
import pkgutil

import behaviours
from ambidex.errors import ConfigError
from behaviours import registry

_loaded = False


def load_node_types() -> list[registry.NodeSpec]:
    """Import every ``behaviours`` module once and return every registered node type.

    Raises:
        ConfigError: a behaviours module failed to import (the message names it).
    """
    global _loaded
    if not _loaded:
        for info in pkgutil.walk_packages(behaviours.__path__, prefix="behaviours.", onerror=_fail):
            try:
                importlib.import_module(info.name)
            except (ImportError, SyntaxError) as e:
                raise ConfigError(f"cannot import node module '{info.name}': {e}") from e
        _loaded = True
    return registry.all_specs()


def _fail(name: str) -> None:
    raise ConfigError(f"cannot import node package '{name}'")


def node_type_names() -> list[str]:
    """Every registered node type name, sorted."""
    return sorted(spec.type_name for spec in load_node_types())
