"""A registry of named factories whose providers are imported only when first asked for.

Scenes (``drivers.scenes``) and timeline sections (``drivers.sources``) are registries: modules
register a factory under a name with a decorator, and the registry imports its provider modules
lazily so that loading or drawing a tree never pays for a simulator.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Generic, TypeVar

from ambidex.errors import ConfigError

F = TypeVar("F", bound=Callable[..., object])


class Registry(Generic[F]):
    """Factories of one kind by name.

    Args:
        kind: what the names name, for messages ("scene", "timeline section").
        provider_modules: modules that register factories when imported; a provider that is not
            installed (its own top-level package missing) is skipped.
    """

    def __init__(self, kind: str, provider_modules: tuple[str, ...]) -> None:
        self.kind = kind
        self._provider_modules = provider_modules
        self._factories: dict[str, F] = {}
        self._loaded = False

    def register(self, name: str) -> Callable[[F], F]:
        """Decorator registering a factory under ``name``; a name registered twice is an error."""

        def decorate(factory: F) -> F:
            if name in self._factories:
                raise ConfigError(f"{self.kind} '{name}' is registered twice")
            self._factories[name] = factory
            return factory

        return decorate

    def _load_providers(self) -> None:
        if self._loaded:
            return
        self._loaded = True
        for module in self._provider_modules:
            try:
                importlib.import_module(module)
            except ModuleNotFoundError as e:
                if e.name is not None and module.startswith(e.name):
                    continue
                raise

    def names(self) -> list[str]:
        """Every registered name, sorted."""
        self._load_providers()
        return sorted(self._factories)

    def find(self, name: str) -> F | None:
        """The factory registered under ``name``, or None (the caller names the choices)."""
        self._load_providers()
        return self._factories.get(name)

    def factories(self) -> dict[str, F]:
        """A copy of the name -> factory table."""
        self._load_providers()
        return dict(self._factories)
