"""Reading a leaf's declared blackboard key every tick without py_trees' per-read bookkeeping.

py_trees' ``Client.exists`` and ``Client.get`` each run the client's access checks and, while a
run records, push an ``ActivityItem`` onto the blackboard's activity stream, which the run's
blackboard log then drops (it keeps writes and unsets: ``executive/blackboard_log.py``); a leaf
that asks ``exists`` and then ``get`` pays both twice. A leaf declares its keys with its client
as before (``register_key``: the validator and py_trees' access rules see them) and reads a key
it polls every tick through a :class:`KeyReader`, which checks the declaration once and then
reads the blackboard's storage directly: one dictionary lookup, the same object ``get`` returns.
Writes stay with the client, so the blackboard log still names the writer.
"""

from __future__ import annotations

from typing import Any, Final

import py_trees
from py_trees.blackboard import Blackboard

from ambidex.errors import ConfigError

MISSING: Final = object()
"""What :meth:`KeyReader.value` returns for a key that is not on the blackboard."""


class KeyReader:
    """Reads one key a py_trees client has registered (for reading or writing).

    Args:
        client: the leaf's blackboard client.
        key: the key as registered (absolute, e.g. ``/box/pose``, or relative to the client's
            namespace).

    Raises:
        ConfigError: the client has not registered ``key`` (register it first: the access
            rules and ``ambidex validate`` read the registrations).
    """

    __slots__ = ("_client", "_name", "key")

    def __init__(self, client: py_trees.blackboard.Client, key: str) -> None:
        if not client.is_registered(key):
            raise ConfigError(
                f"blackboard client '{client.name}' reads '{key}' without registering it; "
                "call register_key(key, access=READ) first"
            )
        self.key = key
        absolute = Blackboard.absolute_name(client.namespace, key)
        self._name: str = client.remappings[absolute]
        # a nested name ("key.attribute") goes through the client, which resolves it
        self._client = client if "." in key else None

    def value(self) -> Any:
        """The key's value (the stored object itself), or :data:`MISSING` when it is not set."""
        if self._client is not None:
            try:
                return self._client.get(self.key)
            except KeyError:
                return MISSING
        return Blackboard.storage.get(self._name, MISSING)
