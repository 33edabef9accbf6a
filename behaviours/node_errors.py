"""The failure policy at the tick: a leaf's exception leaves it as a ``NodeExecutionError``.

BehaviorTree.CPP wraps an exception thrown inside a node's tick in ``NodeExecutionError`` naming
the node; ambidex does the same for every registered leaf class. ``guard_leaf_class`` replaces
the class's ``tick`` and ``stop`` by copies of py_trees' own (``Behaviour.tick``,
``Behaviour.stop``, py_trees 2.2) whose calls of ``initialise``, ``update`` and ``terminate``
sit inside one ``try``. It replaces rather than wraps, so a tick runs the same number of Python
frames as py_trees' and a ``try`` that does not raise costs nothing (Python 3.11 zero-cost
exceptions): ``bench/tick_overhead.py`` measures the ratio against plain py_trees. The node
path is built only when something raised. The debug lines py_trees logs are built only when its
logging level is DEBUG (an f-string per tick and leaf otherwise: 0.7 us each). See
docs/architecture.md, "Failure policy".
"""

from __future__ import annotations

from collections.abc import Iterator

import py_trees
import py_trees.logging as py_trees_logging
from py_trees.common import Status

from ambidex.errors import ConfigError, NodeExecutionError

_INFO = py_trees_logging.Level.INFO
"""py_trees' ``Logger.debug`` prints when ``py_trees.logging.level < INFO``."""
_GUARDED = "_ambidex_guarded_type"
"""Class attribute holding the registered type name of a guarded leaf class."""


def node_path(node: py_trees.behaviour.Behaviour) -> str:
    """The node's path from the root: its ancestors' names and its own, ``/``-separated."""
    names: list[str] = []
    at: py_trees.behaviour.Behaviour | None = node
    while at is not None:
        names.append(at.name)
        at = at.parent
    return "/" + "/".join(reversed(names))


def node_execution_error(
    node: py_trees.behaviour.Behaviour, error: Exception
) -> NodeExecutionError:
    """The error that names ``node`` (its path and registered type) and what it raised."""
    node_type = getattr(type(node), _GUARDED, None) or type(node).__name__
    return NodeExecutionError(node_path(node), node_type, type(error).__name__, str(error))


def _guarded_tick(self: py_trees.behaviour.Behaviour) -> Iterator[py_trees.behaviour.Behaviour]:
    """py_trees' ``Behaviour.tick`` with the leaf's own calls inside one ``try``."""
    if py_trees_logging.level < _INFO:
        self.logger.debug(f"{self.__class__.__name__}.tick()")
    try:
        if self.status != Status.RUNNING:
            self.initialise()
        new_status = self.update()
        if type(new_status) is not Status:  # the members are its only instances (no hash)
            self.logger.error(
                f"A behaviour returned an invalid status, setting to INVALID "
                f"[{new_status}][{self.name}]"
            )
            new_status = Status.INVALID
        if new_status != Status.RUNNING:
            self.stop(new_status)
    except NodeExecutionError:
        raise
    except Exception as e:
        raise node_execution_error(self, e) from e
    self.status = new_status
    yield self


def _guarded_stop(self: py_trees.behaviour.Behaviour, new_status: Status) -> None:
    """py_trees' ``Behaviour.stop`` with ``terminate`` inside a ``try`` (halts from parents)."""
    if py_trees_logging.level < _INFO:
        self.logger.debug(f"{self.__class__.__name__}.stop({self.status}->{new_status})")
    try:
        self.terminate(new_status)
    except NodeExecutionError:
        raise
    except Exception as e:
        raise node_execution_error(self, e) from e
    self.status = new_status
    self.iterator = self.tick()


def guard_leaf_class(cls: type[py_trees.behaviour.Behaviour], type_name: str) -> None:
    """Install the guarded ``tick`` and ``stop`` on a leaf class (once; subclasses inherit).

    Raises:
        ConfigError: the class overrides ``tick`` or ``stop`` itself (a leaf implements
            ``initialise``/``update``/``terminate``; the py_trees lifecycle says so too).
    """
    base = py_trees.behaviour.Behaviour
    for method, guarded in (("tick", _guarded_tick), ("stop", _guarded_stop)):
        own = getattr(cls, method)
        if own is not getattr(base, method) and own is not guarded:
            raise ConfigError(
                f"leaf class {cls.__qualname__} ('{type_name}') overrides {method}(); implement "
                "initialise/update/terminate instead, so the failure policy can name the node"
            )
    cls.tick = _guarded_tick  # type: ignore[method-assign]
    cls.stop = _guarded_stop  # type: ignore[method-assign]
    if _GUARDED not in cls.__dict__:
        setattr(cls, _GUARDED, type_name)
