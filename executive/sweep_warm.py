"""Warm trials: each trial forked from a server that imported the heavy modules once.

A fresh ``ambidex run`` process spends seconds importing pinocchio, MuJoCo, OpenCV, open3d,
SciPy and the executive before its first tick (9 s at load 10; ~2.5 s of CPU on a quiet
machine), and a sweep paid that per trial. Here one *fork server* (``multiprocessing``'s
``forkserver``: a fresh interpreter started with ``exec``, so it inherits none of the sweep's
threads) imports :func:`warm_modules` once; each trial is then a child forked from it, which
starts with every module already imported. A trial still gets its own process (and its own
session: a crash, a hang or a leak of one trial cannot reach the next, and a wall-time kill
takes its whole process group), and runs the same code as ``ambidex run``:
``executive.cli.main(spec.cli_args())`` with its stdout and stderr in the trial's log.

Fork safety: the server only imports (it never runs a tree, opens a GL context, a zenoh
session or a thread), freezes what it imported (``executive.sweep_server_freeze``: collections in
the children skip the inherited heap, whose pages stay shared), and forks from its single
thread; the server and its children have the math libraries limited to one thread
(``CHILD_THREAD_ENV``) so BLAS starts no thread pool at import either. MuJoCo's osmesa GL is
loaded by ``import mujoco`` but its contexts are created per world, in the child (or in the
world's spawned render process). Modules read their import-time environment (``MUJOCO_GL``)
when the server starts; each child's ``os.environ`` is the sweep's at the time the trial
starts.

The server lives as long as the process that started it (one per sweep process, shared by its
worker threads; one per Ray worker process under ``--ray``) and is restarted if it died.
"""

from __future__ import annotations

import atexit
import contextlib
import gc
import importlib.util
import multiprocessing
import multiprocessing.connection
import multiprocessing.context
import multiprocessing.forkserver
import os
import pkgutil
import resource
import signal
import sys
import threading
import time
import types
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import drivers.mujoco  # noqa: F401  (before the server imports mujoco: selects headless GL)
from ambidex.errors import ConfigError
from executive.sweep_trial import (
    CHILD_THREAD_ENV,
    RowDeriver,
    TrialRow,
    TrialSpec,
    prepare_dirs,
    supervise,
    trial_env,
    trial_row,
)

CORE_MODULES = (
    "numpy", "yaml", "py_trees", "ambidex.session", "executive.cli", "executive.loader",
    "executive.runner", "executive.recorder", "executive.sweep_truth", "executive.certs_cli",
    "executive.operator_cli", "executive.serve_cli", "executive.view_cli", "executive.sweep_cli",
    "executive.timeline", "executive.views", "executive.foxglove_live",
    "executive.operator_publish_cli", "drivers.zenoh.link",
)  # fmt: skip
"""Modules every run imports (the CLI, the runner, the recorder; the last three: the parser of
``ambidex run`` builds every subcommand's options, and those import zenoh and the Foxglove
server: 25 ms of CPU per trial when they were not preloaded), besides every ``behaviours``
module (loading any tree imports them all) and every module of :data:`CORE_PACKAGES`."""

CORE_PACKAGES = ("drivers.operator", "skills.operator")
"""Packages imported whole: a timeline's operator sections (skeleton, EMG, the closed-loop
operator model) import their modules while the trial loads its events (systems A and C)."""

WORLD_MODULES = (
    "scipy.linalg", "scipy.spatial", "scipy.signal", "scipy.optimize", "pinocchio", "mujoco",
    "cv2", "open3d", "executive.robot_recording", "executive.robot_state",
    "executive.foxglove_cli", "executive.foxglove_images", "drivers.interfaces",
    "drivers.managed_robot", "drivers.mujoco.assembly", "drivers.mujoco.world",
    "drivers.mujoco.render_process", "drivers.scenes", "drivers.mujoco.scenes",
    "skills.control.hybrid_kernel", "skills.control.dls_kernel", "OpenGL.arrays.numpymodule",
)  # fmt: skip
"""What a run with a world adds (its heavy imports, from ``python -X importtime`` of system B:
open3d, MuJoCo with its GL, pinocchio, SciPy, OpenCV; ~2.5 s of CPU). Preloaded only for a sweep
of a tree with a scene: a server started for a world-less sweep does not pay them, and a later
world sweep in the same process forks from that server and imports them in each trial. A missing
optional one (open3d) is skipped; a module a trial needs that is not preloaded is imported by the
trial, as a fresh process would."""

WORLD_PACKAGES = ("drivers.descriptions", "skills.control.kinds")
"""Packages imported whole for a world: the robot descriptions (the scene's) and every
controller kind (a trial imports a kind's module when it first opens one)."""

FREEZE_MODULE = "executive.sweep_server_freeze"
"""Imported last by the server: freezes what the imports made (see its docstring)."""

PROJECT_PACKAGES = ("ambidex", "behaviours", "skills", "drivers", "executive")
"""Packages whose modules already imported by the caller (its tree's) are imported too."""

WARM_TIMEOUT_S = 600.0
"""Longest wait for the server's imports [s] (~10 s of CPU; minutes on a loaded machine)."""

_POLL_S = 0.05
"""How often a sweep thread looks whether its forked trial has ended when it cannot wait on the
trial's status pipe (closed) [s]; otherwise the pipe wakes it when the server writes the exit
status."""

_lock = threading.Lock()
"""Serialises the sweep threads' use of ``multiprocessing`` (starting a process, reading an
exit status: two threads reading one status pipe would lose it) and of ``os.environ``."""

_preload_set = False


def warm_modules(world: bool = True) -> list[str]:
    """What the server imports: :data:`CORE_MODULES` and the modules of :data:`CORE_PACKAGES`,
    :data:`WORLD_MODULES` and :data:`WORLD_PACKAGES` if ``world``, every ``behaviours`` module,
    the project modules the calling process has imported, and last :data:`FREEZE_MODULE`."""
    import behaviours

    names = list(CORE_MODULES) + (list(WORLD_MODULES) if world else [])
    names += [i.name for i in pkgutil.walk_packages(behaviours.__path__, prefix="behaviours.")]
    for package in (*CORE_PACKAGES, *(WORLD_PACKAGES if world else ())):
        names += package_modules(package)
    names += sorted(m for m in sys.modules if m.split(".")[0] in PROJECT_PACKAGES)
    names = [n for n in dict.fromkeys(names) if n != FREEZE_MODULE]
    return [*names, FREEZE_MODULE]


def package_modules(package: str) -> list[str]:
    """``package`` and its modules, found without importing it (the sweep process does not
    need them: only the server imports them); [] when it is not installed."""
    spec = importlib.util.find_spec(package)
    if spec is None or spec.submodule_search_locations is None:
        return []
    found = pkgutil.iter_modules(spec.submodule_search_locations, prefix=f"{package}.")
    return [package, *(i.name for i in found)]


def server_pid() -> int | None:
    """The warm server's process id (None before the first warm trial of this process)."""
    return multiprocessing.forkserver._forkserver._forkserver_pid  # type: ignore[attr-defined]


@contextlib.contextmanager
def _server_env() -> Iterator[None]:
    """While (re)starting the server: math libraries limited to one thread (caller holds _lock)."""
    added = [name for name in CHILD_THREAD_ENV if name not in os.environ]
    for name in added:
        os.environ[name] = "1"
    try:
        yield
    finally:
        for name in added:
            os.environ.pop(name, None)


def _context(world: bool) -> multiprocessing.context.ForkServerContext:
    """The forkserver context, its server running (started now if needed, with the modules of
    :func:`warm_modules`; the first call of the process decides them; caller holds _lock)."""
    global _preload_set
    ctx = multiprocessing.get_context("forkserver")
    if not _preload_set:
        ctx.set_forkserver_preload(warm_modules(world))
        _preload_set = True
    with _server_env():
        multiprocessing.forkserver.ensure_running()
    return ctx


def warm_up(world: bool = True, timeout_s: float = WARM_TIMEOUT_S) -> int:
    """Start the server and wait until it has imported everything (it forks a no-op child
    once it has); its pid. A sweep calls this before its first trial so that no trial's
    wall-time limit counts the server's imports. ``world``: the trials build a world (their
    tree or the sweep has a scene), so the server imports :data:`WORLD_MODULES` too.

    Raises:
        ConfigError: the server did not fork a child within ``timeout_s`` [s] (it died or hung
            importing a module: ``python -c "import MODULE"`` for each of :func:`warm_modules`
            shows which).
    """
    with _lock:
        ctx = _context(world)
        probe = ctx.Process(target=_noop, name="ambidex-warm-probe")
        probe.start()  # returns once the server has forked it: after its imports
    waiter = _ForkedTrial(probe)
    code = waiter.wait(timeout_s)
    if code != 0:
        if code is None:
            waiter.signal_group(signal.SIGKILL)
        raise ConfigError(
            f"the warm trial server did not start a trial within {timeout_s:g} s "
            f"(probe exit {code}); run with --cold, and check that each of {warm_modules(world)} "
            "imports"
        )
    pid = server_pid()
    if pid is None:  # cannot happen: ensure_running sets it
        raise RuntimeError("the warm trial server has no pid after starting a child")
    threads = server_threads(pid)
    if threads is not None and threads > 1:  # an import started a thread: forks copy only one
        print(
            f"ambidex sweep: warning: the warm trial server runs {threads} threads after its "
            "imports (a preloaded module started one); a forked trial may hang on a lock that "
            "thread held: use --cold if trials hang",
            file=sys.stderr,
        )
    return pid


def server_threads(pid: int) -> int | None:
    """Threads of process ``pid`` (the server must fork from one), from /proc (None: unknown)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text(encoding="ascii")
        return int(status.split("Threads:")[1].split()[0])
    except (OSError, IndexError, ValueError):
        return None


def _noop() -> None:
    """The warm-up probe's child: nothing (its being forked shows the server is warm)."""


def run_trial_warm(
    spec: TrialSpec,
    stop: threading.Event | None = None,
    derive: RowDeriver | None = None,
    world: bool = True,
) -> TrialRow:
    """Run one trial in a child forked from the warm server; never raises for what it did.

    The same contract as :func:`executive.sweep_trial.run_trial`: ``stop`` halts it
    (``interrupted``), ``spec.timeout_s`` kills its process group (a ``crashed`` row), and
    the row is built from its exit code and run directory. Its CPU time is the one the child
    measured of itself and its waited-for children (None when it was killed). ``world``: as
    :func:`warm_up`'s, if this trial starts the server (a Ray worker's first trial).
    """
    prepare_dirs(spec)
    env = trial_env()
    start = time.perf_counter()
    with _lock:
        ctx = _context(world)
        receive, send = ctx.Pipe(duplex=False)
        where = (os.path.abspath(spec.run.cwd), os.path.abspath(spec.log_path))  # server's cwd
        process = ctx.Process(  # differs from ours: give the child absolute paths
            target=_trial_main, args=(spec, *where, env, send), name=f"ambidex-trial-{spec.seed}"
        )
        try:
            process.start()
        except (OSError, EOFError) as e:  # the server died: this trial is a row, not a lost sweep
            receive.close()
            return TrialRow(
                spec.seed, "crashed", -1, 0.0, 0.0, time.perf_counter() - start, None,
                f"the warm server could not fork the trial ({type(e).__name__}: {e})",
                spec.run_dir,
            )  # fmt: skip
        finally:
            send.close()
    child = _ForkedTrial(process)
    try:
        killed_why = supervise(child, spec.timeout_s, stop)
        process_wall_s = time.perf_counter() - start
        cpu_s = _reported_cpu(receive)
    finally:
        receive.close()
    code = child.poll()
    if code is None:  # cannot happen: supervise returns once the child has ended
        raise RuntimeError(f"trial of seed {spec.seed} (pid {child.pid}) did not end")
    with _lock:
        process.close()
    return trial_row(spec, code, process_wall_s, killed_why, derive, cpu_s=cpu_s)


def _reported_cpu(receive: multiprocessing.connection.Connection) -> float | None:
    """The CPU time the ended child sent, or None (it was killed before sending)."""
    with contextlib.suppress(EOFError, OSError):
        if receive.poll(0):
            value = receive.recv()
            return float(value) if isinstance(value, int | float) else None
    return None


class _ForkedTrial:
    """A trial forked by the server (its parent, which reaps it and reports the status)."""

    def __init__(self, process: multiprocessing.process.BaseProcess) -> None:
        self._process = process
        pid = process.pid
        if pid is None:  # cannot happen after start()
            raise RuntimeError("a started trial process has no pid")
        self._pid = pid

    @property
    def pid(self) -> int:
        return self._pid

    def poll(self) -> int | None:
        with _lock:
            return self._process.exitcode

    def wait(self, timeout_s: float) -> int | None:
        """The exit code once the trial has ended, waiting up to ``timeout_s`` [s] (None: still
        running). Woken by the status pipe (the server writes the exit status to it), so the
        sweep sees the end at once instead of on the next poll."""
        end = time.monotonic() + timeout_s
        while (code := self.poll()) is None:
            left = end - time.monotonic()
            if left <= 0:
                return None
            try:
                multiprocessing.connection.wait([self._process.sentinel], left)
            except (OSError, ValueError):  # the pipe is closed: poll() reports the end
                time.sleep(min(left, _POLL_S))
        return code

    def signal_group(self, sig: int) -> None:
        """Signal the trial's group while its exit status is not in; before the child has made
        its own session (its first statements), the child alone. (The server reaps the child
        and then writes its status: in that gap of microseconds the pid could in principle be
        reused, as with any pid-based kill.)"""
        if self.poll() is not None:
            return
        try:
            os.killpg(self._pid, sig)
        except ProcessLookupError:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(self._pid, sig)
        except PermissionError:
            pass


def _trial_main(spec: TrialSpec, cwd: str, log_path: str, env: dict[str, str], report: Any) -> None:
    """The forked child: its own session, the sweep's environment and the trial's working
    directory, output into its log (``log_path``), then ``ambidex run`` exactly as the CLI
    runs it; sends its CPU time [s] before exiting."""
    gc.freeze()  # the imported modules' objects: never traversed by this trial's collections
    # multiprocessing re-ran the sweep's main script as __main__ here; a fresh ``python -c``
    # trial has an empty one, and processes the trial spawns (a world's render process) must
    # not re-import the sweep's script either
    sys.modules["__main__"] = types.ModuleType("__main__")
    os.setsid()
    signal.signal(signal.SIGINT, signal.default_int_handler)
    log = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    sys.stdout.flush()
    sys.stderr.flush()
    os.dup2(log, 1)
    os.dup2(log, 2)
    os.close(log)
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    os.close(null)
    os.environ.clear()
    os.environ.update(env)
    os.chdir(cwd)
    from executive.cli import main

    try:
        code = main(spec.cli_args())
        atexit._run_exitfuncs()  # as a fresh process would at exit (multiprocessing os._exit()s)
    finally:
        usage = [resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
        with contextlib.suppress(OSError):
            report.send(sum(u.ru_utime + u.ru_stime for u in usage))
            report.close()
    raise SystemExit(code)
