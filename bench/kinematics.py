"""Kinematics and dynamics costs of the pinocchio models (dual_panda): one JSON line per call."""

from __future__ import annotations

import json
import time
from collections.abc import Callable

import numpy as np

from drivers.descriptions.panda import dual_panda


def time_call(fn: Callable[[], object], calls: int = 2000, repeats: int = 5) -> tuple[float, float]:
    """Min and median cost of ``fn`` over ``repeats`` batches of ``calls`` [us]."""
    per_call_us = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        per_call_us.append((time.perf_counter() - start) / calls * 1e6)
    return min(per_call_us), float(np.median(per_call_us))


def main() -> None:
    """Print the cost of FK, Jacobians, a 12 x 14 DLS solve and the observer's dynamics terms."""
    description = dual_panda()
    model = description.robot_model()
    arm = description.arm_model("left")
    rng = np.random.default_rng(0)
    q = rng.uniform(model.q_min, model.q_max)
    dq = rng.normal(size=model.nv)
    frames = ["left_tip", "right_tip"]

    def dls_step() -> np.ndarray:
        model.frame_poses(q, frames)
        J = model.stacked_jacobian(q, frames)
        return J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(12), np.zeros(12))

    def observer_terms() -> None:
        arm.mass_matrix(q[:7])
        arm.coriolis(q[:7], dq[:7])
        arm.gravity(q[:7])

    cases: list[tuple[str, Callable[[], object]]] = [
        ("fk_2frames", lambda: model.frame_poses(q, frames)),
        ("stacked_jacobian_12x14", lambda: model.stacked_jacobian(q, frames)),
        ("fk_2jac_dls_12x14", dls_step),
        ("panda_crba_coriolis_gravity", observer_terms),
        ("dual_panda_rnea", lambda: model.inverse_dynamics(q, dq, dq)),
    ]
    for name, fn in cases:
        lo, med = time_call(fn)
        print(
            json.dumps(
                {
                    "bench": "kinematics",
                    "what": name,
                    "min_us": round(lo, 2),
                    "median_us": round(med, 2),
                }
            )
        )


if __name__ == "__main__":
    main()
