"""The EMG command classes of system C and the events they stand for."""

from __future__ import annotations

from collections.abc import Mapping
from enum import StrEnum
from typing import Any


class EmgClass(StrEnum):
    """What one 0.5 s window of two-channel EMG says."""

    REST = "rest"
    WEAK_FLEXION = "weak_flexion"
    WEAK_EXTENSION = "weak_extension"
    STRONG_FLEXION = "strong_flexion"


ADJUST_DIRECTION: Mapping[EmgClass, int] = {
    EmgClass.WEAK_FLEXION: +1,
    EmgClass.WEAK_EXTENSION: -1,
}
"""Sign of the hand's motion along its approach axis: flexion advances toward the object."""


def event_for_class(emg_class: EmgClass) -> tuple[str, dict[str, Any]] | None:
    """Event name and payload for a class: ``adjust`` (with ``direction``), ``grasp``, or None."""
    if emg_class == EmgClass.STRONG_FLEXION:
        return "grasp", {"emg_class": emg_class.value}
    if emg_class in ADJUST_DIRECTION:
        return "adjust", {"emg_class": emg_class.value, "direction": ADJUST_DIRECTION[emg_class]}
    return None


def class_of_event(name: str, payload: Mapping[str, Any]) -> EmgClass | None:
    """The EMG class an event stands for, from any source (EMG decoder, keyboard, timeline).

    An event carrying ``emg_class`` in its payload is that class; otherwise ``grasp`` is strong
    flexion and ``adjust`` is weak flexion or extension by the sign of ``direction``.
    """
    raw = payload.get("emg_class")
    if raw is not None:
        try:
            return EmgClass(raw)
        except ValueError:
            return None
    if name == "grasp":
        return EmgClass.STRONG_FLEXION
    if name == "adjust":
        direction = payload.get("direction", 0)
        if isinstance(direction, int | float) and direction > 0:
            return EmgClass.WEAK_FLEXION
        if isinstance(direction, int | float) and direction < 0:
            return EmgClass.WEAK_EXTENSION
    return None
