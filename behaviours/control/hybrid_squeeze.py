"""``hybrid_squeeze`` leaf: press every tip on its contact with the hybrid controller (system B).

Each tip's target is its contact (point, z along the inward normal), the contact point pinned
for rho_frc; the adaptive stiffness fades along z near the contact and the force PID (f_d, kp,
ki, kd) with the momentum observer as the force sensor sets the squeeze. Succeeds once every
arm's estimated force stayed within ``tolerance_n`` of f_d for ``settle_s``; on success the
squeeze keeps running and the sessions go to ``session_out``; otherwise each arm freezes where
it is with the force loop off.

The sessions come from ``session_in`` (e.g. the reach's, which keeps the observer and the
null-space posture running) or, with ``hybrid`` given instead, are opened here. f_d is the
sessions' own (``HybridParams.force_n`` of whoever opened them).

With ``approach`` set (the default) each tip first makes a guarded move (force loop off):
minimum jerk to ``approach.near_m`` short of its contact, then a creep at
``approach.speed_m_s`` along the normal until the observer's force reaches ``touch_force_n``;
there the tip's target and contact point become where it touched and its force loop starts.
With ``approach: null`` (a step of the target onto the contact) the force PID pushes with about
f_d + kp f_d before the touch and hits the box at up to five times f_d; the guarded move touches
at the creep speed wherever the face really is (the estimate is a few millimetres off).
"""

from __future__ import annotations

import numpy as np
from py_trees.common import Status
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ambidex.session import FollowPlan, Freeze, ServoStatus, SetContact, SetForce, SetTargets
from behaviours.control.arms_leaf import ArmsLeaf, contact_pose
from behaviours.registry import bb_read, bb_write, register_leaf
from skills.control.hybrid import HybridParams
from skills.planning.human_like import GuardedApproachParams, GuardedApproachPlan
from skills.planning.sampled_plan import sample_plans


class HybridSqueezeParams(BaseModel):
    """Parameters of ``hybrid_squeeze``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    arms: tuple[str, ...] = Field(
        default=("left", "right"), min_length=1, description="torque arms"
    )
    contacts_key: str = bb_read(
        "/box/contacts", "contact per arm: {arm: record with point_world, normal_world} [m]"
    )
    session_in: str = bb_read(
        "", "the sessions to squeeze with: {arm: hybrid session} ('' = open them, see hybrid)"
    )
    hybrid: HybridParams | None = Field(
        default=None,
        description="open new sessions with these parameters (only without session_in)",
    )
    session_out: str = bb_write(
        "/ctl/grasp", "where the squeezing sessions go on success: {arm: hybrid session}"
    )
    approach: GuardedApproachParams | None = Field(
        default=GuardedApproachParams(),
        description="the guarded move onto each contact (null: a step onto the contact)",
    )
    touch_force_n: float = Field(
        default=1.5, gt=0, le=20, description="guarded move: a touch is this much force [N]"
    )
    tolerance_n: float = Field(default=1.0, gt=0, description="success band around f_d [N]")
    settle_s: float = Field(
        default=0.5, ge=0, description="time every force must stay in the band [s]"
    )
    timeout_s: float = Field(
        default=20.0, gt=0, description="fail when not done after this long [s]"
    )

    @model_validator(mode="after")
    def _one_source_of_sessions(self) -> HybridSqueezeParams:
        if bool(self.session_in) == (self.hybrid is not None):
            raise ValueError(
                "give either session_in (take the sessions over) or hybrid (open new ones), "
                "not both and not neither"
            )
        return self


@register_leaf("hybrid_squeeze", HybridSqueezeParams, category="control")
class HybridSqueeze(ArmsLeaf):
    """Squeeze the box between the tips at f_d with hybrid force/impedance control."""

    params: HybridSqueezeParams

    def __init__(self, name: str, params: HybridSqueezeParams) -> None:
        super().__init__(name, params, params.contacts_key, params.session_in, params.session_out)
        self._contacts_T: dict[str, np.ndarray] = {}
        self._approaching: set[str] = set()
        self._force_n: dict[str, float] = {}
        self._in_band_since: float | None = None
        self._force_signals: dict[str, str] = {}  # arm -> the force signal's name

    def initialise(self) -> None:
        """Take over (or open) the sessions; target every contact with the force loop on, or
        start the guarded moves."""
        p = self.params
        self._problem = None
        self._handles = {}
        self._contacts_T = {}
        self._approaching = set()
        self._force_n = {}
        self._in_band_since = None
        self.start_clock()
        contacts = self.contacts()
        if contacts is None:
            return
        handles = self.open_hybrid(p.hybrid) if p.hybrid is not None else self.sessions_in()
        if handles is None:
            return
        self._handles = handles
        for arm, status in self.statuses().items():
            problem = self.problem({arm: status})
            if problem is not None:
                return
            T_now = self._point(arm, status)
            T = contact_pose(contacts[arm], T_now)
            if T is None:
                self._problem = f"contact of '{arm}' has no point_world / normal_world"
                return
            f_d = float(status.detail.get("force_n", p.hybrid.force_n if p.hybrid else 0.0))
            self._force_n[arm] = f_d
            self._contacts_T[arm] = T
            if p.approach is not None:
                samples = sample_plans([GuardedApproachPlan.from_params(T_now, T, p.approach)])
                ok = self.command(
                    arm,
                    SetContact(T[:3, 3]),
                    SetForce(f_d, enabled=False),
                    FollowPlan(samples.stamps_s, samples.poses, samples.velocities_m_s),
                )
                self._approaching.add(arm)
            else:
                ok = self.command(
                    arm, SetContact(T[:3, 3]), SetTargets((T,)), SetForce(f_d, enabled=True)
                )
            if not ok:
                return

    def _point(self, arm: str, status: ServoStatus) -> np.ndarray:
        """The point of interest now: the session's, or (before its first step) the tip's."""
        if status.frame_poses:
            return np.array(status.frame_poses[0])
        a = next(x for x in self._arms if x.name == arm)
        T = a.frame_pose(a.frames["tip"])
        hybrid = self.params.hybrid or HybridParams()
        T[:3, 3] += T[:3, :3] @ np.array(hybrid.tip_offset_m)
        return T

    def _watch_touches(self, statuses: dict[str, ServoStatus]) -> str | None:
        """Start the force loop of every arm that touched; a message if one never will."""
        p = self.params
        for arm in sorted(self._approaching):
            status = statuses[arm]
            force = status.squeeze_force_n
            if status.stepped and force is not None and force >= p.touch_force_n:
                T_contact = self._contacts_T[arm]
                T = T_contact.copy()
                T[:3, 3] = status.frame_poses[0][:3, 3]
                if not self.command(
                    arm, SetTargets((T,)), SetContact(T[:3, 3]), SetForce(self._force_n[arm])
                ):
                    return self._problem
                self._approaching.discard(arm)
                depth = float((T[:3, 3] - T_contact[:3, 3]) @ T_contact[:3, 2])
                self.ctx.metrics.report(f"{self.name}.{arm}.touch_depth_m", round(depth, 5))
            elif status.finished and status.stamp_s > self._start_s and p.approach is not None:
                # (a snapshot from before the plan's first step still shows the last motion)
                return (
                    f"arm '{arm}' found no contact {p.approach.overshoot_m * 1000:.0f} mm "
                    f"past the estimated face"
                )
        return None

    def update(self) -> Status:
        """Succeed once every force stayed in the band for ``settle_s``."""
        p = self.params
        statuses = self.statuses()
        problem = self.problem(statuses) or self._watch_touches(statuses)
        if problem is not None:
            self.feedback_message = problem
            return Status.FAILURE
        now = self.ctx.events.now_s()
        forces = {a: s.squeeze_force_n for a, s in statuses.items()}
        signal, names = self.ctx.metrics.signal, self._force_signals
        for arm, f in forces.items():
            if f is not None:
                name = names.get(arm) or names.setdefault(arm, f"{self.name}.{arm}.force_n")
                signal(name, f)
        shown = [None if f is None else round(f, 2) for f in forces.values()]
        fresh = not self._approaching and all(s.stamp_s > self._start_s for s in statuses.values())
        in_band = all(
            f is not None and abs(f - self._force_n[a]) <= p.tolerance_n for a, f in forces.items()
        )
        if fresh and in_band:
            self._in_band_since = now if self._in_band_since is None else self._in_band_since
            if now - self._in_band_since >= p.settle_s:
                self.feedback_message = f"squeezing at {shown} N"
                return Status.SUCCESS
        else:
            self._in_band_since = None
        if now - self._start_s > p.timeout_s:
            self.feedback_message = f"timeout: forces {shown} N"
            return Status.FAILURE
        self.feedback_later("squeezing: {} N", shown)
        return Status.RUNNING

    def halt(self, new_status: Status) -> None:
        """On success the squeeze keeps running and the sessions go to ``session_out``; on
        failure or halt each tip freezes where it is with the force loop off."""
        if new_status is Status.SUCCESS:
            self.hand_over()
            return
        for arm in self._handles:  # f_d stays the sessions' own (for a later squeeze)
            f_d = self._force_n.get(arm)
            off = () if f_d is None else (SetForce(f_d, enabled=False),)
            self.command_arm_safe_state(arm, *off, Freeze())  # force off: stop where it is
        self._approaching = set()
