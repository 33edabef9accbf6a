"""Registry of scenes: a scene name and a seed build a ``World`` (``ambidex run --scene NAME``).

Scene modules register a factory with ``@register_scene("name")``; ``build_world`` imports the
MuJoCo scenes lazily so that loading or drawing a tree never needs the simulator.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from ambidex.errors import ConfigError
from ambidex.registry import Registry
from drivers.interfaces import World

SceneFactory = Callable[..., World]
"""``factory(seed: int, options: Mapping[str, Any]) -> World``."""

_SCENES: Registry[SceneFactory] = Registry("scene", ("drivers.mujoco.scenes",))


def register_scene(name: str) -> Callable[[SceneFactory], SceneFactory]:
    """Decorator registering a scene factory under ``name``."""
    return _SCENES.register(name)


def scene_names() -> list[str]:
    """Every registered scene name, sorted."""
    return _SCENES.names()


def scene_factories() -> dict[str, SceneFactory]:
    """A copy of the scene name -> factory table (their docstrings describe the scenes)."""
    return _SCENES.factories()


def build_world(name: str, seed: int = 0, options: Mapping[str, Any] | None = None) -> World:
    """Build the world of scene ``name`` with every random choice drawn from ``seed``.

    Args:
        name: a registered scene name.
        seed: the seed for object poses, sizes, masses, noise.
        options: scene options (fault hooks, dead time...) as documented by each scene.

    Raises:
        ConfigError: unknown scene (the message lists the known ones).
    """
    factory = _SCENES.find(name)
    if factory is None:
        raise ConfigError(f"unknown scene '{name}'; known scenes: {', '.join(scene_names())}")
    return factory(seed, dict(options or {}))
