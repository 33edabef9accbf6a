"""Base of the control and guard leaves (not a leaf module): parameters, context, run clock.

``__init__`` stores the parameters only, so a tree loads and draws with no robot; ``setup``
takes the :class:`~behaviours.context.LeafContext` and hands it to :meth:`take_drivers`, where a
subclass picks its driver handles (an arm, several arms, a gripper, the world). ``ctx`` raises an
error naming the leaf when it is ticked before ``setup``. ``start_clock`` / ``elapsed_s`` measure
an activation on the run's clock (for timeouts). ``terminate`` calls :meth:`halt` except when a
composite only resets a finished leaf, so a leaf's safe-state command never overrides the
session a later leaf opened.

Sessions (docs/architecture.md, "the session protocol"): :meth:`ContextLeaf.open_session` and
:meth:`ContextLeaf.send` turn a refusal (``SessionError``: the arm cannot take a session now, the
session is no longer running) into a feedback message for a FAILURE, and
:func:`session_problem` names why a session's snapshot means its leaf must fail (the controller
failed, another session replaced it, the arm is in fault or emergency stop).
"""

from __future__ import annotations

from typing import Any

import py_trees
from py_trees.common import Status

from ambidex.errors import BehaviourError, SessionError
from ambidex.session import (
    ControllerHandle,
    ControllerSpec,
    Lifecycle,
    ServoStatus,
    SessionCommand,
    SessionState,
)
from behaviours.context import LeafContext, context_from_kwargs
from behaviours.feedback import DeferredFeedback
from drivers.interfaces import Arm

_WORKING = (SessionState.OPEN, SessionState.RUNNING, SessionState.FROZEN)
"""Session states that are no problem by themselves (the arm's lifecycle still may be)."""
_STOPPED_ARM = (Lifecycle.FAULT, Lifecycle.ESTOP)


def is_reset(leaf: py_trees.behaviour.Behaviour, new_status: Status) -> bool:
    """Whether ``terminate(new_status)`` only clears a leaf that is not running.

    A composite re-entered or passed over clears its finished children with
    ``stop(INVALID)``; that is no halt, and a leaf that commanded its safe state (or handed its
    controller on) when it finished must not command the arm again then: another leaf drives it.
    Inside ``terminate`` the leaf's ``status`` is still the one before the stop.
    """
    return new_status is Status.INVALID and leaf.status is not Status.RUNNING


def session_problem(status: ServoStatus) -> str | None:
    """Why a session's latest snapshot means its leaf must fail, or None while it works.

    A ``failed`` session names its controller and what it did; ``replaced`` and ``closed`` name
    the session; an arm in ``fault`` or ``estop`` names its lifecycle state. (A working
    session is answered before any message is built: leaves ask on every tick.)
    """
    if status.state in _WORKING and status.lifecycle not in _STOPPED_ARM:
        return None
    what = f"{status.kind} session {status.session} on arm '{status.arm}'"
    if status.state is SessionState.FAILED:
        return f"controller '{status.kind}' on arm '{status.arm}' failed: {status.error}"
    if status.state is SessionState.REPLACED:
        return f"{what} was replaced by another session on its joints"
    if status.state is SessionState.CLOSED:
        return f"{what} was closed"
    if status.lifecycle in _STOPPED_ARM:
        reason = f": {status.error}" if status.error else ""
        return f"arm '{status.arm}' is in {status.lifecycle.value}{reason}"
    return None


class ContextLeaf(DeferredFeedback, py_trees.behaviour.Behaviour):
    """Stores the parameters; ``setup`` takes the context; ``take_drivers`` the handles.

    ``feedback_later`` (:class:`~behaviours.feedback.DeferredFeedback`) sets a feedback message
    that is formatted only when read."""

    def __init__(self, name: str, params: Any) -> None:
        super().__init__(name)
        self.params = params
        self._ctx: LeafContext | None = None
        self._start_s = 0.0

    def setup(self, **kwargs: Any) -> None:
        """Take the context and the driver handles this leaf needs."""
        self._ctx = context_from_kwargs(kwargs, self.name)
        self.take_drivers(self._ctx)

    def take_drivers(self, ctx: LeafContext) -> None:
        """Pick the driver handles from the context (override; the base takes none)."""

    @property
    def ctx(self) -> LeafContext:
        """The context from ``setup``.

        Raises:
            BehaviourError: the leaf was ticked before ``setup``.
        """
        if self._ctx is None:
            raise BehaviourError(f"{self.name}: ticked before setup()", node=self.name)
        return self._ctx

    def terminate(self, new_status: Status) -> None:
        """Command the safe state through :meth:`halt`, unless the leaf is only being reset."""
        if not is_reset(self, new_status):
            self.halt(new_status)

    def halt(self, new_status: Status) -> None:
        """Leave the arm in a safe state when running work stops (override; the base: none).

        Called for success, failure and a halt of a running leaf; never for the ``stop(INVALID)``
        with which a composite clears a finished child (see :func:`is_reset`).
        """

    def open_session(self, arm: Arm, spec: ControllerSpec) -> ControllerHandle | None:
        """Open a session on ``arm``; None (and the reason in ``feedback_message``) when the
        arm refuses it now, so ``update`` can return FAILURE."""
        try:
            return arm.open_session(spec)
        except SessionError as e:
            self.feedback_message = f"arm '{arm.name}' refused a {spec.kind} session: {e.reason}"
            return None

    def send(self, handle: ControllerHandle, command: SessionCommand) -> bool:
        """Send ``command``; False (and the reason in ``feedback_message``) when the session
        refused it (it is no longer running, or does not take the command)."""
        try:
            handle.send(command)
        except SessionError as e:
            self.feedback_message = (
                f"{handle.kind} session on arm '{handle.arm}' refused "
                f"{type(command).__name__}: {e.reason}"
            )
            return False
        return True

    def start_clock(self) -> None:
        """Remember when this activation started (call from ``initialise``)."""
        self._start_s = self.ctx.events.now_s()

    def elapsed_s(self) -> float:
        """Run time since :meth:`start_clock` [s]."""
        return self.ctx.events.now_s() - self._start_s
