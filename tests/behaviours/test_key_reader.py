"""``KeyReader`` reads a declared key as the client's ``get`` does, without an activity item."""

from __future__ import annotations

from collections.abc import Iterator

import py_trees
import pytest
from py_trees.blackboard import Blackboard

from ambidex.errors import ConfigError
from behaviours.key_reader import MISSING, KeyReader


@pytest.fixture(autouse=True)
def clean_blackboard() -> Iterator[None]:
    Blackboard.clear()
    Blackboard.enable_activity_stream()
    yield
    Blackboard.disable_activity_stream()
    Blackboard.clear()


def _client(access: py_trees.common.Access) -> py_trees.blackboard.Client:
    client = py_trees.blackboard.Client(name="leaf")
    client.register_key("/box/pose", access=access)
    return client


def test_key_reader_gives_the_stored_object_or_missing_and_logs_no_read() -> None:
    client = _client(py_trees.common.Access.READ)
    reader = KeyReader(client, "/box/pose")
    assert reader.value() is MISSING
    value = object()
    Blackboard.set("/box/pose", value)
    stream = Blackboard.activity_stream
    assert stream is not None
    stream.clear()
    assert reader.value() is value
    assert stream.data == []  # the client's get would have pushed a READ item
    assert client.get("/box/pose") is value and len(stream.data) == 1


def test_key_reader_reads_a_key_registered_for_writing_and_refuses_an_undeclared_one() -> None:
    client = _client(py_trees.common.Access.WRITE)
    client.set("/box/pose", 3)
    assert KeyReader(client, "/box/pose").value() == 3
    with pytest.raises(ConfigError, match="without registering"):
        KeyReader(client, "/box/other")
