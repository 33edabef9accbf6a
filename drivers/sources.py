"""Registry of operator-signal sections in timeline files (``ambidex run --events FILE``).

A timeline file is YAML with top-level sections. The executive reads ``events:`` itself (discrete
events at times or on blackboard conditions); every other section names a source kind registered
here, e.g. ``skeleton:`` (scripted skeleton keyframes -> gesture events and the box-pose command)
or ``emg:`` (a scripted activation profile -> synthetic EMG -> EMG class events). A factory turns
the section's data into an ``EventSource`` that the runner polls before every tick.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from ambidex.errors import ConfigError
from ambidex.events import EventSource

SourceFactory = Callable[[Any, Path, int], EventSource]
"""``factory(section_data, timeline_path, seed) -> EventSource``; raises ConfigError on bad data."""

_SECTIONS: dict[str, SourceFactory] = {}
_SOURCE_MODULES: tuple[str, ...] = ("drivers.operator",)


def register_section(key: str) -> Callable[[SourceFactory], SourceFactory]:
    """Decorator registering the source factory for timeline section ``key``."""

    def decorate(factory: SourceFactory) -> SourceFactory:
        if key in _SECTIONS:
            raise ConfigError(f"timeline section '{key}' is registered twice")
        _SECTIONS[key] = factory
        return factory

    return decorate


def _load_source_modules() -> None:
    for module in _SOURCE_MODULES:
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as e:
            if e.name is not None and module.startswith(e.name):
                continue
            raise


def section_names() -> list[str]:
    """Every registered section key, sorted."""
    _load_source_modules()
    return sorted(_SECTIONS)


def build_source(key: str, data: Any, path: Path, seed: int) -> EventSource:
    """Build the source of one timeline section.

    Raises:
        ConfigError: unknown section (the message lists the known ones) or bad section data.
    """
    _load_source_modules()
    if key not in _SECTIONS:
        known = ", ".join(["events", *sorted(_SECTIONS)])
        raise ConfigError(f"{path}: unknown timeline section '{key}'; known sections: {known}")
    return _SECTIONS[key](data, path, seed)


def known_sections() -> Mapping[str, SourceFactory]:
    """Read-only view of the registered sections."""
    _load_source_modules()
    return dict(_SECTIONS)
