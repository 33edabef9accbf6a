"""Warm the controller kinds before a world serves, so no session open imports under its lock.

The kind registry imports its providers on the first lookup (``skills.control.kinds.registry``):
in a served world that was the executive's first ``open``, under the world's lock, and it
imports scipy.linalg, scipy.spatial and ruckig. Measured on 2026-12-17 (2 cores, load 7-9):
the first ``dls`` open of ``torso_dual_arm`` took 462 ms of CPU and held a ``--realtime``
world's servo loop for 2.67 s of wall time (the watchdog then holds every arm); imports alone
475-520 ms of CPU in a fresh process. After the imports the first build of a kind still runs
first-call paths (1.3-1.7 ms of CPU for a ``dls`` open against 0.3-0.7 ms later).

``warm_controller_kinds`` runs at serve start, before the world's token is declared: it imports
every kind and builds -- never installs -- one session of each kind with its default parameters
on each arm that takes it (a builder that refuses an arm is skipped). The builds read the
arm's session context only; nothing is opened on the servo manager, and the world's state
(physics, noise generators, sessions) is untouched, so lock-step runs stay identical to
in-process ones.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from ambidex.errors import AmbidexError
from ambidex.servo import SessionContext
from skills.control.kinds.registry import build_session, kind_names


@runtime_checkable
class _HasContext(Protocol):
    """An arm whose sessions the servo manager builds (``drivers.managed_arm.ManagedArm``)."""

    def context(self) -> SessionContext: ...


@dataclass(frozen=True)
class WarmUp:
    """What the warm-up did.

    Attributes:
        kinds: the controller kinds imported.
        built: ``(arm, kind)`` pairs built once with default parameters.
        cpu_s: CPU time the warm-up took [s] (this thread).
    """

    kinds: tuple[str, ...]
    built: tuple[tuple[str, str], ...]
    cpu_s: float


def warm_controller_kinds(arms: Mapping[str, object]) -> WarmUp:
    """Import every controller kind and build one default session of each on each arm.

    Args:
        arms: the world's arms by name; arms without a session context (not managed by a servo
            manager) are skipped.

    Returns:
        The kinds, the pairs built and the CPU time spent.
    """
    start = time.thread_time()
    kinds = kind_names()
    built: list[tuple[str, str]] = []
    for name, arm in arms.items():
        if not isinstance(arm, _HasContext):
            continue
        ctx = arm.context()
        for kind in kinds:
            try:
                build_session(ctx, kind, None)
            except AmbidexError:  # the kind refuses this arm (no gripper frame, wrong mode)
                continue
            built.append((name, kind))
    return WarmUp(kinds, tuple(built), time.thread_time() - start)
