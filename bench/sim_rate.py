"""Simulation rate per scene: servo loop + physics without rendering, and RGB-D render times.

Prints one JSON line per scene::

    {"bench": "sim_rate", "scene": NAME, "physics_steps_per_s": ..., "realtime_factor": ...,
     "render_rgbd_ms_640x480": ..., "render_rgbd_ms_320x240": ...}

The real-time factor is simulated time over wall time of ``world.advance`` at the scene's servo
rate with the servo manager's initial ``hold`` session on every joint (it runs once per servo
period like any session). Render times are the median
of RGB + depth captures of the scene's first camera (shadows off, no multisampling). For
``torso_dual_arm`` the line also carries ``realtime_factor_dls15``: the same with the 15-DoF
dual-arm DLS as a ``dls`` session on the ``both`` group (both grippers tracking targets 5 cm
away), as during the box task. Target: every scene at
least 5x faster than real time without rendering.

``--task A|B|C`` instead runs that system's full task in this process (as
``bench/system_speed.py`` does: ``executive.cli.main`` with the README's tree, scene, timeline
and seed) and prints the physics cost per phase of the task, one line per phase and one for the
whole task::

    {"bench": "sim_rate", "figure": "task_phase", "system": "C", "phase": "grasp_metrics+lift",
     "sim_s": ..., "physics_us_per_step": ..., "physics_cpu_ms_per_sim_s": ...,
     "solver_iterations": ..., "nefc": ..., "ncon": ..., "awake_bodies": ...}

A phase is the tree's running leaves at the tick (the last two in tree order, guards that only
watch for an abort left out). The physics cost is the thread CPU time of the servo loop's
``mj_step`` call (``MujocoJointIO.simulate``) per physics step [us] and per simulated second
[ms]; CPU, not wall time, because the machine is shared. The solver figures are those of the
last physics step of each call, averaged over the phase's calls. Measured inside the task the
step costs 2-3x what the same states cost stepped back to back (``mj_step`` runs with caches
the rest of the servo loop has evicted), so this is the figure the 10x budget sees.
Wrapping ``simulate`` turns the compiled servo batches off (``MujocoWorld.advance`` batches
only unobserved servo loops, ``drivers/mujoco/servo_batch.py``): every period runs the Python
servo loop, so the step's caches are those of the Python path, not of the batch the task runs
with. The batch's physics is not timed here; see its share in the whole task's CPU
(``bench/system_speed.py``) or in stepped captured states.

``--timers`` (with ``--task``) adds MuJoCo's own stage timers (``mjData.timer``) to every line:
``"stage_us_per_step": {"collision": ..., "col_broad": ..., "col_narrow": ..., "kinematics": ...,
"inertia": ..., "make": ..., "project": ..., "velocity": ..., "actuation": ..., "constraint": ...,
"advance": ..., "step": ...}``, mean microseconds per physics step of each stage. MuJoCo times
its stages only through a ``mjcb_time`` callback; the bench compiles a three-line C clock
(``CLOCK_MONOTONIC``, about 20 ns a call; needs ``cc``) so that the timers cost next to
nothing, and falls back to ``time.perf_counter`` (a Python call, about 0.3 us each, some 30 a
step: then read the shares, not the sums). Stage timers are wall time: on a loaded machine
they include time the thread waited for the CPU.

Usage: ``python bench/sim_rate.py [--sim-s 5] [--frames 10] [--scene NAME ...]``,
``python bench/sim_rate.py --task C [--seed N] [--timers]``
"""

from __future__ import annotations

import argparse
import ctypes
import json
import shutil
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from contextlib import redirect_stdout
from dataclasses import dataclass

import numpy as np

import drivers.mujoco  # noqa: F401  (selects the headless renderer before mujoco loads)

# isort: split
import mujoco

from drivers.mujoco.camera import MujocoCamera, intrinsics_from_fovy
from drivers.mujoco.world import MujocoWorld
from drivers.scenes import build_world

SCENES = ("torso_dual_arm", "dual_panda", "arm_hand")


def render_ms(world: MujocoWorld, width: int, height: int, frames: int) -> float:
    """Median wall time of one RGB + depth capture at ``width`` x ``height`` [ms]."""
    name, spec = next(iter(world.robot_file.cameras.items()))
    cam = world.robot.cameras[name]
    probe = MujocoCamera(
        name,
        world.data,
        world.model.camera(name).id,
        intrinsics_from_fovy(width, height, spec.fovy_deg),
        spec.far_m,
        world.renderers,
        cam.pose,
        world.io.faults,
    )
    probe.capture()  # creates the renderer
    times = []
    for _ in range(frames):
        t0 = time.perf_counter()
        probe.capture(depth=True)
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e3)


def dls_realtime_factor(sim_s: float) -> float:
    """Real-time factor of system A with a 15-DoF ``dls`` session driving both grippers."""
    from ambidex.session import ControllerSpec, SetTargets

    with build_world("torso_dual_arm", seed=0) as world:
        both = world.robot.arms["both"]
        frames = ("left_gripper", "right_gripper")
        targets = [both.frame_pose(f) for f in frames]
        targets[0][1, 3] -= 0.05
        targets[1][1, 3] += 0.05
        session = both.open_session(ControllerSpec("dls"))
        session.send(SetTargets(tuple(targets)))
        world.advance(0.1)
        t0, t_sim0 = time.perf_counter(), world.now_s()
        world.advance(sim_s)
        return (world.now_s() - t_sim0) / (time.perf_counter() - t0)


def measure(scene: str, sim_s: float, frames: int) -> dict[str, object]:
    """Benchmark one scene."""
    with build_world(scene, seed=0) as world:
        world.advance(0.1)  # warm up
        steps0, t_sim0 = world.io.steps, world.now_s()
        t0 = time.perf_counter()
        world.advance(sim_s)
        wall = time.perf_counter() - t0
        physics_steps = (world.io.steps - steps0) * world.io.substeps
        out: dict[str, object] = {
            "bench": "sim_rate",
            "scene": scene,
            "servo_rate_hz": world.robot_file.servo_rate_hz,
            "physics_steps_per_s": round(physics_steps / wall, 1),
            "realtime_factor": round((world.now_s() - t_sim0) / wall, 2),
            "render_rgbd_ms_640x480": round(render_ms(world, 640, 480, frames), 2),
            "render_rgbd_ms_320x240": round(render_ms(world, 320, 240, frames), 2),
        }
    if scene == "torso_dual_arm":
        out["realtime_factor_dls15"] = round(dls_realtime_factor(sim_s), 2)
    return out


STAGES = {
    "collision": mujoco.mjtTimer.mjTIMER_POS_COLLISION,
    "col_broad": mujoco.mjtTimer.mjTIMER_COL_BROAD,
    "col_narrow": mujoco.mjtTimer.mjTIMER_COL_NARROW,
    "kinematics": mujoco.mjtTimer.mjTIMER_POS_KINEMATICS,
    "inertia": mujoco.mjtTimer.mjTIMER_POS_INERTIA,
    "make": mujoco.mjtTimer.mjTIMER_POS_MAKE,
    "project": mujoco.mjtTimer.mjTIMER_POS_PROJECT,
    "velocity": mujoco.mjtTimer.mjTIMER_VELOCITY,
    "actuation": mujoco.mjtTimer.mjTIMER_ACTUATION,
    "constraint": mujoco.mjtTimer.mjTIMER_CONSTRAINT,
    "advance": mujoco.mjtTimer.mjTIMER_ADVANCE,
    "step": mujoco.mjtTimer.mjTIMER_STEP,
}
"""``--timers``' stages: MuJoCo's timers (``mjtTimer``) by the names the JSON lines use."""

_CLOCK_C = (
    "#include <time.h>\n"
    "double ambidex_clock_us(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t);"
    " return t.tv_sec * 1e6 + t.tv_nsec * 1e-3; }\n"
)


def install_stage_clock(workdir: str) -> str:
    """Install a clock for MuJoCo's stage timers (``mjcb_time``); return which one.

    A C function compiled into ``workdir`` when a C compiler is found (microseconds, monotonic),
    else ``time.perf_counter`` scaled to microseconds (a Python call per timer event).
    """
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is not None:
        src, lib = f"{workdir}/clock.c", f"{workdir}/libclock.so"
        with open(src, "w") as f:
            f.write(_CLOCK_C)
        if subprocess.run([cc, "-O2", "-shared", "-fPIC", "-o", lib, src]).returncode == 0:
            fn = ctypes.CDLL(lib).ambidex_clock_us
            mujoco.set_mjcb_time(ctypes.cast(fn, ctypes.CFUNCTYPE(ctypes.c_double)))
            return "c_monotonic"
    mujoco.set_mjcb_time(lambda: time.perf_counter() * 1e6)
    return "python_perf_counter"


@dataclass
class PhaseCost:
    """Physics figures summed over the servo periods of one phase of a task."""

    calls: int = 0
    steps: int = 0
    cpu_s: float = 0.0
    sim_s: float = 0.0
    iterations: int = 0
    nefc: int = 0
    ncon: int = 0
    awake: int = 0
    stage_us: np.ndarray | None = None


def _running_leaves(root: object) -> str:
    """The phase label: the last two running leaves in tree order, abort watchers left out."""
    import py_trees

    names = [
        b.name
        for b in root.iterate()  # type: ignore[attr-defined]
        if not b.children and b.status == py_trees.common.Status.RUNNING and "abort" not in b.name
    ]
    return "+".join(names[-2:]) if names else "idle"


def task_phases(system: str, seed: str | None, timers: bool = False) -> list[dict[str, object]]:
    """Run ``system``'s full task in this process; its physics cost per phase (module docstring).

    Wraps ``Runner._loop`` (to see the tree), ``MujocoWorld.advance`` (the phase of each tick)
    and ``MujocoJointIO.simulate`` (the timed physics call) for the duration of the run; with
    ``timers``, MuJoCo's stage timers are read after each call (outside the timed part).
    """
    from system_speed import SYSTEMS  # bench/ is the script's directory, first on sys.path

    from drivers.mujoco.joint_io import MujocoJointIO
    from executive import cli, runner

    argv = list(SYSTEMS[system])
    if seed is not None:
        argv[argv.index("--seed") + 1] = seed
    costs: dict[str, PhaseCost] = defaultdict(PhaseCost)
    seen: dict[str, None] = {}
    now = {"phase": "setup"}
    roots: list[object] = []
    loop, advance, simulate = runner.Runner._loop, MujocoWorld.advance, MujocoJointIO.simulate

    def seen_loop(self: runner.Runner, stats: object) -> runner.Outcome:
        roots.append(self.root)
        return loop(self, stats)  # type: ignore[arg-type]

    def phased_advance(self: MujocoWorld, duration_s: float) -> None:
        if roots:
            now["phase"] = _running_leaves(roots[-1])
        advance(self, duration_s)

    def timed_simulate(self: MujocoJointIO) -> None:
        t0 = time.thread_time()
        simulate(self)
        cost = costs[now["phase"]]
        seen.setdefault(now["phase"])
        cost.cpu_s += time.thread_time() - t0
        cost.calls += 1
        cost.steps += self.substeps
        cost.sim_s += self.substeps * self._model.opt.timestep
        d = self._data
        cost.iterations += int(d.solver_niter[0])
        cost.nefc += d.nefc
        cost.ncon += d.ncon
        cost.awake += d.nbody_awake
        if timers:
            now_us = np.array([d.timer[t].duration for t in STAGES.values()])
            last = last_us.get(id(d), np.zeros(len(STAGES)))
            cost.stage_us = (0.0 if cost.stage_us is None else cost.stage_us) + now_us - last
            last_us[id(d)] = now_us

    last_us: dict[int, np.ndarray] = {}
    clock = None
    runner.Runner._loop = seen_loop  # type: ignore[method-assign]
    MujocoWorld.advance = phased_advance  # type: ignore[method-assign]
    MujocoJointIO.simulate = timed_simulate  # type: ignore[method-assign]
    try:
        # the run's summary line goes to stderr: stdout carries the JSON lines only
        with (
            tempfile.TemporaryDirectory(prefix="sim_rate_task_") as tmp,
            redirect_stdout(sys.stderr),
        ):
            if timers:
                clock = install_stage_clock(tmp)
            code = cli.main(["run", *argv, "--record", f"{tmp}/run", "--no-plots", "-q"])
    finally:
        runner.Runner._loop = loop  # type: ignore[method-assign]
        MujocoWorld.advance = advance  # type: ignore[method-assign]
        MujocoJointIO.simulate = simulate  # type: ignore[method-assign]
        if timers:
            mujoco.set_mjcb_time(None)
    rows = []
    total = PhaseCost()
    for phase in seen:
        c = costs[phase]
        for field in ("calls", "steps", "cpu_s", "sim_s", "iterations", "nefc", "ncon", "awake"):
            setattr(total, field, getattr(total, field) + getattr(c, field))
        if c.stage_us is not None:
            total.stage_us = (0.0 if total.stage_us is None else total.stage_us) + c.stage_us
        rows.append(_phase_line(system, phase, c))
    rows.append({**_phase_line(system, "task", total), "exit_code": code})
    if clock is not None:
        rows[-1]["stage_clock"] = clock
    return rows


def _phase_line(system: str, phase: str, c: PhaseCost) -> dict[str, object]:
    """One JSON line of ``--task``: the phase's physics figures (module docstring)."""
    line = {
        "bench": "sim_rate",
        "figure": "task_phase",
        "system": system,
        "phase": phase,
        "sim_s": round(c.sim_s, 3),
        "physics_us_per_step": round(c.cpu_s / max(c.steps, 1) * 1e6, 1),
        "physics_cpu_ms_per_sim_s": round(c.cpu_s / max(c.sim_s, 1e-9) * 1e3, 1),
        "solver_iterations": round(c.iterations / max(c.calls, 1), 2),
        "nefc": round(c.nefc / max(c.calls, 1), 1),
        "ncon": round(c.ncon / max(c.calls, 1), 1),
        "awake_bodies": round(c.awake / max(c.calls, 1), 1),
    }
    if c.stage_us is not None:
        per_step = c.stage_us / max(c.steps, 1)
        stages = zip(STAGES, per_step, strict=True)
        line["stage_us_per_step"] = {k: round(float(v), 2) for k, v in stages}
    return line


def main() -> None:
    """Run the benchmark and print one JSON line per scene (or per phase of ``--task``)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-s", type=float, default=5.0, help="simulated time per scene [s]")
    parser.add_argument("--frames", type=int, default=10, help="captures per resolution")
    parser.add_argument("--scene", action="append", choices=SCENES, help="scene(s) to run")
    parser.add_argument("--task", choices=("A", "B", "C"), help="per-phase physics of a task")
    parser.add_argument("--seed", help="with --task: the seed (default: the README's)")
    parser.add_argument(
        "--timers", action="store_true", help="with --task: MuJoCo's stage timers per phase"
    )
    args = parser.parse_args()
    if args.task is not None:
        for row in task_phases(args.task, args.seed, args.timers):
            print(json.dumps(row), flush=True)
        return
    for scene in args.scene or SCENES:
        print(json.dumps(measure(scene, args.sim_s, args.frames)), flush=True)


if __name__ == "__main__":
    main()
