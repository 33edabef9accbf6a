"""Servo stalls of a free-running served world, and what held the world's lock meanwhile.

A ``--realtime`` world (``drivers/zenoh/world_server.py``) advances one servo period per period
of wall time in its own thread; every request (a step, an open, a command, a camera snapshot)
takes the world's lock between two servo steps. A request that holds the lock longer than one
servo period stalls the servo loop: the arms' controllers skip periods and, for long enough, the
watchdog holds every arm. ``ServoWatch`` counts both sides:

- ``held(what, duration_s, cpu_s)``: a request held the lock for ``duration_s`` [s] of wall
  time and ``cpu_s`` of its thread's CPU; one longer than a period is counted, and logged with
  its key: always when its CPU time alone exceeds the period (``costly_holds``: our code stalled
  the loop), else only the first ``LOGGED_HOLDS`` (it waited for the CPU while holding the lock);
- ``stepped(t_s, cpu_s)``: the loop ran a servo step at wall time ``t_s`` [s]
  (``time.perf_counter``) with the process at ``cpu_s`` of CPU (``time.process_time``); a gap
  of more than two periods since the previous step is a stall of more than one period,
  attributed to the requests that held the lock longer than a period since that step, or else
  to the process not getting to run (``starved``). The process CPU spent during the stalls
  tells the two kinds of starvation apart: little CPU for the gap's wall time is the machine's
  load (the OS ran other jobs); a gap full of CPU is another thread of this process holding
  the GIL (rendering, encoding a frame, zenoh callbacks).

The figures are wall times: on a machine whose cores are shared with other jobs a request also
waits for the CPU while it holds the lock, so a hold over one period under load need not be
costly code (``summary()`` gives both counts; ``cpu_s`` of each logged hold says what it cost).
"""

from __future__ import annotations

import logging
from typing import Any

log = logging.getLogger("ambidex.zenoh.world")

LOGGED_HOLDS = 20
"""Long holds that are not costly logged one by one; after that only counted (and the longest
kept). Costly ones (CPU time over a period) are always logged."""


class ServoWatch:
    """Counts servo stalls of a free-running world and the lock holds that caused them.

    Args:
        world: the world's name (in the log lines).
        period_s: the servo period [s].
    """

    def __init__(self, world: str, period_s: float) -> None:
        self.world = world
        self.period_s = period_s
        self.long_holds = 0
        """Requests that held the world's lock longer than one servo period."""
        self.costly_holds = 0
        """Long holds whose CPU time alone exceeded a servo period (the request's own cost)."""
        self.longest_hold: tuple[str, float] = ("", 0.0)
        """The longest hold so far: the request's key and its duration [s]."""
        self.stalls = 0
        """Servo steps that came more than one period late (gap over two periods)."""
        self.stalls_by_requests = 0
        """Stalls during which a request held the lock longer than a period (our code)."""
        self.starved = 0
        """Stalls with no long hold since the previous step (the process lacked the CPU)."""
        self.longest_gap_s = 0.0
        """Longest wall time between two servo steps [s]."""
        self.stall_wall_s = 0.0
        """Wall time of all stalls together [s]."""
        self.stall_cpu_s = 0.0
        """CPU time the whole process spent during the stalls [s] (all threads)."""
        self._last_step_s: float | None = None
        self._last_cpu_s = 0.0
        self._held_since_step: str | None = None

    def held(self, what: str, duration_s: float, cpu_s: float | None = None) -> None:
        """A request ``what`` (its key) held the world's lock for ``duration_s`` [s] of wall
        time (``cpu_s`` of CPU, when known)."""
        if duration_s <= self.period_s:
            return
        self.long_holds += 1
        self._held_since_step = what
        if duration_s > self.longest_hold[1]:
            self.longest_hold = (what, duration_s)
        costly = cpu_s is not None and cpu_s > self.period_s
        self.costly_holds += costly
        if costly or self.long_holds <= LOGGED_HOLDS:
            cpu = f", {cpu_s * 1e3:.1f} ms of CPU" if cpu_s is not None else ""
            log.warning(
                "world %s: %s held the servo loop for %.1f ms%s (servo period %.1f ms)%s",
                self.world, what, duration_s * 1e3, cpu, self.period_s * 1e3,
                ": its own cost" if costly
                else "; further long holds are counted, not logged"
                if self.long_holds == LOGGED_HOLDS else "",
            )  # fmt: skip

    def stepped(self, t_s: float, cpu_s: float) -> None:
        """The servo loop ran a step at wall time ``t_s`` [s] (``time.perf_counter``), the
        process having used ``cpu_s`` of CPU by then [s] (``time.process_time``)."""
        last, self._last_step_s = self._last_step_s, t_s
        last_cpu, self._last_cpu_s = self._last_cpu_s, cpu_s
        if last is None:
            return
        gap = t_s - last
        self.longest_gap_s = max(self.longest_gap_s, gap)
        if gap > 2.0 * self.period_s:
            self.stalls += 1
            self.stall_wall_s += gap
            self.stall_cpu_s += cpu_s - last_cpu
            if self._held_since_step is not None:
                self.stalls_by_requests += 1
            else:
                self.starved += 1
        self._held_since_step = None

    def summary(self) -> dict[str, Any]:
        """The counts, for the world's closing log line and tests."""
        what, longest = self.longest_hold
        return {
            "servo_period_ms": round(self.period_s * 1e3, 3),
            "stalls": self.stalls,
            "stalls_by_requests": self.stalls_by_requests,
            "starved": self.starved,
            "longest_gap_ms": round(self.longest_gap_s * 1e3, 3),
            "stall_wall_s": round(self.stall_wall_s, 3),
            "stall_cpu_s": round(self.stall_cpu_s, 3),
            "long_holds": self.long_holds,
            "costly_holds": self.costly_holds,
            "longest_hold": {"key": what, "ms": round(longest * 1e3, 3)},
        }
