"""The processes zenoh tests start: free loopback ports, ``ambidex`` subprocesses with their output
collected, served worlds (plain or secured), operators, and when a killed process ended.

Every process started here is stopped by its context manager or by ``stop`` in the test's
``finally`` (SIGCONT, SIGTERM, then SIGKILL), so a failing test leaves none behind; every wait
has a timeout; every endpoint is on 127.0.0.1::

    with secured_world(tmp_path / "certs", "torso_dual_arm", "a", seed=1) as world:
        with operator_process("timeline", TIMELINE, "--publish", "demo",
                              "--connect", world.endpoint, "--security", str(world.certs)) as op:
            ...
"""

from __future__ import annotations

import contextlib
import os
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from drivers.zenoh.certificates import make_certificates

REPO = Path(__file__).resolve().parents[2]
START_TIMEOUT_S = 90.0
"""Bound on a process's start [s] (a world builds MuJoCo, its cameras and controller kinds; an
operator imports its decoders): 10-30 s on a loaded 2-core machine."""
STOP_TIMEOUT_S = 10.0
"""Bound on each stage of a stop (SIGTERM, then SIGKILL) [s]."""


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def free_endpoint() -> str:
    """A zenoh TCP endpoint on 127.0.0.1 whose port was free a moment ago."""
    return f"tcp/127.0.0.1:{free_port()}"


def subprocess_env(pythonpath: bool = False) -> dict[str, str]:
    """This process's environment for a child: software rendering, no ``RUST_LOG`` (zenoh's
    own logs would drown the lines the tests wait for); the checkout first on ``PYTHONPATH``
    when the child runs a script by path."""
    env = dict(os.environ)
    env.pop("RUST_LOG", None)
    env.setdefault("MUJOCO_GL", "osmesa")
    env.setdefault("PYOPENGL_PLATFORM", "osmesa")
    if pythonpath:
        env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def stop(proc: subprocess.Popen[str]) -> None:
    """Stop a process: SIGCONT (a SIGSTOPped one would hold SIGTERM), SIGTERM, then SIGKILL
    after ``STOP_TIMEOUT_S``; idempotent."""
    if proc.poll() is not None:
        return
    proc.send_signal(signal.SIGCONT)
    proc.terminate()
    try:
        proc.wait(timeout=STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=STOP_TIMEOUT_S)


class Background:
    """An ``ambidex`` subprocess whose output lines are collected, waitable on a line prefix.

    Args:
        args: the ``ambidex`` command line after ``ambidex`` (``"serve", "dual_panda", ...``).
    """

    def __init__(self, *args: str) -> None:
        self.lines: list[str] = []
        """Output lines so far (stdout and stderr), without their newline."""
        self._changed = threading.Condition()
        self._ended = False  # its output closed: it ended, or is ending (the kernel frees it)
        self.popen = subprocess.Popen(
            [sys.executable, "-m", "executive.cli", *args],
            cwd=REPO,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=subprocess_env(),
        )
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.popen.stdout is not None
        for line in self.popen.stdout:
            with self._changed:
                self.lines.append(line.rstrip("\n"))
                self._changed.notify_all()
        with self._changed:
            self._ended = True
            self._changed.notify_all()

    @property
    def output_ended(self) -> bool:
        """Whether its output closed (it ended, or the kernel is ending it)."""
        with self._changed:
            return self._ended

    def saw_line(self, prefix: str, timeout_s: float) -> bool:
        """Wait until a line starts with ``prefix`` (True) or the process ended or ``timeout_s``
        [s] passed without one (False)."""

        def seen() -> bool:
            return any(line.startswith(prefix) for line in self.lines)

        with self._changed:
            self._changed.wait_for(lambda: seen() or self._ended, timeout=timeout_s)
            return seen()

    def wait_for_line(self, prefix: str, timeout_s: float) -> None:
        """Wait until a line starts with ``prefix``; fail with the output if none comes."""
        if not self.saw_line(prefix, timeout_s):
            pytest.fail(f"no line '{prefix}...' within {timeout_s:g} s: {self.lines[-30:]}")

    def wait(self, timeout_s: float) -> int:
        """The exit code once the process ends by itself within ``timeout_s`` [s]."""
        code = self.popen.wait(timeout=timeout_s)
        self._reader.join(timeout=STOP_TIMEOUT_S)
        return code

    def stop(self) -> None:
        """``stop`` the process and let the reader finish; idempotent."""
        stop(self.popen)
        self._reader.join(timeout=STOP_TIMEOUT_S)


@dataclass
class Served:
    """A world process (``ambidex serve``) that serves.

    Attributes:
        name: the world's name.
        endpoint: where it listens (``tcp/127.0.0.1:PORT``).
        background: the process and its output.
        certs: the ``ambidex certs`` directory it runs with (``--security``), or None.
    """

    name: str
    endpoint: str
    background: Background
    certs: Path | None = None

    @property
    def process(self) -> subprocess.Popen[str]:
        """The world's process."""
        return self.background.popen

    @property
    def lines(self) -> list[str]:
        """Its output lines so far."""
        return self.background.lines


def serve(scene: str, seed: int, name: str, *extra: str) -> Served:
    """Start ``ambidex serve SCENE --seed SEED --name NAME`` (``extra`` arguments appended) on a
    free loopback port and wait (bounded) for its ``serving`` line; the caller ``stop``s it.

    Raises:
        RuntimeError: it did not serve within ``START_TIMEOUT_S``, or ended (a port taken
            meanwhile) on three ports in turn.
    """
    lines: list[str] = []
    for _ in range(3):  # a port taken between free_port() and the bind: try another
        endpoint = free_endpoint()
        world = Background(
            "serve", scene, "--seed", str(seed), "--name", name, "--listen", endpoint, *extra
        )
        if world.saw_line("serving world", START_TIMEOUT_S) and not world.output_ended:
            return Served(name, endpoint, world)
        ended = world.output_ended
        world.stop()
        lines = world.lines
        if not ended:
            break  # it hung: no port was taken, another try would hang as long
    raise RuntimeError(f"ambidex serve {scene} did not start: {lines[-30:]}")


@contextlib.contextmanager
def secured_world(certs: Path, scene: str, name: str, seed: int) -> Iterator[Served]:
    """``ambidex certs CERTS --operator demo`` and ``ambidex serve SCENE --name NAME --security
    CERTS`` on a free loopback port, once it serves; stopped on exit, also on failure."""
    make_certificates(certs, operators=["demo"])
    endpoint = free_endpoint()  # tls/ with --security
    world = Background(
        "serve", scene, "--seed", str(seed), "--name", name, "--listen", endpoint,
        "--security", str(certs),
    )  # fmt: skip
    try:
        world.wait_for_line(f"serving world {name}", START_TIMEOUT_S)
        yield Served(name, endpoint, world, certs)
    finally:
        world.stop()


@contextlib.contextmanager
def operator_process(*args: str) -> Iterator[Background]:
    """``ambidex operator ARGS`` once it says it is ready; stopped on exit, also on failure."""
    operator = Background("operator", *args)
    try:
        operator.wait_for_line("operator 'demo': ready", START_TIMEOUT_S)
        yield operator
    finally:
        operator.stop()


class ExitWatch:
    """When the kernel ended a process, and the CPU its death took (Linux pidfd).

    A thread blocks on the process's pidfd from ``signal`` on and stamps ``exited_s`` when it
    turns readable: the process has ended (its memory freed, then its sockets closed), before
    it is reaped. ``reap`` waits for it with ``wait4`` and reads its whole CPU time, so the
    process must not be polled or waited through ``Popen`` meanwhile (that would reap it).

    Args:
        proc: a running child process.
    """

    def __init__(self, proc: subprocess.Popen[str]) -> None:
        self.proc = proc
        self.pidfd = os.pidfd_open(proc.pid)
        self.exited_s: float | None = None
        """``time.monotonic()`` at which the process had ended [s] (None: not seen)."""
        self.cpu_before_s = 0.0
        self.cpu_total_s: float | None = None
        self.killed = False
        """Whether ``signal`` sent SIGKILL (``exited_s`` and ``exit_cpu_ms`` then mean its end)."""
        self._armed = threading.Event()
        self._thread = threading.Thread(target=self._wait, daemon=True)
        self._thread.start()

    def _wait(self) -> None:
        if not self._armed.wait(START_TIMEOUT_S * 10):
            return
        readable, _, _ = select.select([self.pidfd], [], [], START_TIMEOUT_S)
        if readable:
            self.exited_s = time.monotonic()

    def signal(self, sig: signal.Signals) -> float:
        """Send ``sig`` (SIGKILL: stamp the end from now on); ``time.monotonic()`` just before
        [s]."""
        if sig is signal.SIGKILL:
            self.cpu_before_s = process_cpu_s(self.proc.pid)
            self.killed = True
            self._armed.set()
        sent_s = time.monotonic()
        signal.pidfd_send_signal(self.pidfd, sig)
        return sent_s

    def kill(self) -> None:
        """SIGCONT and SIGKILL (nothing if it has ended)."""
        for sig in (signal.SIGCONT, signal.SIGKILL):
            try:
                signal.pidfd_send_signal(self.pidfd, sig)
            except ProcessLookupError:  # ended already (a zombie until ``reap``)
                return

    def reap(self) -> None:
        """Kill the process if it still runs, reap it and read its whole CPU time; idempotent."""
        if self.proc.returncode is not None:
            return
        self.kill()
        self._armed.set()
        _, status, usage = os.wait4(self.proc.pid, 0)
        self.proc.returncode = os.waitstatus_to_exitcode(status)
        self.cpu_total_s = usage.ru_utime + usage.ru_stime
        self._thread.join(timeout=STOP_TIMEOUT_S)
        os.close(self.pidfd)

    def exit_cpu_ms(self) -> float | None:
        """CPU the process used from the SIGKILL to its end [ms] (after ``reap``)."""
        if self.cpu_total_s is None or not self.killed:
            return None
        return (self.cpu_total_s - self.cpu_before_s) * 1000.0


def process_cpu_s(pid: int) -> float:
    """CPU time of every thread of ``pid`` so far [s] (``/proc/PID/task/*/schedstat``, ns)."""
    total_ns = 0
    for task in os.listdir(f"/proc/{pid}/task"):
        path = Path(f"/proc/{pid}/task/{task}/schedstat")
        with contextlib.suppress(FileNotFoundError):  # a thread that ended meanwhile
            total_ns += int(path.read_text(encoding="ascii").split()[0])
    return total_ns * 1e-9
