"""The driver's own controller kinds: ``hold`` (the safe state) and ``constant`` commands.

``hold`` keeps the joints at the measured position of its first servo step. It commands that
position where the hardware takes position commands; on velocity-only hardware it commands
``dq = k_v (q_hold - q)``, on torque-only hardware the joint PD ``tau = K (q_hold - q) - D dq``
(gravity is compensated by the drive, as the Franka's and MuJoCo's are). ``constant`` returns the
same position, velocity or torque command every step (``Arm.command_position`` and friends).
Both take only ``Freeze`` and ``Resume``; freezing a constant command holds where the joints are
(in the best mode the hardware takes: its command mode changes, which the manager follows).
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ambidex.errors import SkillError
from ambidex.servo import CommandMode, ServoInput, SessionContext
from ambidex.session import Freeze, Lifecycle, Resume, ServoStatus, SessionCommand, SessionState
from skills.control.kinds.registry import register_kind


class HoldParams(BaseModel):
    """Gains of a hold on hardware without position commands (unused where it has them).

    The defaults give a unit-inertia joint a critically damped 20 rad/s hold.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    stiffness_nm_per_rad: float = Field(
        default=400.0, gt=0.0, description="joint stiffness K of a torque-mode hold [N m/rad]"
    )
    damping_nms_per_rad: float = Field(
        default=40.0, ge=0.0, description="joint damping D of a torque-mode hold [N m s/rad]"
    )
    velocity_gain_per_s: float = Field(
        default=20.0, gt=0.0, description="position gain k_v of a velocity-mode hold [1/s]"
    )


class ConstantParams(BaseModel):
    """A constant joint command.

    Attributes:
        mode: how ``values`` are meant.
        values: one position [rad], velocity [rad/s] or torque [N m] per joint of the arm.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    mode: CommandMode = Field(description="command mode of the values")
    values: tuple[float, ...] = Field(description="one value per joint [rad, rad/s or N m]")
    hold: HoldParams = Field(
        default_factory=HoldParams, description="gains of the hold a Freeze switches to"
    )


def _status(
    kind: str,
    session: str,
    arm: str,
    state: SessionState,
    lifecycle: Lifecycle,
    stamp_s: float,
    joint_error_rad: float,
) -> ServoStatus:
    return ServoStatus(
        session=session,
        kind=kind,
        arm=arm,
        stamp_s=stamp_s,
        state=state,
        lifecycle=lifecycle,
        joint_error_rad=joint_error_rad,
        finished=True,
    )


class HoldSession:
    """Hold the measured position of the first servo step (see the module docstring).

    Args:
        supported_modes: command modes the hardware accepts.
        params: gains for hardware without position commands.
        arm: the arm, for error messages.

    Raises:
        SkillError: the hardware takes no command mode at all.
    """

    kind = "hold"

    def __init__(
        self, supported_modes: frozenset[CommandMode], params: HoldParams, arm: str
    ) -> None:
        for mode in (CommandMode.POSITION, CommandMode.VELOCITY, CommandMode.TORQUE):
            if mode in supported_modes:
                self.mode = mode
                break
        else:
            raise SkillError(f"arm '{arm}': hold needs a command mode; the hardware offers none")
        self._params = params
        self._q: np.ndarray | None = None
        self._stamp_s = float("nan")
        self._error_rad = float("nan")

    @property
    def error_rad(self) -> float:
        """max |q_hold - q| of the latest step [rad] (NaN before the first)."""
        return self._error_rad

    @property
    def q_hold(self) -> np.ndarray | None:
        """The held position [rad] (None before the first step)."""
        return None if self._q is None else self._q.copy()

    def step(self, inp: ServoInput) -> np.ndarray:
        """This period's command holding ``q_hold`` in the session's mode."""
        if self._q is None:
            self._q = np.array(inp.q, dtype=float)
        self._stamp_s = inp.stamp_s
        e = self._q - inp.q
        self._error_rad = float(np.max(np.abs(e))) if e.size else 0.0
        if self.mode is CommandMode.POSITION:
            return self._q
        p = self._params
        if self.mode is CommandMode.VELOCITY:
            return p.velocity_gain_per_s * e
        return p.stiffness_nm_per_rad * e - p.damping_nms_per_rad * inp.dq

    def batch_values(self) -> np.ndarray | None:
        """The command of every next servo period, where a step only returns it (a position
        hold after its first step; a batch of periods writes it, ``drivers.mujoco.servo_batch``),
        else None (the velocity and torque holds' commands depend on the measurement)."""
        return self._q if self.mode is CommandMode.POSITION else None

    def commit_batch(self, inp: ServoInput) -> None:
        """Take the last period of a batch: what :meth:`step` on ``inp`` leaves."""
        self._stamp_s = inp.stamp_s
        e = self._q - inp.q
        self._error_rad = float(np.max(np.abs(e))) if e.size else 0.0

    def apply(self, command: SessionCommand) -> None:
        """Take ``Freeze`` or ``Resume`` (both leave the hold as it is).

        Raises:
            SkillError: any other command.
        """
        if not isinstance(command, Freeze | Resume):
            raise SkillError(
                f"controller kind '{self.kind}' takes Freeze and Resume only, "
                f"not {type(command).__name__}"
            )

    def freeze(self) -> None:
        """Nothing to do: a hold is its own safe state."""

    def snapshot(
        self, session: str, arm: str, state: SessionState, lifecycle: Lifecycle
    ) -> ServoStatus:
        """Status of the latest step (``joint_error_rad``: max |q_hold - q|)."""
        return _status(self.kind, session, arm, state, lifecycle, self._stamp_s, self._error_rad)


class ConstantSession:
    """The same command every servo step; a Freeze switches it to a hold where the joints are.

    Args:
        params: mode and values.
        supported_modes: command modes the hardware accepts (for the hold after a Freeze).
        arm: the arm, for error messages.
    """

    kind = "constant"

    def __init__(
        self, params: ConstantParams, supported_modes: frozenset[CommandMode], arm: str
    ) -> None:
        self.mode = params.mode
        self._mode = params.mode
        self._values = np.array(params.values, dtype=float)
        self._values.setflags(write=False)
        self._hold_params = params.hold
        self._supported = supported_modes
        self._arm = arm
        self._frozen: HoldSession | None = None
        self._stamp_s = float("nan")
        self._error_rad = float("nan")

    @property
    def values(self) -> np.ndarray:
        """The constant command (read-only)."""
        return self._values

    def step(self, inp: ServoInput) -> np.ndarray:
        """The constant command, or after a Freeze the hold's command in the same mode."""
        self._stamp_s = inp.stamp_s
        if self._frozen is not None:
            out = self._frozen.step(inp)
            self.mode = self._frozen.mode
            self._error_rad = self._frozen.error_rad
            return out
        if self.mode is CommandMode.POSITION:
            self._error_rad = float(np.max(np.abs(self._values - inp.q)))
        return self._values

    def apply(self, command: SessionCommand) -> None:
        """``Freeze``: hold where the joints are from the next step; ``Resume``: back to the
        constant command.

        Raises:
            SkillError: any other command.
        """
        if isinstance(command, Freeze):
            self.freeze()
        elif isinstance(command, Resume):
            self._frozen = None
            self.mode = self._mode
        else:
            raise SkillError(
                f"controller kind '{self.kind}' takes Freeze and Resume only, "
                f"not {type(command).__name__}"
            )

    def freeze(self) -> None:
        """Hold the position of the next step (in position mode where the hardware takes it)."""
        if self._frozen is None:
            self._frozen = HoldSession(self._supported, self._hold_params, self._arm)

    def snapshot(
        self, session: str, arm: str, state: SessionState, lifecycle: Lifecycle
    ) -> ServoStatus:
        """Status of the latest step (``joint_error_rad`` for position commands, else NaN)."""
        return _status(self.kind, session, arm, state, lifecycle, self._stamp_s, self._error_rad)


@register_kind("hold", HoldParams)
def build_hold(ctx: SessionContext, params: HoldParams) -> HoldSession:
    """A hold of the arm's joints in the best mode the hardware takes."""
    return HoldSession(ctx.supported_modes, params, ctx.arm)


@register_kind("constant", ConstantParams)
def build_constant(ctx: SessionContext, params: ConstantParams) -> ConstantSession:
    """A constant command on the arm's joints.

    Raises:
        SkillError: not one value per joint, or a position outside the joint limits.
    """
    n = len(ctx.joint_names)
    if len(params.values) != n:
        raise SkillError(
            f"arm '{ctx.arm}': a constant {params.mode.value} command needs {n} values "
            f"(one per joint of {ctx.joint_names}), got {len(params.values)}"
        )
    if params.mode is CommandMode.POSITION:
        v = np.asarray(params.values)
        bad = np.flatnonzero((v < ctx.q_min) | (v > ctx.q_max))
        if bad.size:
            names = [ctx.joint_names[k] for k in bad]
            raise SkillError(
                f"arm '{ctx.arm}': position command outside the limits of {names}; "
                f"limits are {ctx.q_min[bad].tolist()} .. {ctx.q_max[bad].tolist()} rad"
            )
    return ConstantSession(params, ctx.supported_modes, ctx.arm)
