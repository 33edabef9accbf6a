"""The hybrid force/impedance law's arithmetic of one servo step, compiled (numba).

:class:`skills.control.hybrid.HybridForceImpedance` gets the rigid-body terms from pinocchio
(four calls per servo step) and hands them to :func:`hybrid_step`, or, on a chain of 1-DoF
joints, calls :func:`hybrid_period`, which computes them compiled
(``skills.control.dynamics_kernel``, equal to pinocchio's to rounding) and then runs
:func:`hybrid_step`. :func:`hybrid_step` does everything else of the step in one compiled
call: the momentum observer (``skills.control.observer``, eq. 10), the errors and the two
fades, the task inertia when it is due, the impedance wrench (eq. 2-6), the force PID
(eq. 7-9) and the joint torques. In Python the same arithmetic took about 25 numpy calls and
200 float operations per step, 5-10x the cost of the pinocchio calls.

The functions take ``M`` as pinocchio's ``crba`` leaves it: only its upper triangle is read
(``M[i, j]`` for ``j >= i``). Loops run in index order without ``fastmath``, so results are
IEEE arithmetic in a fixed order; they equal the numpy formulation (BLAS products) to rounding.
``cache=True``: the machine code is written beside this file (``__pycache__``) the first time a
process compiles it and loaded from there by later processes (a compile takes seconds, a load
tens of milliseconds).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ambidex.kernel_sources import sources_hash
from skills.control import dls_kernel, dynamics_kernel
from skills.control.dynamics_kernel import chain_for_warm_up, servo_terms_packed

STATUS_FIELDS = (
    "rho_imp",
    "rho_frc",
    "contact_force_n",
    "position_error_m",
    "contact_distance_m",
    "force_command_n",
    "orientation_error_rad",
)
"""The entries of :func:`hybrid_step`'s ``status`` output, in order."""

GAINS = (
    "translational_stiffness_n_m",
    "rotational_stiffness_nm_rad",
    "damping_ratio",
    "kp",
    "ki",
    "kd",
    "delta_imp_m",
    "delta_frc_m",
    "integral_limit_n",
    "nullspace_stiffness_nm_rad",
    "nullspace_damping_nms_rad",
)
"""The ``HybridParams`` fields of :func:`hybrid_step`'s ``gains`` array, in order."""

FORCE_STATE = ("integral_n", "last_error_n", "has_last_error")
"""The entries of :func:`hybrid_step`'s ``force_state`` (the PID's memory), in order."""


@njit(cache=True)
def cosine_step(s: float) -> float:
    """0 for s <= 0, 1 for s >= 1, ``1/2 (1 - cos(pi s))`` between."""
    s = min(1.0, max(0.0, s))
    return 0.5 * (1.0 - math.cos(math.pi * s))


@njit(cache=True)
def momentum_update(
    M_upper: np.ndarray,
    C: np.ndarray,
    dq: np.ndarray,
    tau_net: np.ndarray,
    dt_s: float,
    gain_per_s: float,
    state: np.ndarray,
) -> None:
    """One Euler step of the momentum observer (eq. 10), in place on ``state``.

    ``state`` (2 n + 1,): ``base`` = p(0) + the running integral, the residual ``r`` [N m],
    and 1.0 once started (0.0: the next call takes the current momentum as p(0), r = 0).
    ``r <- K_O (M dq - (base + dt (tau_net + C^T dq + r)))``.
    """
    n = dq.shape[0]
    started = state[2 * n] != 0.0
    for i in range(n):
        p = 0.0
        for j in range(n):
            p += (M_upper[i, j] if j >= i else M_upper[j, i]) * dq[j]
        if not started:
            state[i] = p
            state[n + i] = 0.0
            continue
        ctd = 0.0
        for j in range(n):
            ctd += C[j, i] * dq[j]
        state[i] += (ctd + tau_net[i] + state[n + i]) * dt_s
        state[n + i] = (p - state[i]) * gain_per_s
    state[2 * n] = 1.0


@njit(cache=True)
def _cholesky_solve(A: np.ndarray, B: np.ndarray) -> bool:
    """Solve ``A X = B`` for SPD ``A`` by Cholesky, X into B (A's upper triangle is read).
    False (B partly written) when ``A`` is not positive definite. Twin of
    ``skills.control.dls_kernel._solve_spd``, on purpose: see there."""
    n = A.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            t = A[j, i]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / d
    m = B.shape[1]
    for c in range(m):
        for i in range(n):
            t = B[i, c]
            for k in range(i):
                t -= L[i, k] * B[k, c]
            B[i, c] = t / L[i, i]
        for i in range(n - 1, -1, -1):
            t = B[i, c]
            for k in range(i + 1, n):
                t -= L[k, i] * B[k, c]
            B[i, c] = t / L[i, i]
    return True


@njit(cache=True)
def task_inertia_into(
    M_upper: np.ndarray,
    J: np.ndarray,
    regularisation: float,
    inertia: np.ndarray,
    inertia_sqrt: np.ndarray,
    nullspace: np.ndarray,
    jacobian_pinv_t: np.ndarray,
) -> bool:
    """``Lambda``, ``Lambda^1/2``, ``N`` and ``(J^T)^+`` (``hybrid.TaskInertia``) into the outputs.

    ``Lambda = (J M^-1 J^T + mu I)^-1`` from one eigendecomposition (LAPACK ``syevd``, as
    ``numpy.linalg.eigh``), ``N = I - J^T Lambda J M^-1``, ``(J^T)^+ = (J J^T + 1e-8 I)^-1 J``.
    False (outputs untouched) when M is not positive definite.
    """
    m, n = J.shape
    Minv_Jt = np.empty((n, m))
    for i in range(n):
        for k in range(m):
            Minv_Jt[i, k] = J[k, i]
    if not _cholesky_solve(M_upper, Minv_Jt):
        return False
    A = np.empty((m, m))
    for a in range(m):
        for b in range(m):
            s = 0.0
            for i in range(n):
                s += J[a, i] * Minv_Jt[i, b]
            A[a, b] = s
        A[a, a] += regularisation
    for a in range(m):  # exactly symmetric for the eigensolver
        for b in range(a):
            A[a, b] = A[b, a]
    w, V = np.linalg.eigh(A)
    for a in range(m):
        for b in range(m):
            s = 0.0
            s2 = 0.0
            for k in range(m):
                vv = V[a, k] * V[b, k]
                s += vv / w[k]
                s2 += vv / math.sqrt(w[k])
            inertia[a, b] = s
            inertia_sqrt[a, b] = s2
    # N = I - J^T (Lambda Minv_Jt^T)
    LMt = np.empty((m, n))
    for a in range(m):
        for i in range(n):
            s = 0.0
            for b in range(m):
                s += inertia[a, b] * Minv_Jt[i, b]
            LMt[a, i] = s
    for i in range(n):
        for j in range(n):
            s = 0.0
            for a in range(m):
                s += J[a, i] * LMt[a, j]
            nullspace[i, j] = (1.0 if i == j else 0.0) - s
    JJt = np.empty((m, m))
    for a in range(m):
        for b in range(m):
            s = 0.0
            for i in range(n):
                s += J[a, i] * J[b, i]
            JJt[a, b] = s
        JJt[a, a] += 1e-8
    X = J.copy()
    if _cholesky_solve(JJt, X):
        jacobian_pinv_t[:, :] = X
    else:
        jacobian_pinv_t[:, :] = np.linalg.solve(JJt, np.ascontiguousarray(J))
    return True


@njit(cache=True)
def impedance_into(
    inertia_sqrt: np.ndarray,
    v: np.ndarray,
    e_p: np.ndarray,
    e_o: np.ndarray,
    z: np.ndarray,
    k_t: float,
    k_z: float,
    k_r: float,
    zeta: float,
    F: np.ndarray,
) -> None:
    """``F_imp = -K_C e - D_C v`` (eq. 2-6) into ``F`` (6): force [N], torque [N m], world axes.

    ``R diag(k_t, k_t, k_z) R^T = k_t I + (k_z - k_t) z z^T`` (``z`` the tip's z axis), so
    ``K_C`` and ``K_C^1/2`` act on a vector through dot products with ``z``;
    ``D_C v = zeta (A K^1/2 v + K^1/2 A v)`` with ``A = Lambda^1/2`` (symmetric).
    """
    s_t = math.sqrt(k_t)
    s_r = math.sqrt(k_r)
    c = math.sqrt(k_z) - s_t
    zx, zy, zz = z[0], z[1], z[2]
    cz = c * (zx * v[0] + zy * v[1] + zz * v[2])
    kv = np.empty(6)
    kv[0] = s_t * v[0] + cz * zx
    kv[1] = s_t * v[1] + cz * zy
    kv[2] = s_t * v[2] + cz * zz
    kv[3] = s_r * v[3]
    kv[4] = s_r * v[4]
    kv[5] = s_r * v[5]
    a = np.empty(6)  # v A
    b = np.empty(6)  # (K^1/2 v) A
    for j in range(6):
        sa = 0.0
        sb = 0.0
        for i in range(6):
            sa += v[i] * inertia_sqrt[i, j]
            sb += kv[i] * inertia_sqrt[i, j]
        a[j] = sa
        b[j] = sb
    ca = c * (zx * a[0] + zy * a[1] + zz * a[2])
    ce = (k_z - k_t) * (zx * e_p[0] + zy * e_p[1] + zz * e_p[2])
    for i in range(3):
        F[i] = -zeta * (b[i] + s_t * a[i] + ca * z[i]) - (k_t * e_p[i] + ce * z[i])
        F[3 + i] = -zeta * (b[3 + i] + s_r * a[3 + i]) - k_r * e_o[i]


@njit(cache=True)
def hybrid_step(
    M_upper: np.ndarray,
    C: np.ndarray,
    T_point: np.ndarray,
    J: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    tau_prev: np.ndarray,
    g: np.ndarray,
    dt_s: float,
    observer_gain_per_s: float,
    observer_state: np.ndarray,
    target: np.ndarray,
    target_velocity: np.ndarray,
    contact: np.ndarray,
    q_null: np.ndarray,
    gains: np.ndarray,
    force_n: float,
    force_enabled: bool,
    refresh_inertia: bool,
    inertia: np.ndarray,
    inertia_sqrt: np.ndarray,
    nullspace: np.ndarray,
    jacobian_pinv_t: np.ndarray,
    force_state: np.ndarray,
    status: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """One servo step of the hybrid law (``skills.control.hybrid`` module docstring).

    Args:
        M_upper: M(q) with its upper triangle valid (n, n). C: Coriolis matrix (n, n).
        T_point: the point of interest's pose (4, 4). J: its Jacobian ``J_cr`` (6, n).
        q, dq: joints [rad, rad/s]. tau_prev: the torque applied over the last period [N m].
        g: g(q) when the controller compensates gravity, else zeros [N m].
        dt_s: servo period [s]. observer_gain_per_s: K_O [1/s].
        observer_state: the observer's memory (:func:`momentum_update`), updated.
        target: the target pose (4, 4). target_velocity: its twist (6) [m/s, rad/s].
        contact: the contact point (3) [m], NaN in x: the target's position.
        q_null: the null-space posture (n). gains: ``GAINS`` in order.
        force_n: f_d [N]. force_enabled: the force loop is on.
        refresh_inertia: recompute the task inertia from this step's M and J.
        inertia, inertia_sqrt, nullspace, jacobian_pinv_t: the task inertia (kept between
            steps; rewritten when refreshed).
        force_state: ``FORCE_STATE``, updated. status: ``STATUS_FIELDS``, written.

    Returns:
        (tau [N m] (n), the observer's contact wrench (6) at the point, world axes), fresh.
    """
    n = q.shape[0]
    k_t, k_r, zeta = gains[0], gains[1], gains[2]
    kp, ki, kd = gains[3], gains[4], gains[5]
    delta_imp, delta_frc, lim = gains[6], gains[7], gains[8]
    k_n, d_n = gains[9], gains[10]
    tau_net = np.empty(n)
    for i in range(n):
        tau_net[i] = tau_prev[i] - g[i]
    momentum_update(M_upper, C, dq, tau_net, dt_s, observer_gain_per_s, observer_state)
    r = observer_state[n : 2 * n]
    zx, zy, zz = T_point[0, 2], T_point[1, 2], T_point[2, 2]
    px, py, pz = T_point[0, 3], T_point[1, 3], T_point[2, 3]
    # R R_d^T: entry (i, j) = row i of R . row j of R_d
    e = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            e[i, j] = (
                T_point[i, 0] * target[j, 0]
                + T_point[i, 1] * target[j, 1]
                + T_point[i, 2] * target[j, 2]
            )
    e_o = np.empty(3)
    e_o[0] = 0.5 * (e[2, 1] - e[1, 2])
    e_o[1] = 0.5 * (e[0, 2] - e[2, 0])
    e_o[2] = 0.5 * (e[1, 0] - e[0, 1])
    e_p = np.empty(3)
    e_p[0] = px - target[0, 3]
    e_p[1] = py - target[1, 3]
    e_p[2] = pz - target[2, 3]
    ex, ey, ez = e_p[0], e_p[1], e_p[2]
    dist = math.sqrt(ex * ex + ey * ey + ez * ez)
    r_imp = cosine_step(abs(ex * zx + ey * zy + ez * zz) / delta_imp) if force_enabled else 1.0
    if math.isnan(contact[0]):
        d_contact = dist
    else:
        cx, cy, cz = contact[0], contact[1], contact[2]
        d_contact = math.sqrt((px - cx) ** 2 + (py - cy) ** 2 + (pz - cz) ** 2)
    r_frc = 1.0 - cosine_step(d_contact / delta_frc) if force_enabled else 0.0
    if refresh_inertia and not task_inertia_into(
        M_upper, J, 1e-6, inertia, inertia_sqrt, nullspace, jacobian_pinv_t
    ):
        raise ValueError("hybrid: the mass matrix is not positive definite")
    wrench = np.empty(6)  # the observer's contact wrench, eq. 10
    for a in range(6):
        s = 0.0
        for i in range(n):
            s += jacobian_pinv_t[a, i] * r[i]
        wrench[a] = s
    v = np.empty(6)
    for a in range(6):
        s = 0.0
        for i in range(n):
            s += J[a, i] * dq[i]
        v[a] = s - target_velocity[a]
    z = np.empty(3)
    z[0], z[1], z[2] = zx, zy, zz
    F = np.empty(6)
    impedance_into(inertia_sqrt, v, e_p, e_o, z, k_t, r_imp * k_t, k_r, zeta, F)
    f_contact = -(wrench[0] * zx + wrench[1] * zy + wrench[2] * zz)
    f_cmd = 0.0
    if r_frc > 0.0:
        ef = force_n - f_contact
        force_state[0] = min(lim, max(-lim, force_state[0] + ki * r_frc * ef * dt_s))
        d_ef = 0.0 if force_state[2] == 0.0 else (ef - force_state[1]) / dt_s
        force_state[1] = ef
        force_state[2] = 1.0
        f_cmd = r_frc * (force_n + kp * ef + force_state[0] + kd * d_ef)
    else:
        force_state[2] = 0.0
    F[0] += f_cmd * zx
    F[1] += f_cmd * zy
    F[2] += f_cmd * zz
    # J^T F + N (k_n (q_null - q) - d_n dq) (+ g)
    u = np.empty(n)
    for j in range(n):
        u[j] = k_n * (q_null[j] - q[j]) - d_n * dq[j]
    tau = np.empty(n)
    for i in range(n):
        s = 0.0
        for a in range(6):
            s += J[a, i] * F[a]
        t = 0.0
        for j in range(n):
            t += nullspace[i, j] * u[j]
        tau[i] = s + t + g[i]
    status[0] = r_imp
    status[1] = r_frc
    status[2] = f_contact
    status[3] = dist
    status[4] = d_contact
    status[5] = f_cmd
    status[6] = math.acos(min(1.0, max(-1.0, 0.5 * (e[0, 0] + e[1, 1] + e[2, 2] - 1.0))))
    return tau, wrench


_DEPENDS = sources_hash(dynamics_kernel, dls_kernel)
"""The sources :func:`hybrid_period` calls into: numba's cache keys a function on its own file
only, so their hash enters it as a closure constant (part of the cache key): a changed callee
recompiles instead of loading stale machine code."""


def _build_hybrid_period():  # type: ignore[no-untyped-def]
    depends = _DEPENDS  # the closure's only cell: callees are globals (a pickled dispatcher
    # in the closure would change the cache key every process)

    @njit(cache=True)
    def hybrid_period(  # type: ignore[no-untyped-def]
        dyn_floats: np.ndarray,
        dyn_ints: np.ndarray,
        dyn_work: np.ndarray,
        with_gravity: bool,
        q: np.ndarray,
        dq: np.ndarray,
        tau_prev: np.ndarray,
        dt_s: float,
        observer_gain_per_s: float,
        observer_state: np.ndarray,
        target: np.ndarray,
        target_velocity: np.ndarray,
        contact: np.ndarray,
        q_null: np.ndarray,
        gains: np.ndarray,
        force_n: float,
        force_enabled: bool,
        refresh_inertia: bool,
        inertia: np.ndarray,
        inertia_sqrt: np.ndarray,
        nullspace: np.ndarray,
        jacobian_pinv_t: np.ndarray,
        force_state: np.ndarray,
        status: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:func:`hybrid_step` with the rigid-body terms from the compiled dynamics
        (``skills.control.dynamics_kernel``, a ``PackedDynamics`` as ``dyn_*``) instead of
        pinocchio: one call per servo step.

        ``with_gravity``: compute g(q) and add it (``gravity_compensation``); else g = 0. The other
        arguments are :func:`hybrid_step`'s.

        Returns:
            ``(tau, wrench, T_point)``: :func:`hybrid_step`'s two and the point's pose (4, 4), a
            fresh array.
        """
        if len(depends) == 0:  # never: keeps the callees' hash in the cache key
            dt_s = 0.0
        n = q.shape[0]
        M = np.empty((n, n))
        C = np.empty((n, n))
        T = np.empty((4, 4))
        J = np.empty((6, n))
        g = np.zeros(n)
        servo_terms_packed(q, dq, dyn_floats, dyn_ints, dyn_work, M, C, T, J, g, with_gravity)
        tau, wrench = hybrid_step(
            M, C, T, J, q, dq, tau_prev, g, dt_s, observer_gain_per_s, observer_state, target,
            target_velocity, contact, q_null, gains, force_n, force_enabled, refresh_inertia,
            inertia, inertia_sqrt, nullspace, jacobian_pinv_t, force_state, status,
        )  # fmt: skip
        return tau, wrench, T

    return hybrid_period


hybrid_period = _build_hybrid_period()


def warm_up(n: int = 7) -> None:
    """Load (or compile, the first time on a machine) every function above for the argument
    types the servo step passes: C-ordered float64 arrays, floats and bools.

    Runs on import, so the cost (the first numba call of a process initialises its compiler,
    about a CPU-second; each cached function then loads in milliseconds) is paid where the
    module is imported, not in the first servo step: a sweep's warm server imports this module
    once and every trial forked from it starts loaded.
    """
    M, C, T = np.eye(n), np.zeros((n, n)), np.eye(4)
    J = np.eye(6, n)
    z6, zn = np.zeros(6), np.zeros(n)
    inertia = (np.eye(6), np.eye(6), np.eye(n), np.zeros((6, n)))
    observer_state = np.zeros(2 * n + 1)
    for _ in range(2):  # the observer's first step and a later one
        hybrid_step(
            M, C, T, J, zn, zn, zn, zn, 1e-3, 100.0, observer_state, T, z6,
            np.full(3, np.nan), zn, np.ones(len(GAINS)), 10.0, True, True, *inertia,
            np.zeros(len(FORCE_STATE)), np.zeros(len(STATUS_FIELDS)),
        )  # fmt: skip
    chain = chain_for_warm_up(n)
    for with_gravity in (False, True):
        hybrid_period(
            *chain, with_gravity, zn, zn, zn, 1e-3, 100.0, observer_state, T, z6,
            np.full(3, np.nan), zn, np.ones(len(GAINS)), 10.0, True, True, *inertia,
            np.zeros(len(FORCE_STATE)), np.zeros(len(STATUS_FIELDS)),
        )  # fmt: skip
    impedance_into(np.eye(6), z6, np.zeros(3), np.zeros(3), np.ones(3), 1.0, 1.0, 1.0, 1.0, z6)
    cosine_step(0.5)


warm_up()
