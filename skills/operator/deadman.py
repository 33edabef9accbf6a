"""Operator dead-man check: teleoperation stays enabled only while commands keep arriving."""

from __future__ import annotations

from dataclasses import dataclass

from ambidex.errors import SkillError


@dataclass(frozen=True)
class DeadmanStatus:
    """Result of one check.

    Attributes:
        alive: a command fresh enough (or the start-up grace not over yet).
        age_s: time since the newest command [s], or since the check started if none came.
        seen: at least one command arrived since the check started.
    """

    alive: bool
    age_s: float
    seen: bool


class DeadmanMonitor:
    """Fails once no command newer than ``timeout_s`` is available.

    Args:
        timeout_s: largest allowed command age [s]. Teleoperation in Kruse et al. stops on lost
            tracking; 0.5 s is 15 frames of a 30 Hz tracker, longer than a dropped frame or two.
    """

    def __init__(self, timeout_s: float = 0.5) -> None:
        if timeout_s <= 0:
            raise SkillError(f"dead-man timeout must be > 0 s, got {timeout_s}")
        self.timeout_s = timeout_s
        self._start_s = 0.0

    def start(self, now_s: float) -> None:
        """Start watching: commands older than ``now_s - timeout_s`` never count."""
        self._start_s = now_s

    def check(self, now_s: float, command_stamp_s: float | None) -> DeadmanStatus:
        """Whether the operator is still commanding at ``now_s``."""
        fresh_floor = self._start_s - self.timeout_s
        if command_stamp_s is None or command_stamp_s < fresh_floor:
            age = now_s - self._start_s
            return DeadmanStatus(age <= self.timeout_s, age, False)
        age = now_s - command_stamp_s
        return DeadmanStatus(age <= self.timeout_s, age, True)
