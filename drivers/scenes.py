"""Registry of scenes: a scene name and a seed build a ``World`` (``ambidex run --scene NAME``).

Scene modules register a factory with ``@register_scene("name")``; ``build_world`` imports the
MuJoCo scenes lazily so that loading or drawing a tree never needs the simulator.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any

from ambidex.errors import ConfigError
from drivers.interfaces import World

SceneFactory = Callable[..., World]
"""``factory(seed: int, options: Mapping[str, Any]) -> World``."""

_SCENES: dict[str, SceneFactory] = {}
_SCENE_MODULES: tuple[str, ...] = ("drivers.mujoco.scenes",)


def register_scene(name: str) -> Callable[[SceneFactory], SceneFactory]:
    """Decorator registering a scene factory under ``name``."""

    def decorate(factory: SceneFactory) -> SceneFactory:
        if name in _SCENES:
            raise ConfigError(f"scene '{name}' is registered twice")
        _SCENES[name] = factory
        return factory

    return decorate


def _load_scene_modules() -> None:
    for module in _SCENE_MODULES:
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as e:
            if e.name is not None and module.startswith(e.name):
                continue
            raise


def scene_names() -> list[str]:
    """Every registered scene name, sorted."""
    _load_scene_modules()
    return sorted(_SCENES)


def build_world(name: str, seed: int = 0, options: Mapping[str, Any] | None = None) -> World:
    """Build the world of scene ``name`` with every random choice drawn from ``seed``.

    Args:
        name: a registered scene name.
        seed: the seed for object poses, sizes, masses, noise.
        options: scene options (fault hooks, dead time...) as documented by each scene.

    Raises:
        ConfigError: unknown scene (the message lists the known ones).
    """
    _load_scene_modules()
    if name not in _SCENES:
        raise ConfigError(f"unknown scene '{name}'; known scenes: {', '.join(sorted(_SCENES))}")
    return _SCENES[name](seed, dict(options or {}))
