"""Monitors evaluated by the servo manager: slip, crush, joint limits, contact lost (latched).

A guard attaches a :data:`~ambidex.session.MonitorSpec` to an arm; the servo manager builds a
:class:`MonitorEvaluator` from it and feeds it once per servo period with :class:`ArmSignals`:
the measured joints of the arm, the F/T forces measured on the arm's sensors and the
:class:`~ambidex.session.ServoStatus` snapshots of every session driving any of the arm's joints.
The first step on which the condition holds is latched as a :class:`~ambidex.session.Trip`
until :meth:`MonitorEvaluator.reset`, so a guard ticking at the task rate fails within one servo
period of the condition.

The monitors **fail closed**: a signal that cannot be observed on a step (no session reports a
grip force, a sensor dropped out) trips with ``monitor="unobservable"`` and a message naming the
signal, the arm and the sessions that cannot provide it, unless the spec says
``on_unobservable="ignore"``. Not observing is never "clear".

Signals (typed snapshot fields, never attributes looked up by name):

- slip: the grip force ``ServoStatus.squeeze_force_n`` (the weakest of the sessions reporting
  one). Armed once it has reached ``min_force_n``; trips when it falls below.
- crush: the grip force where a session regulates one (``squeeze_force_n``, the largest), else
  the sessions' contact forces (``forces_n``), else the forces measured on the arm's F/T sensors
  (so crush stays observable under a plain hold on arms with F/T sensors).
- contact_lost: each contact's force (the sessions' ``forces_n``, else the measured F/T forces);
  armed per contact once it reached ``min_force_n``.
- joint_limit: the measured joints (always observable); with a workspace box, the sessions' task
  frame poses ``frame_poses`` (unobservable when no session reports them).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ambidex.errors import SkillError
from ambidex.frozen import fast_init
from ambidex.servo import CommandMode, ServoInput
from ambidex.session import (
    ContactLostMonitor,
    CrushMonitor,
    JointLimitMonitor,
    MonitorSpec,
    ServoStatus,
    SlipMonitor,
    Trip,
)


@dataclass(frozen=True)
class ArmSensing:
    """What an arm can sense, for building monitors and refusing blind ones at attach.

    Attributes:
        arm: the arm (joint group) name.
        joint_names: its joints, in ``ServoInput`` order.
        q_min: lower position limits [rad], shape (n,).
        q_max: upper position limits [rad], shape (n,).
        ft_sensors: the F/T sensors on the arm (keys of ``ArmSignals.measured_forces_n``).
        supported_modes: command modes of the hardware (torque: observer-based forces).
    """

    arm: str
    joint_names: tuple[str, ...]
    q_min: np.ndarray
    q_max: np.ndarray
    ft_sensors: tuple[str, ...] = ()
    supported_modes: frozenset[CommandMode] = frozenset()

    @property
    def can_sense_force(self) -> bool:
        """Whether any session could ever report a force here (F/T sensors or torque drive)."""
        return bool(self.ft_sensors) or CommandMode.TORQUE in self.supported_modes


@fast_init  # built once per monitor and servo step
@dataclass(frozen=True)
class ArmSignals:
    """One servo step's signals of one arm.

    Attributes:
        inp: the arm's joints as measured on the step.
        statuses: snapshots of the step of every session driving any of the arm's joints.
        measured_forces_n: F/T sensor -> |force| [N] measured on the step, None when the sensor
            gave no valid reading.
    """

    inp: ServoInput
    statuses: tuple[ServoStatus, ...]
    measured_forces_n: Mapping[str, float | None] = field(default_factory=dict)


BATCH_SLIP, BATCH_CRUSH = 0, 1
"""Kinds of a :class:`BatchCheck` on the one grip force of a batch's periods."""


class BatchCheck(NamedTuple):
    """A monitor's check in a batch of servo periods (``drivers.mujoco.servo_batch``): the
    condition under which a period's evaluation changes nothing but the stamp, so the batch
    runs on; the first period that fails it runs the Python evaluation instead.

    Attributes:
        kind: :data:`BATCH_SLIP` (the grip force stays on the side of ``limit`` that keeps
            ``armed`` as it is) or :data:`BATCH_CRUSH` (the grip force stays <= ``limit``).
        limit: the threshold [N].
        armed: the slip monitor's arming (False for crush).
    """

    kind: int
    limit: float
    armed: bool


def _sessions(statuses: tuple[ServoStatus, ...]) -> str:
    if not statuses:
        return "no session drives its joints"
    named = ", ".join(f"{s.session} (kind '{s.kind}')" for s in statuses)
    return f"sessions {named} report none" if len(statuses) > 1 else f"session {named} reports none"


class MonitorEvaluator:
    """Base of the evaluators: keeps the first trip until :meth:`reset`.

    Args:
        spec: the monitor spec.
        sensing: what the arm can sense.
    """

    needs_statuses = True
    """Whether the evaluator reads session snapshots (the manager skips building them if not)."""

    def __init__(self, spec: MonitorSpec, sensing: ArmSensing) -> None:
        self.spec = spec
        self.sensing = sensing
        self.trip: Trip | None = None
        self.stamp_s = math.nan

    @property
    def name(self) -> str:
        """The monitor kind (``slip``, ``crush``, ``joint_limit``, ``contact_lost``)."""
        return self.spec.kind

    def reset(self) -> None:
        """Clear the trip (and anything armed)."""
        self.trip = None

    def evaluate(self, signals: ArmSignals) -> None:
        """Check one servo step (latches the first trip; later steps change nothing)."""
        self.stamp_s = signals.inp.stamp_s
        if self.trip is None:
            self._check(signals)

    def _check(self, signals: ArmSignals) -> None:
        raise NotImplementedError

    def batch_check(self) -> BatchCheck | None:
        """This monitor's check on a batch's grip force where its signal is exactly one
        session's grip force (``ServoStatus.squeeze_force_n``; the caller knows), or None."""
        return None

    def blind(self, stamp_s: float, why: str) -> None:
        """Trip ``unobservable`` now because nothing can be seen at all (hardware fault, estop),
        unless the spec ignores unobservable signals or a trip is latched already."""
        self.stamp_s = stamp_s
        if self.trip is None and self.spec.on_unobservable == "fail":
            self._latch(
                "unobservable",
                stamp_s,
                math.nan,
                math.nan,
                f"{self.name} monitor on arm '{self.sensing.arm}' cannot see anything: {why}",
            )

    def _latch(self, monitor: str, stamp_s: float, value: float, limit: float, msg: str) -> None:
        self.trip = Trip(monitor, stamp_s, value, limit, msg)

    def _unobservable(self, stamp_s: float, limit: float, what: str) -> None:
        if self.spec.on_unobservable == "ignore":
            return
        self._latch(
            "unobservable",
            stamp_s,
            math.nan,
            limit,
            f"{self.name} monitor on arm '{self.sensing.arm}' cannot see {what}",
        )


class SlipEvaluator(MonitorEvaluator):
    """Slip: the grip force fell below ``min_force_n`` after reaching it (module docstring)."""

    spec: SlipMonitor

    def __init__(self, spec: SlipMonitor, sensing: ArmSensing) -> None:
        super().__init__(spec, sensing)
        self.armed = False

    def reset(self) -> None:
        super().reset()
        self.armed = False

    def batch_check(self) -> BatchCheck:
        """Runs on while the force keeps the arming as it is (module docstring)."""
        return BatchCheck(BATCH_SLIP, self.spec.min_force_n, self.armed)

    def _check(self, signals: ArmSignals) -> None:
        limit = self.spec.min_force_n
        forces = [s.squeeze_force_n for s in signals.statuses if s.squeeze_force_n is not None]
        t = signals.inp.stamp_s
        if not forces:
            self._unobservable(t, limit, f"the grip force: {_sessions(signals.statuses)}")
            return
        f = min(forces)
        if not self.armed:
            self.armed = f >= limit
        elif f < limit:
            self._latch(
                "slip",
                t,
                f,
                limit,
                f"grip force {f:.2f} N fell below the slip threshold "
                f"{limit:.2f} N on arm '{self.sensing.arm}'",
            )


class CrushEvaluator(MonitorEvaluator):
    """Crush: a grip or contact force exceeds ``max_force_n`` (module docstring)."""

    spec: CrushMonitor

    def batch_check(self) -> BatchCheck:
        """Runs on while the grip force stays at or below the threshold."""
        return BatchCheck(BATCH_CRUSH, self.spec.max_force_n, False)

    def _check(self, signals: ArmSignals) -> None:
        limit = self.spec.max_force_n
        t = signals.inp.stamp_s
        grips = [s.squeeze_force_n for s in signals.statuses if s.squeeze_force_n is not None]
        if grips:
            f, what = max(grips), "grip force"
        else:
            contacts = [v for s in signals.statuses for v in s.forces_n.values()]
            source = "contact force"
            if not contacts:
                contacts = list(signals.measured_forces_n.values())
                source = "force measured by the F/T sensors"
            seen = [v for v in contacts if v is not None]
            if not contacts or len(seen) < len(contacts):
                lost = [n for n, v in signals.measured_forces_n.items() if v is None]
                why = f" (sensors {lost} gave no reading)" if lost else ""
                self._unobservable(
                    t, limit, f"a grip or contact force: {_sessions(signals.statuses)}{why}"
                )
                return
            f, what = max(seen), source
        if f > limit:
            self._latch(
                "crush",
                t,
                f,
                limit,
                f"{what} {f:.2f} N exceeds the crush threshold "
                f"{limit:.2f} N on arm '{self.sensing.arm}'",
            )


class ContactLostEvaluator(MonitorEvaluator):
    """Contact lost: a contact's force fell below ``min_force_n`` after reaching it."""

    spec: ContactLostMonitor

    def __init__(self, spec: ContactLostMonitor, sensing: ArmSensing) -> None:
        super().__init__(spec, sensing)
        self.armed: set[str] = set()

    def reset(self) -> None:
        super().reset()
        self.armed = set()

    def _check(self, signals: ArmSignals) -> None:
        limit = self.spec.min_force_n
        t = signals.inp.stamp_s
        contacts: dict[str, float | None] = {}
        for s in signals.statuses:
            contacts.update(s.forces_n)
        if not contacts:
            contacts = dict(signals.measured_forces_n)
        lost = sorted(n for n, v in contacts.items() if v is None)
        if not contacts or lost:
            why = f" (contacts {lost} have no reading)" if lost else ""
            self._unobservable(t, limit, f"the contact forces: {_sessions(signals.statuses)}{why}")
            return
        for name, f in contacts.items():
            if f is None:  # not reached: ``lost`` is empty here
                continue
            if name not in self.armed:
                if f >= limit:
                    self.armed.add(name)
            elif f < limit:
                self._latch(
                    "contact_lost",
                    t,
                    f,
                    limit,
                    f"contact force at {name} {f:.2f} N fell "
                    f"below {limit:.2f} N on arm '{self.sensing.arm}'",
                )
                return


class JointLimitEvaluator(MonitorEvaluator):
    """Joint limits (measured) and the optional workspace box (sessions' task frames)."""

    spec: JointLimitMonitor

    def __init__(self, spec: JointLimitMonitor, sensing: ArmSensing) -> None:
        super().__init__(spec, sensing)
        self._lo = np.asarray(sensing.q_min, dtype=float) + spec.margin_rad
        self._hi = np.asarray(sensing.q_max, dtype=float) - spec.margin_rad
        lo, hi = spec.workspace_lower_m, spec.workspace_upper_m
        self._ws = None if lo is None or hi is None else (np.array(lo), np.array(hi))
        self.needs_statuses = self._ws is not None
        # per joint (lower, upper) as floats: at servo rate, a loop over a few floats costs
        # less than the four numpy calls of a vector comparison
        self._bounds = tuple(zip(self._lo.tolist(), self._hi.tolist(), strict=True))

    @property
    def joint_bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(lower, upper) [rad] a measured joint must stay within (margins applied), where the
        check reads the measured joints only (no workspace box), else None."""
        return None if self._ws is not None else (self._lo, self._hi)

    def _check(self, signals: ArmSignals) -> None:
        inp = signals.inp
        q = inp.q
        bad = [
            k
            for k, (x, (lo_k, hi_k)) in enumerate(zip(q.tolist(), self._bounds, strict=True))
            if x < lo_k or x > hi_k
        ]
        if bad:
            k = bad[0]
            limit = self._lo[k] if q[k] < self._lo[k] else self._hi[k]
            self._latch(
                "joint_limit",
                inp.stamp_s,
                float(q[k]),
                float(limit),
                f"joint {self.sensing.joint_names[k]} at {q[k]:.3f} rad is within "
                f"{self.spec.margin_rad:.3f} rad of its limit",
            )
            return
        if self._ws is None:
            return
        poses = [T for s in signals.statuses for T in s.frame_poses]
        if not poses:
            self._unobservable(
                inp.stamp_s,
                math.nan,
                f"the task frames for the workspace box: {_sessions(signals.statuses)}",
            )
            return
        lo, hi = self._ws
        for k, T in enumerate(poses):
            p = T[:3, 3]
            out = np.flatnonzero((p < lo) | (p > hi))
            if out.size:
                a = int(out[0])
                bound = lo[a] if p[a] < lo[a] else hi[a]
                self._latch(
                    "workspace",
                    inp.stamp_s,
                    float(p[a]),
                    float(bound),
                    f"task frame {k} at {np.round(p, 3).tolist()} m left the workspace "
                    f"({'xyz'[a]} bound {bound:.3f} m) on arm '{self.sensing.arm}'",
                )
                return


def build_evaluator(spec: MonitorSpec, sensing: ArmSensing) -> MonitorEvaluator:
    """The evaluator of ``spec`` on an arm.

    Raises:
        SkillError: bad thresholds, or the arm can never observe the signal (no F/T sensor and
            no torque drive for a force monitor); the message names what is missing.
    """
    if isinstance(spec, JointLimitMonitor):
        if not spec.margin_rad >= 0:
            raise SkillError(f"joint_limit monitor: margin_rad must be >= 0, got {spec.margin_rad}")
        lo, hi = spec.workspace_lower_m, spec.workspace_upper_m
        if (lo is None) != (hi is None):
            raise SkillError("joint_limit monitor: give both workspace corners or neither")
        if lo is not None and hi is not None and not np.all(np.array(lo) < np.array(hi)):
            raise SkillError(f"joint_limit monitor: workspace lower {lo} must be below upper {hi}")
        return JointLimitEvaluator(spec, sensing)
    threshold = spec.max_force_n if isinstance(spec, CrushMonitor) else spec.min_force_n
    if not threshold > 0:
        raise SkillError(f"{spec.kind} monitor: the threshold must be > 0 N, got {threshold}")
    if not sensing.can_sense_force and spec.on_unobservable == "fail":
        raise SkillError(
            f"{spec.kind} monitor on arm '{sensing.arm}' can never observe a force: the arm has "
            f"no F/T sensor and its drive takes no torque commands (no force observer); attach "
            f"it to an arm with force sensing or set on_unobservable='ignore'"
        )
    if isinstance(spec, SlipMonitor):
        return SlipEvaluator(spec, sensing)
    if isinstance(spec, CrushMonitor):
        return CrushEvaluator(spec, sensing)
    if isinstance(spec, ContactLostMonitor):
        return ContactLostEvaluator(spec, sensing)
    raise SkillError(f"unknown monitor spec {type(spec).__name__}")
