"""Node registries are instances: discovery builds the default, tests build their own."""

from __future__ import annotations

import py_trees
import pytest
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict

from ambidex.errors import ConfigError, NodeExecutionError
from behaviours.node_errors import guard_leaf_class
from behaviours.registry import NodeRegistry, declarations_version, is_declared, register_leaf
from executive.discovery import build_registry, default_registry


class _NoParams(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def test_a_fresh_registry_holds_only_what_was_added_to_it() -> None:
    mine = NodeRegistry()

    @mine.leaf("test_only_here", _NoParams, category="test")
    class OnlyHere(py_trees.behaviour.Behaviour):
        """A leaf of one registry."""

        def __init__(self, name: str, params: _NoParams) -> None:
            super().__init__(name)

        def update(self) -> Status:
            return Status.SUCCESS

    assert mine.names() == ["test_only_here"]
    assert "test_only_here" not in default_registry()
    assert not is_declared("test_only_here")
    spec = mine.get("test_only_here")
    assert spec is not None and spec.summary == "A leaf of one registry."


def test_a_name_twice_in_one_registry_is_a_configuration_error() -> None:
    base = default_registry().get("success")
    assert base is not None
    mine = NodeRegistry([base])
    with pytest.raises(ConfigError, match="node type 'success' is registered twice"):
        mine.register(base)


def test_build_registry_gives_a_new_instance_with_every_declared_type() -> None:
    fresh = build_registry()
    assert fresh is not default_registry()
    assert fresh.names() == default_registry().names()
    assert len(fresh) > 20


def test_a_type_declared_after_discovery_is_in_the_rebuilt_default_registry() -> None:
    before, version = default_registry(), declarations_version()

    @register_leaf("test_declared_late", _NoParams, category="test")
    class Late(py_trees.behaviour.Behaviour):
        """Declared by a test after discovery."""

        def __init__(self, name: str, params: _NoParams) -> None:
            super().__init__(name)

    assert declarations_version() == version + 1
    after = default_registry()
    assert after is not before and "test_declared_late" in after
    assert "test_declared_late" not in before


def test_another_module_declaring_a_known_name_is_refused() -> None:
    class Impostor(py_trees.behaviour.Behaviour):
        """Same name as a core leaf."""

    Impostor.__module__ = "somewhere.else"
    with pytest.raises(ConfigError, match="'success' is registered twice"):
        register_leaf("success", _NoParams, category="test")(Impostor)


def test_a_leaf_class_that_overrides_tick_cannot_be_registered() -> None:
    class OwnTick(py_trees.behaviour.Behaviour):
        def tick(self):  # type: ignore[no-untyped-def]
            yield self

    with pytest.raises(ConfigError, match="overrides tick"):
        guard_leaf_class(OwnTick, "own_tick")


def test_an_exception_in_terminate_during_a_halt_names_the_node() -> None:
    class BadHalt(py_trees.behaviour.Behaviour):
        def update(self) -> Status:
            return Status.RUNNING

        def terminate(self, new_status: Status) -> None:
            if new_status is Status.INVALID:
                raise RuntimeError("brake did not engage")

    guard_leaf_class(BadHalt, "bad_halt")
    leaf = BadHalt("arm_stop")
    root = py_trees.composites.Sequence("root", memory=False, children=[leaf])
    root.tick_once()
    with pytest.raises(NodeExecutionError) as caught:
        root.stop(Status.INVALID)
    assert caught.value.node_path == "/root/arm_stop"
    assert str(caught.value) == (
        "node '/root/arm_stop' (bad_halt) raised RuntimeError: brake did not engage"
    )


def test_a_guarded_leaf_logs_py_trees_debug_lines_only_at_the_debug_level(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    class Quiet(py_trees.behaviour.Behaviour):
        def update(self) -> Status:
            return Status.SUCCESS

    guard_leaf_class(Quiet, "quiet")
    leaf = Quiet("q")
    logged: list[str] = []
    monkeypatch.setattr(leaf.logger, "debug", logged.append)
    leaf.tick_once()
    assert logged == []  # the default level (INFO) builds no debug line
    monkeypatch.setattr(py_trees.logging, "level", py_trees.logging.Level.DEBUG)
    leaf.tick_once()
    assert logged == ["Quiet.tick()", "Quiet.stop(Status.SUCCESS->Status.SUCCESS)"]


def test_a_guarded_leaf_returning_no_status_ends_invalid() -> None:
    class NoStatus(py_trees.behaviour.Behaviour):
        def update(self) -> Status:
            return "SUCCESS"  # type: ignore[return-value]

    guard_leaf_class(NoStatus, "no_status")
    leaf = NoStatus("n")
    leaf.tick_once()
    assert leaf.status is Status.INVALID
