"""A served simulation's truth for a closed-loop operator in its own process.

System C's closed-loop operator (``drivers/operator/emg_operator_model.py``) watches the true
hand and object as a person's eyes would: in-process it reads ``World.ground_truth`` and the
arm's ``frame_pose``. As its own process (``ambidex operator timeline FILE --publish NAME
--world WORLD``) it reads the same numbers from the world process, read-only:

- the world (``drivers/zenoh/world_server.py``) puts a truth message on
  ``ambidex/<world>/truth`` after every step while someone subscribes, and answers a query on
  the same key with the truth now (``truth_message``): its time, the true ``T_world_object`` of
  every object [m], and ``T_world_frame`` [m] of every frame an arm names by role, computed by
  the world's own ``frame_pose`` at the configuration after the step -- the very call the
  in-process operator makes, so the floats are the same;
- the operator's ``RemoteTruth`` subscribes, asks once for the truth now, and offers what
  ``bind_world`` reads (``name``, ``robot.arms[arm].frames`` / ``frame_pose``,
  ``ground_truth.objects`` / ``object_pose``) from one message at a time, the one ``sync(t)``
  chose; ``TruthSyncedSource`` calls ``sync(t)`` before each poll of the operator model.

Lock-step: the executive waits for the operator's watermark of tick ``t`` before it steps the
world past ``t``, and the world published its truth at ``t`` before the executive's tick ``t``
began; so ``sync(t)`` waits (bounded) for the message whose time reaches ``t`` and the operator
sees exactly the state the in-process operator sees (same ``ticks.jsonl``: tested). This needs
a world that started with this run (world time = run time; a world stepped by an earlier run is
ahead, and the operator then sees its latest state). Real time: ``sync`` takes the latest
message (the world publishes one per executive step). When no message reaches ``t`` within
``timeout_s`` the world stopped stepping -- its run ended -- and ``sync`` raises
``WorldStoppedError``, which ends an operator process normally; ``stop`` ends the wait at once
(the operator process calls it when the run that listened to it withdraws its token).

The access-control list lets an operator identity read this key and nothing else of a world
(``drivers/zenoh/security.py``).
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any, Protocol

import numpy as np
import zenoh

from ambidex.errors import DriverError
from ambidex.events import EventSink, EventSource
from drivers.zenoh import keys
from drivers.zenoh.wire import decode_message

TRUTH_TIMEOUT_S = 10.0
"""How long ``sync`` waits for the world's truth to reach the operator's time [s] before it
counts the world as stopped (a lock-step world advances only while its run ticks)."""

START_TIMEOUT_S = 60.0
"""How long the first truth query is retried [s]: an operator started with its world connects
while the world still builds its scene and warms its controllers (seconds on a loaded machine)."""

RETRY_S = 0.2
"""Interval of the first truth query's retries [s] (until the world serves it)."""


class WorldStoppedError(DriverError):
    """The world's truth did not reach the operator's time: the world stopped stepping."""


class _TruthWorld(Protocol):
    """What ``truth_message`` reads of a served world (``drivers.mujoco.world.MujocoWorld``)."""

    def now_s(self) -> float: ...
    def frame_pose(self, frame: str) -> np.ndarray: ...
    @property
    def ground_truth(self) -> Any: ...
    @property
    def robot(self) -> Any: ...


def truth_message(world: _TruthWorld, realtime: bool) -> dict[str, Any]:
    """The truth now: ``now_s`` [s], ``objects`` {name: ``T_world_object``}, ``arms`` {arm:
    {role: frame}}, ``frames`` {frame: ``T_world_frame``} [m] (every frame an arm names),
    ``realtime``."""
    truth = world.ground_truth
    roles = {name: dict(arm.frames) for name, arm in world.robot.arms.items()}
    frames = sorted({frame for by_role in roles.values() for frame in by_role.values()})
    return {
        "ok": True,
        "realtime": realtime,
        "now_s": world.now_s(),
        "objects": {n: truth.object_pose(n) for n in truth.objects},
        "arms": roles,
        "frames": {f: world.frame_pose(f) for f in frames},
    }


class _Truth:
    """One decoded truth message (read-only arrays)."""

    def __init__(self, message: Mapping[str, Any]) -> None:
        self.now_s = float(message["now_s"])
        self.realtime = bool(message.get("realtime", False))
        self.objects = {n: _ro(T) for n, T in message["objects"].items()}
        self.arms = {a: dict(r) for a, r in message["arms"].items()}
        self.frames = {f: _ro(T) for f, T in message["frames"].items()}


def _ro(values: Any) -> np.ndarray:
    arr = np.array(values, dtype=float)
    arr.setflags(write=False)
    return arr


class TruthGroundTruth:
    """``drivers.interfaces.GroundTruth`` of the message ``sync`` chose."""

    def __init__(self, truth: RemoteTruth) -> None:
        self._truth = truth

    @property
    def objects(self) -> tuple[str, ...]:
        """Names of the world's objects."""
        return tuple(self._truth.current().objects)

    def object_pose(self, name: str) -> np.ndarray:
        """True ``T_world_object`` [m] (read-only).

        Raises:
            DriverError: no such object.
        """
        objects = self._truth.current().objects
        if name not in objects:
            raise DriverError(
                f"world {self._truth.name}: no object {name!r}; objects are {list(objects)}"
            )
        return objects[name]


class TruthArm:
    """An arm's frames as the truth shows them (what the operator model reads of an ``Arm``)."""

    def __init__(self, truth: RemoteTruth, name: str, frames: Mapping[str, str]) -> None:
        self._truth = truth
        self.name = name
        self._frames = MappingProxyType(dict(frames))

    @property
    def frames(self) -> Mapping[str, str]:
        """Frame name by role (``gripper``, ``camera``...)."""
        return self._frames

    def frame_pose(self, frame: str) -> np.ndarray:
        """True ``T_world_frame`` [m] at the chosen step (read-only).

        Raises:
            DriverError: a frame the world does not report.
        """
        frames = self._truth.current().frames
        if frame not in frames:
            raise DriverError(
                f"world {self._truth.name}: no frame {frame!r} in its truth; frames are "
                f"{sorted(frames)}"
            )
        return frames[frame]


class TruthRobot:
    """The arms of a world as its truth shows them."""

    def __init__(self, arms: Mapping[str, TruthArm]) -> None:
        self._arms = MappingProxyType(dict(arms))

    @property
    def arms(self) -> Mapping[str, TruthArm]:
        """Arms by name."""
        return self._arms


class RemoteTruth:
    """The truth of world ``name`` received over zenoh, for a closed-loop operator.

    Args:
        session: an open zenoh session (the caller closes it after this).
        name: the world's name.
        period_s: the operator's poll period [s]; lock-step ``sync(t)`` accepts a message
            whose time is within half of it of ``t`` (world and operator count time apart).
        timeout_s: how long each lock-step ``sync`` waits [s].
        start_timeout_s: how long the first query is retried [s].

    Raises:
        DriverError: the world did not answer the first query within ``start_timeout_s`` (not
            served, or the access-control list refuses this identity).
    """

    def __init__(
        self,
        session: zenoh.Session,
        name: str,
        period_s: float,
        timeout_s: float = TRUTH_TIMEOUT_S,
        start_timeout_s: float = START_TIMEOUT_S,
    ) -> None:
        self.name = name
        self.key = keys.world_truth(name)
        self.tolerance_s = 0.5 * period_s
        self.timeout_s = timeout_s
        self._latest: _Truth | None = None
        self._stopped: str | None = None  # why sync should wait no more (``stop``)
        self._arrived = threading.Condition()
        self.received = 0
        """Truth messages received (puts and the first reply)."""
        subscriber = session.declare_subscriber(self.key, self._on_sample)
        self._subscriber: zenoh.Subscriber[None] | None = subscriber
        try:
            first = self._query(session, start_timeout_s)
        except BaseException:
            subscriber.undeclare()
            raise
        self._take(first)
        self._current = first  # what bind_world checks (names of objects, arms, frames)
        self.robot = TruthRobot({a: TruthArm(self, a, roles) for a, roles in first.arms.items()})
        self.ground_truth = TruthGroundTruth(self)

    def _query(self, session: zenoh.Session, timeout_s: float) -> _Truth:
        """The truth now, asked again every ``RETRY_S`` until ``timeout_s`` [s]: an operator
        started with its world connects while the world still builds its scene, and a query
        nobody serves yet ends at once with no reply."""
        deadline = time.monotonic() + timeout_s
        retry = threading.Event()
        while (remaining := deadline - time.monotonic()) > 0:
            for reply in session.get(self.key, timeout=remaining):
                if reply.ok is None:
                    raise DriverError(f"world {self.name}: {self.key} answered with an error")
                message = decode_message(reply.ok.payload.to_bytes(), self.key)
                if not message.get("ok"):
                    raise DriverError(
                        f"world {self.name} refused {self.key}: {message.get('error')}"
                    )
                return _Truth(message)
            retry.wait(min(RETRY_S, max(0.0, deadline - time.monotonic())))
        raise DriverError(
            f"world {self.name!r} did not answer {self.key} within {timeout_s:g} s: is "
            f"`ambidex serve ... --name {self.name}` running, and does its access control let "
            "this identity read the truth (ambidex certs of this version)?"
        )

    def _on_sample(self, sample: zenoh.Sample) -> None:
        """A truth put (a zenoh thread: decoded and stored)."""
        self._take(_Truth(decode_message(sample.payload.to_bytes(), self.key)))

    def _take(self, truth: _Truth) -> None:
        with self._arrived:
            self.received += 1
            if self._latest is None or truth.now_s >= self._latest.now_s:
                self._latest = truth
            self._arrived.notify_all()

    def sync(self, t_s: float) -> None:
        """Choose the message the next reads see: lock-step, the first whose time reaches
        ``t_s`` [s] (waiting for it); real time, the latest.

        Raises:
            WorldStoppedError: lock-step, no message reached ``t_s`` within ``timeout_s``.
        """
        with self._arrived:
            latest = self._latest  # set in __init__ (the first query's reply), never cleared
            lockstep = latest is not None and not latest.realtime
            if lockstep and not self._arrived.wait_for(
                lambda: self._reached(t_s) or self._stopped is not None, self.timeout_s
            ):
                raise WorldStoppedError(
                    f"world {self.name}'s truth stayed at t = {self._latest_s():g} s for "
                    f"{self.timeout_s:g} s while the operator is at t = {t_s:g} s: the world "
                    "stopped stepping (its run ended)"
                )
            if lockstep and not self._reached(t_s):
                raise WorldStoppedError(
                    f"world {self.name}'s truth is at t = {self._latest_s():g} s and the "
                    f"operator at t = {t_s:g} s, but {self._stopped}"
                )
            self._current = self._latest or self._current

    def stop(self, reason: str) -> None:
        """Wait no more for the world (``reason``: e.g. the run listening to the operator
        ended, so the world will not step again); a waiting ``sync`` raises
        ``WorldStoppedError`` at once. Callable from any thread."""
        with self._arrived:
            self._stopped = reason
            self._arrived.notify_all()

    def _latest_s(self) -> float:
        return self._latest.now_s if self._latest is not None else float("nan")

    def _reached(self, t_s: float) -> bool:
        latest = self._latest
        return latest is not None and latest.now_s >= t_s - self.tolerance_s

    def current(self) -> _Truth:
        """The message ``sync`` chose (before the first ``sync``: the first query's reply)."""
        return self._current

    def close(self) -> None:
        """Stop receiving (idempotent)."""
        subscriber, self._subscriber = self._subscriber, None
        if subscriber is not None:
            with contextlib.suppress(zenoh.ZError):  # a closed session undeclared it already
                subscriber.undeclare()


class TruthSyncedSource:
    """An event source polled after the world's truth reached the poll's time.

    Args:
        truth: the world's truth the source watches (bound to it already).
        source: the source (a closed-loop operator).
    """

    def __init__(self, truth: RemoteTruth, source: EventSource) -> None:
        self.truth = truth
        self.source = source

    def poll(self, now_s: float, sink: EventSink) -> None:
        """Sync the truth to ``now_s`` [s], then poll the source."""
        self.truth.sync(now_s)
        self.source.poll(now_s, sink)

    def close(self) -> None:
        """Close the source (if it can be) and stop receiving the truth."""
        close = getattr(self.source, "close", None)
        if callable(close):
            close()
        self.truth.close()
