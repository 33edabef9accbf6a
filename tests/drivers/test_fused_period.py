"""The compiled servo-period kernels equal the numpy reference paths bit for bit."""

from __future__ import annotations

import itertools
import math
from types import SimpleNamespace

import numpy as np
import pytest

from ambidex.servo import CommandMode
from ambidex.session import ControllerSpec, CrushMonitor, SessionState, SetTargets
from drivers.interfaces import World
from drivers.mujoco.drives import MODE_CODES, ImpedanceDrive, PositionDrive
from drivers.mujoco.fused_period import np_max, np_min
from drivers.mujoco.industrial import DeadTimeLagGenerator
from drivers.scenes import build_world
from skills.control.kinds.dls import DlsSessionParams
from skills.control.kinds.hold import ConstantParams
from skills.control.kinds.hybrid import HybridSessionParams
from skills.control.squeeze import SqueezeParams
from tests.drivers.recorder_kind import RecorderParams

POS, VEL, TRQ = (MODE_CODES[m] for m in CommandMode)
SPECIAL = (0.0, -0.0, 1.0, -1.0, 0.25, np.nan, np.inf, -np.inf)


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal bit for bit (NaN payloads and signed zeros included)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def test_the_kernels_max_and_min_are_numpys_also_for_signed_zeros_and_nans() -> None:
    for a, b in itertools.product(SPECIAL, SPECIAL):
        assert _same(np_max(a, b), np.maximum(np.array([a]), np.array([b]))[0]), (a, b)
        assert _same(np_min(a, b), np.minimum(np.array([a]), np.array([b]))[0]), (a, b)


def _schedule(n: int, periods: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Mode arrays per period: runs of one array (the JointIO passes one per set of modes)."""
    sets = [np.full(n, POS), rng.choice([POS, VEL], n), np.full(n, VEL)]
    out: list[np.ndarray] = []
    while len(out) < periods:
        out += [sets[int(rng.integers(len(sets)))]] * int(rng.integers(1, 40))
    return out[:periods]


@pytest.mark.parametrize("delay_steps", [None, 0, 5])
def test_the_compiled_position_drive_equals_numpy_through_mode_switches_and_limits(
    delay_steps: int | None,
) -> None:
    n, dt, periods = 4, 2e-3, 400
    rng = np.random.default_rng(7)
    q_min, q_max = np.array([-1.0, -0.5, 0.0, -2.0]), np.array([1.0, 0.5, 0.0, 2.0])
    q0 = np.array([0.2, -0.1, 0.0, 1.0])
    drives, datas = [], []
    for compiled in (True, False):
        data = SimpleNamespace(ctrl=np.zeros(n + 1), qfrc_actuator=np.zeros(n))
        gen = None
        if delay_steps is not None:
            dq_max = np.array([0.5, 1.0, 2.0, 0.1])
            gen = DeadTimeLagGenerator(q0, dt, delay_steps * dt, 0.03, dq_max)
        drive = PositionDrive(data, np.arange(1, n + 1), np.arange(n), dt, q_min, q_max, gen,
                              compiled=compiled)  # fmt: skip
        drive.reset(q0)
        drives.append(drive)
        datas.append(data)
    for modes in _schedule(n, periods, rng):
        values = rng.normal(0.0, 0.8, n)  # beyond the limits too
        values[2] = -0.0 if rng.random() < 0.5 else values[2]  # a zero-width joint range
        for drive in drives:
            drive.apply(modes, values, np.zeros(n), np.zeros(n))
        assert _same(datas[0].ctrl, datas[1].ctrl)
        assert _same(drives[0].target, drives[1].target)
        if delay_steps is not None:
            assert _same(drives[0].generator.reference, drives[1].generator.reference)
    # a reset in the middle starts both again from rest
    for drive in drives:
        drive.reset(q0 + 0.1)
        drive.apply(np.full(n, POS), q0, np.zeros(n), np.zeros(n))
    assert _same(datas[0].ctrl, datas[1].ctrl)


def test_the_compiled_impedance_drive_equals_numpy_through_torque_runs_and_mode_switches() -> None:
    n, dt = 3, 1e-3
    rng = np.random.default_rng(11)
    k, d, tau_max = np.array([100.0, 200.0, 50.0]), np.array([5.0, 8.0, 2.0]), np.full(n, 20.0)
    drives, datas = [], []
    for compiled in (True, False):
        data = SimpleNamespace(ctrl=np.zeros(n + 2))
        drive = ImpedanceDrive(data, np.arange(1, n + 1), np.arange(n), dt, k, d, tau_max,
                               compiled=compiled)  # fmt: skip
        drive.reset(np.array([0.1, -0.2, 0.3]))
        drives.append(drive)
        datas.append(data)
    sets = [np.full(n, TRQ), np.array([TRQ, POS, VEL]), np.array([TRQ, POS, POS]),
            np.full(n, POS), np.full(n, VEL)]  # fmt: skip
    for _ in range(60):
        modes = sets[int(rng.integers(len(sets)))]
        for _ in range(int(rng.integers(1, 8))):
            values = rng.normal(0.0, 30.0, n)  # torques beyond tau_max too
            q, dq = rng.normal(0.0, 0.3, n), rng.normal(0.0, 0.1, n)
            for drive in drives:
                drive.apply(modes, values, q, dq)
            assert _same(datas[0].ctrl, datas[1].ctrl)
            assert _same(drives[0].applied_torque(), drives[1].applied_torque())
            assert _same(drives[0].target, drives[1].target)


@pytest.mark.parametrize("scene", ["torso_dual_arm", "dual_panda"])
def test_the_compiled_sample_equals_the_general_path_without_noise(scene: str) -> None:
    world = build_world(scene, seed=1)
    io = world.io
    assert io._plain  # the scenes' default faults: no noise, no dropouts
    world.advance(0.05)  # contacts and motion: forces and velocities that are not zero
    for _ in range(5):
        fast = io._sample()
        io._plain = False
        try:
            general = io._sample()
        finally:
            io._plain = True
        assert fast.stamp_s == general.stamp_s
        for a, b in zip(
            (fast.q, fast.dq, fast.tau, fast.tau_commanded),
            (general.q, general.dq, general.tau, general.tau_commanded),
            strict=True,
        ):
            assert _same(a, b)
        assert list(fast.wrenches) == list(general.wrenches) == list(io.ft_sensors)
        for name, w in general.wrenches.items():
            assert _same(fast.wrenches[name], w)
        assert fast.valid == general.valid
        world.advance(0.01)
    # each sample is fresh: a later one does not change an earlier one's arrays
    before = io.read()
    kept = before.q.copy()
    world.advance(0.01)
    assert io.read() is not before and _same(before.q, kept)


def _state(world: World) -> bytes:
    d = world.data
    return b"".join(np.asarray(a, dtype=float).tobytes() for a in (d.qpos, d.qvel, d.ctrl))


def _script(world: World, scene: str) -> list[bytes]:
    """A few hundred servo periods of the scene's own controllers, with a retarget, a mode
    change and a session whose non-finite output fails it (its joints hold); the state after
    each stage."""
    arms = world.robot.arms
    out = []
    if scene == "torso_dual_arm":
        main = arms["both"].open_session(
            ControllerSpec("dls", DlsSessionParams(squeeze=SqueezeParams()))
        )
        arms["both"].attach_monitor(CrushMonitor(500.0))
        world.advance(0.2)
        out.append(_state(world))
        poses = [T.copy() for T in main.status().setpoints]
        poses[0][:3, 3] += (0.02, 0.0, -0.01)
        main.send(SetTargets(tuple(poses)))
    else:
        handles = {}
        for name in ("left", "right"):
            handles[name] = arms[name].open_session(ControllerSpec("hybrid", HybridSessionParams()))
            arms[name].attach_monitor(CrushMonitor(500.0))
        world.advance(0.2)
        out.append(_state(world))
        T = arms["left"].frame_pose(arms["left"].frames["tip"]).copy()
        T[:3, 3] += (0.0, 0.02, 0.01)
        handles["left"].send(SetTargets((T,)))
    world.advance(0.2)
    out.append(_state(world))
    n = len(arms["right"].joint_names)
    velocity = ConstantParams.model_validate({"mode": "velocity", "values": (0.05,) * n})
    arms["right"].open_session(ControllerSpec("constant", velocity))  # a mode change
    world.advance(0.2)
    out.append(_state(world))
    bad = arms["left"].open_session(
        ControllerSpec("test_recorder", RecorderParams(value=(math.nan,) * n))
    )
    world.advance(0.2)
    assert bad.status().state is SessionState.FAILED  # and its joints hold
    out.append(_state(world))
    return out


@pytest.mark.parametrize("scene", ["torso_dual_arm", "dual_panda"])
def test_the_compiled_period_equals_the_reference_paths_over_a_scripted_run(scene: str) -> None:
    fast, reference = build_world(scene, seed=1), build_world(scene, seed=1)
    reference.io.use_reference_paths()
    assert _script(fast, scene) == _script(reference, scene)


def test_with_noise_the_sample_takes_the_general_path_and_draws_the_noise() -> None:
    noisy = {"faults": {"noise": {"q_std_rad": 1e-3, "force_std_n": 0.5}}}
    world = build_world("torso_dual_arm", seed=1, options=noisy)
    world.advance(0.01)
    m = world.io.read()
    true = world.io.true_state()
    assert not np.array_equal(m.q, true.q)  # the noise is drawn: not the compiled copy
    assert np.abs(m.q - true.q).max() < 1e-2
