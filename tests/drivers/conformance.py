"""The driver conformance suite: what every JointIO must do, checked through a ServoManager.

A driver passes when every check in :data:`CHECKS` passes on a fresh :class:`Harness` of it
(``tests/drivers/test_conformance.py`` runs them on the MuJoCo and double-integrator JointIOs).
A harness wraps a JointIO that is configured or unconfigured but not active, a function that
lets the hardware run one servo period after the writes (physics for a simulator; sleeping one
period for real hardware), a way to make the hardware report a fault, and tolerances.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest

from ambidex.errors import DriverError, SessionError
from ambidex.servo import CommandMode
from ambidex.session import ControllerSpec, Lifecycle, SessionState
from drivers.interfaces import JointIO
from drivers.servo_manager import ServoManager, joint_context
from skills.control.kinds.hold import ConstantParams


@dataclass
class Harness:
    """One JointIO under test.

    Attributes:
        io: the JointIO, not active yet.
        period: let the hardware run one servo period after the writes.
        inject_fault: make the hardware report a fault with this reason.
        hold_atol: how still a held joint must stay over 0.2 s [rad or m].
        velocity: a joint velocity the hardware can execute safely for 0.3 s [rad/s or m/s].
        settle_s: how long a hold may take to come to rest after a stop [s].
        wall_clock: the hardware runs on its own clock (a real or served robot): one ``period``
            waits for its next sample, and a loaded host may have let it run several cycles
            meanwhile, so stamps advance by whole periods, at least one, not by exactly one.
    """

    io: JointIO
    period: Callable[[], None]
    inject_fault: Callable[[str], None]
    hold_atol: float = 2e-3
    velocity: float = 0.2
    settle_s: float = 0.1
    wall_clock: bool = False


def _periods(h: Harness, manager: ServoManager | None, seconds: float) -> None:
    for _ in range(round(seconds / h.io.dt_s)):
        if manager is not None:
            manager.step()
        h.period()


def _velocity_spec(h: Harness) -> ControllerSpec:
    n = len(h.io.joint_names)
    mode = CommandMode.VELOCITY if CommandMode.VELOCITY in h.io.supported_modes else None
    if mode is None:
        pytest.skip("the hardware takes no velocity commands")
    return ControllerSpec("constant", ConstantParams(mode=mode, values=(h.velocity,) * n))


def check_measurement_shapes_and_stamps(h: Harness) -> None:
    """Every array has one value per joint, finite; stamps advance by one period per period
    (by whole periods, at least one, on wall-clock hardware);
    ``valid`` names every F/T sensor and ``wrenches`` holds exactly the valid ones, shape (6,)."""
    io = h.io
    io.configure()
    n = len(io.joint_names)
    assert n > 0 and len(set(io.joint_names)) == n
    assert io.dt_s > 0 and io.supported_modes
    stamps = []
    for _ in range(3):
        m = io.read()
        for name in ("q", "dq", "tau", "tau_commanded"):
            a = getattr(m, name)
            assert a.shape == (n,) and np.all(np.isfinite(a)), name
        assert set(m.valid) == set(io.ft_sensors)
        assert set(m.wrenches) == {s for s, ok in m.valid.items() if ok}
        assert all(w.shape == (6,) and np.all(np.isfinite(w)) for w in m.wrenches.values())
        assert io.read().stamp_s == m.stamp_s  # the same sample until the hardware takes one
        stamps.append(m.stamp_s)
        h.period()
    steps = np.diff(stamps) / io.dt_s
    if h.wall_clock:
        assert np.all(steps >= 1.0 - 1e-6), steps
        np.testing.assert_allclose(steps, np.round(steps), atol=1e-3)
    else:
        np.testing.assert_allclose(steps, 1.0, rtol=1e-6)


def check_refuses_writes_unless_active(h: Harness) -> None:
    """``write`` raises DriverError unless active and fault-free; it accepts when active."""
    io = h.io
    n = len(io.joint_names)
    modes = (CommandMode.POSITION,) * n
    if CommandMode.POSITION not in io.supported_modes:
        modes = (next(iter(io.supported_modes)),) * n
    if io.lifecycle == "unconfigured":
        with pytest.raises(DriverError):
            io.write(modes, io.read().q if modes[0] is CommandMode.POSITION else np.zeros(n))
    io.configure()
    q = io.read().q.copy()
    values = q if modes[0] is CommandMode.POSITION else np.zeros(n)
    with pytest.raises(DriverError):
        io.write(modes, values)
    io.activate()
    io.write(modes, values)
    with pytest.raises(DriverError):
        io.write(modes, values[:-1])  # wrong shape
    io.deactivate()
    with pytest.raises(DriverError):
        io.write(modes, values)
    io.activate()
    h.inject_fault("conformance: injected fault")
    assert io.fault() == "conformance: injected fault"
    with pytest.raises(DriverError):
        io.write(modes, values)


def check_read_after_write(h: Harness) -> None:
    """A commanded velocity shows in the next reads: the joints move at about that speed."""
    io = h.io
    manager = ServoManager(io, activate=False)
    manager.activate()
    spec = _velocity_spec(h)
    q0 = io.read().q.copy()
    manager.open_session(spec, joint_context(io))
    _periods(h, manager, 0.3)
    moved = io.read().q - q0
    assert np.all(moved > 0.3 * h.velocity * 0.3), moved
    assert np.all(moved < 2.0 * h.velocity * 0.3), moved


def check_lifecycle_transitions(h: Harness) -> None:
    """configure -> inactive -> activate -> active -> deactivate -> inactive; estop from any
    state refuses activate until reset_fault, which returns to inactive; a fault too."""
    io = h.io
    io.configure()
    assert io.lifecycle == "inactive"
    io.configure()  # idempotent
    io.activate()
    assert io.lifecycle == "active"
    io.deactivate()
    assert io.lifecycle == "inactive"
    io.estop()
    assert io.lifecycle == "estop"
    with pytest.raises(DriverError):
        io.activate()
    io.reset_fault()
    assert io.lifecycle == "inactive"
    io.activate()
    h.inject_fault("conformance: injected fault")
    io.reset_fault()
    assert io.fault() is None and io.lifecycle == "inactive"
    io.activate()
    assert io.lifecycle == "active"


def check_holds_on_fault(h: Harness) -> None:
    """A fault while moving: the manager fails every session and the hardware holds."""
    io = h.io
    manager = ServoManager(io)
    handle = manager.open_session(_velocity_spec(h), joint_context(io))
    _periods(h, manager, 0.2)
    h.inject_fault("conformance: encoder error")
    _periods(h, manager, h.settle_s)  # the hardware may brake through a stopping distance
    q = io.read().q.copy()
    _periods(h, manager, 0.2)
    np.testing.assert_allclose(io.read().q, q, atol=h.hold_atol)
    assert manager.lifecycle is Lifecycle.FAULT
    assert handle.status().state is SessionState.FAILED
    assert "conformance: encoder error" in (handle.status().error or "")
    manager.reset_fault()
    manager.activate()
    assert [s.kind for s in manager.sessions()] == ["hold"]


def check_estop(h: Harness) -> None:
    """An emergency stop while moving: the hardware holds, refuses writes and sessions."""
    io = h.io
    manager = ServoManager(io)
    manager.open_session(_velocity_spec(h), joint_context(io))
    _periods(h, manager, 0.2)
    manager.estop()
    assert io.lifecycle == "estop" and manager.lifecycle is Lifecycle.ESTOP
    _periods(h, manager, h.settle_s)
    q = io.read().q.copy()
    _periods(h, manager, 0.2)
    np.testing.assert_allclose(io.read().q, q, atol=h.hold_atol)
    with pytest.raises(SessionError, match=r"estop"):
        manager.open_session(ControllerSpec("hold"), joint_context(io))
    manager.reset_fault()
    assert manager.lifecycle is Lifecycle.INACTIVE and io.lifecycle == "inactive"


def check_watchdog(h: Harness) -> None:
    """Keep-alives stop: within deadman_s every arm holds (and stays held)."""
    io = h.io
    manager = ServoManager(io, deadman_s=0.1)
    manager.open_session(_velocity_spec(h), joint_context(io))
    for _ in range(round(0.1 / io.dt_s)):
        manager.keepalive(io.read().stamp_s)
        manager.step()
        h.period()
    last = io.read().stamp_s
    while True:
        # the stamp this step sees (on wall-clock hardware the harness may be descheduled
        # between periods: judge the watchdog by the stamps it stepped at, not by a later one)
        seen = io.read().stamp_s
        manager.step()
        if manager.lifecycle is not Lifecycle.ACTIVE:
            break
        assert seen - last < 0.1 + 3 * io.dt_s, "the watchdog did not fire"
        h.period()
    _periods(h, manager, h.settle_s)
    q = io.read().q.copy()
    _periods(h, manager, 0.2)
    np.testing.assert_allclose(io.read().q, q, atol=h.hold_atol)
    assert manager.lifecycle is Lifecycle.HELD


CHECKS: tuple[Callable[[Harness], None], ...] = (
    check_measurement_shapes_and_stamps,
    check_refuses_writes_unless_active,
    check_read_after_write,
    check_lifecycle_transitions,
    check_holds_on_fault,
    check_estop,
    check_watchdog,
)
"""Every conformance check, in a sensible reading order."""
