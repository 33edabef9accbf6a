"""Registry of operator-signal sections in timeline files (``ambidex run --events FILE``).

A timeline file is YAML with top-level sections. The executive reads ``events:`` itself (discrete
events at times or on blackboard conditions); every other section names a source kind registered
here, e.g. ``skeleton:`` (scripted skeleton keyframes -> gesture events and the box-pose command)
or ``emg:`` (a scripted activation profile -> synthetic EMG -> EMG class events). A factory turns
the section's data into an ``EventSource`` that the runner polls before every tick.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from ambidex.errors import ConfigError
from ambidex.events import EventSource
from ambidex.registry import Registry

SourceFactory = Callable[[Any, Path, int], EventSource]
"""``factory(section_data, timeline_path, seed) -> EventSource``; raises ConfigError on bad data."""

_SECTIONS: Registry[SourceFactory] = Registry("timeline section", ("drivers.operator",))


def register_section(key: str) -> Callable[[SourceFactory], SourceFactory]:
    """Decorator registering the source factory for timeline section ``key``."""
    return _SECTIONS.register(key)


def section_names() -> list[str]:
    """Every registered section key, sorted."""
    return _SECTIONS.names()


def build_source(key: str, data: Any, path: Path, seed: int) -> EventSource:
    """Build the source of one timeline section.

    Raises:
        ConfigError: unknown section (the message lists the known ones) or bad section data.
    """
    factory = _SECTIONS.find(key)
    if factory is None:
        known = ", ".join(["events", *section_names()])
        raise ConfigError(f"{path}: unknown timeline section '{key}'; known sections: {known}")
    return factory(data, path, seed)


def known_sections() -> Mapping[str, SourceFactory]:
    """Read-only view of the registered sections."""
    return _SECTIONS.factories()
