"""``ambidex operator timeline|skeleton|emg|keyboard ... --publish NAME``: an operator process.

The operator's sources run in their own process (the tracker's machine) and publish typed
events and commands over zenoh (``drivers/zenoh/operator_link.py``); ``ambidex run ...
--events zenoh:NAME`` receives them. The sources are the ones a run builds from a timeline file:

- ``timeline FILE``: every section of a timeline file (``events:`` entries at times;
  ``skeleton:``, ``emg:``, ``keyboard:``). A ``when:`` entry waits on the executive's
  blackboard, which an operator process does not have, so it is refused.
- ``skeleton FILE``: a skeleton recording (``.jsonl``, ``.bvh``, a motion clip) decoded into
  gestures and ``box_pose``, or a YAML file holding a ``skeleton:`` section's content.
- ``emg FILE``: an EMG recording (``.csv``, ``.h5``) decoded into ``adjust`` / ``grasp``, or a
  YAML file holding an ``emg:`` section's content.
- ``keyboard``: event lines typed on stdin (``start``, ``+``, ``grasp``...).

A closed-loop operator (a timeline's ``emg_operator:`` section, system C) watches the world:
``--world NAME`` names the served world whose truth it reads (``ambidex/<NAME>/truth``, read-only,
the one key of a world an operator identity may read; ``drivers/zenoh/truth_link.py``). Each poll
at ``t`` waits for the world's truth at ``t``, so in lock-step the operator sees what the
in-process one sees and the run records the same ticks; when the world stops stepping (its run
ended) the operator ends normally. ``emg FILE`` also takes such a timeline file.

The process polls its sources at ``t = k / --rate`` s of its own clock and after each poll
sends a watermark (everything up to ``t`` was sent); a normal end sends an end mark. The clock
starts at 0 when publishing starts: with ``--wait-executive`` when a run that listens to this
operator ticks for the first time (its token ``ambidex/executive/<exec>/listens/<NAME>``), so
operator time is the run's time. Polls are paced on the wall clock, or with ``--unpaced`` run
as fast as they compute (scripted timelines and recordings into a lock-step run, which waits for
the watermarks and delivers each item at the tick of its time either way; use the run's
``--rate`` so the ticks match). It stops after ``--duration`` s, after the last scripted entry
of a timeline that has nothing else (plus ``LINGER_S``), at the end of stdin for ``keyboard``,
or on Ctrl-C (no end mark: the run sees the operator lost). ``--unpaced`` needs an end
(``--duration`` for a skeleton or EMG source, which plays its last frame on for ever); a run
longer than the operator's stream no longer matches the in-process run after its end.

Topology: connect to the world's endpoint (``--connect``; with ``--security`` the world is the
router and an operator is a client), or, without a world, listen (``--listen``) for the
executive. With ``--security`` the identity is ``operator-<NAME>`` (``ambidex certs DIR
--operator NAME``) unless ``--identity`` names another; the world's access control lets it
publish only as ``NAME``.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from ambidex.errors import AmbidexError, ConfigError
from ambidex.events import EventSource

if TYPE_CHECKING:
    from drivers.operator.line_reader import LineReader
    from drivers.zenoh.operator_link import OperatorPublisher
    from drivers.zenoh.truth_link import RemoteTruth

DEFAULT_RATE_HZ = 100.0
"""How often the sources are polled [Hz] (the run's default tick rate)."""

LINGER_S = 0.5
"""Time kept open after the last scripted entry [s], so subscribers receive it before the
token goes."""

SUBSCRIBED_TIMEOUT_S = 10.0
"""How long, after a run's token appeared, publishing waits for its subscription [s] (declared
before the token, so it is normally there already)."""

YAML_SUFFIXES = (".yaml", ".yml")


def add_publish_parsers(trackers: Any) -> None:
    """Add ``timeline``, ``skeleton``, ``emg`` and ``keyboard`` to ``ambidex operator``."""
    helps = {
        "timeline": "publish every section of a timeline file",
        "skeleton": "publish gestures and box_pose decoded from a skeleton recording",
        "emg": "publish adjust / grasp decoded from an EMG recording",
        "keyboard": "publish event lines typed on stdin",
    }
    for kind, text in helps.items():
        p = trackers.add_parser(kind, help=f"{text} (--publish NAME)")
        if kind != "keyboard":
            p.add_argument("file", type=Path, help="the file to play")
        add_publish_arguments(p, required=True)


def add_publish_arguments(p: argparse.ArgumentParser, required: bool) -> None:
    """The publishing options (``--publish NAME`` and how to reach and pace the run)."""
    p.add_argument("--publish", required=required, metavar="NAME", help="operator name")
    p.add_argument("--connect", action="append", default=[], metavar="ENDPOINT")
    p.add_argument("--listen", action="append", default=[], metavar="ENDPOINT")
    p.add_argument("--security", type=Path, metavar="DIR", help="certificates (ambidex certs)")
    p.add_argument(
        "--identity", help="certificate identity (default operator-NAME of --publish NAME)"
    )
    p.add_argument(
        "--world",
        metavar="NAME",
        help="the served world a closed-loop operator (emg_operator:) watches (its truth)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of synthetic noise")
    p.add_argument("--rate", type=float, default=DEFAULT_RATE_HZ, metavar="HZ")
    p.add_argument("--duration", type=float, metavar="SECONDS", help="stop after [s]")
    p.add_argument(
        "--wait-executive",
        type=float,
        metavar="SECONDS",
        help="start the clock when a run listening to NAME ticks first (wait at most [s])",
    )
    p.add_argument(
        "--unpaced",
        action="store_true",
        help="do not pace polls on the wall clock (a lock-step run waits for them)",
    )


def is_publish_command(args: argparse.Namespace) -> bool:
    """Whether parsed ``operator`` arguments are one of this module's commands."""
    return getattr(args, "tracker", None) in ("timeline", "skeleton", "emg", "keyboard")


def build_sources(args: argparse.Namespace) -> tuple[list[EventSource], float | None]:
    """The sources to publish and, when they are all scripted, the time of the last entry [s].

    Raises:
        ConfigError: the file cannot be read, or a timeline entry waits on a condition.
    """
    from drivers.operator.keyboard import KeyboardEventSource
    from drivers.sources import build_source
    from executive.diagnostics import Problems
    from executive.timeline import ScriptedTimeline, load_timeline

    if args.tracker == "keyboard":
        return [KeyboardEventSource()], None
    path: Path = args.file
    if not path.is_file():
        raise ConfigError(f"operator {args.tracker}: {path} is not a file")
    if args.tracker == "timeline" or (args.tracker == "emg" and _is_closed_loop(path)):
        problems = Problems()
        sources = load_timeline(path, args.seed, problems)
        problems.raise_if_any()
    else:
        data: Any = {"file": path.name}
        if path.suffix.lower() in YAML_SUFFIXES:
            try:
                data = yaml.safe_load(path.read_text(encoding="utf-8"))
            except (OSError, yaml.YAMLError) as e:
                raise ConfigError(f"operator {args.tracker}: cannot read {path}: {e}") from e
        sources = [build_source(args.tracker, data, path, args.seed)]
    last_s: float | None = 0.0
    for source in sources:
        if not isinstance(source, ScriptedTimeline):
            last_s = None
            continue
        for entry in source.entries:
            if entry.when is not None:
                raise ConfigError(
                    f"operator timeline: {path}: an entry waits on blackboard key "
                    f"'{entry.when.key}', which only the executive has; give it a time ('at:') "
                    "or keep it in the executive's own --events file"
                )
            if last_s is not None and entry.at is not None:
                last_s = max(last_s, entry.at)
    return sources, last_s


def _is_closed_loop(path: Path) -> bool:
    """Whether ``path`` is a YAML timeline with an ``emg_operator:`` section."""
    if path.suffix.lower() not in YAML_SUFFIXES:
        return False
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as e:
        raise ConfigError(f"operator emg: cannot read {path}: {e}") from e
    return isinstance(data, dict) and "emg_operator" in data


def watch_worlds(
    sources: Sequence[EventSource], session: Any, args: argparse.Namespace
) -> list[EventSource]:
    """``sources`` with each world observer (a closed-loop operator) bound to the truth of
    ``--world NAME`` and polled once that truth reached the poll's time.

    Raises:
        ConfigError: an observer without ``--world``, or the world's truth cannot be read.
    """
    from drivers.interfaces import WorldObserver
    from drivers.zenoh.truth_link import RemoteTruth, TruthSyncedSource

    if not any(isinstance(s, WorldObserver) for s in sources):
        return list(sources)
    if args.world is None:
        raise ConfigError(
            f"operator {args.tracker}: its emg_operator: section watches the world; give "
            "--world NAME (the world served by `ambidex serve ... --name NAME`)"
        )
    try:
        truth = RemoteTruth(session, args.world, 1.0 / args.rate)
    except AmbidexError as e:
        raise ConfigError(f"operator {args.tracker} --world {args.world}: {e}") from e
    bound: list[EventSource] = []
    for source in sources:
        if isinstance(source, WorldObserver):
            source.bind_world(truth)  # type: ignore[arg-type]
            bound.append(TruthSyncedSource(truth, source))
        else:
            bound.append(source)
    return bound


SourceBuilder = Callable[[argparse.Namespace], tuple[list[EventSource], float | None]]
"""Builds the sources to publish and, when they are all scripted, the last entry's time [s]."""


def run_publish(args: argparse.Namespace, build: SourceBuilder | None = None) -> int:
    """Publish until done (see the module docstring); exit code 0, or 1 when interrupted.

    Args:
        build: the sources (default ``build_sources``: the file of ``timeline``, ``skeleton``,
            ``emg``, or stdin for ``keyboard``); built once the session is open.
    """
    from drivers.zenoh import keys
    from drivers.zenoh.operator_link import OperatorPublisher
    from drivers.zenoh.truth_link import TruthSyncedSource, WorldStoppedError

    if not (1.0 <= args.rate <= 10_000.0):
        raise ConfigError(f"--rate: {args.rate:g} Hz is outside 1 .. 10000 Hz")
    if args.duration is not None and not (0 < args.duration <= 1e6):
        raise ConfigError(f"--duration: expected a time in (0, 1e6] s, got {args.duration:g}")
    keys.check_name(args.publish, "--publish")
    if not args.connect and not args.listen:
        raise ConfigError(
            "operator: give --connect ENDPOINT (the world's, e.g. tcp/127.0.0.1:7447) or "
            "--listen ENDPOINT (for an executive to connect to)"
        )
    sources: list[EventSource] = []
    try:
        with (
            _operator_session(args) as session,  # first: the decoders take seconds to import
            OperatorPublisher(session, args.publish) as publisher,
        ):
            where = ", ".join(args.connect or args.listen)
            print(f"operator '{args.publish}': session open ({where})", flush=True)
            sources, last_s = (build or build_sources)(args)
            sources = watch_worlds(sources, session, args)
            synced = any(isinstance(s, TruthSyncedSource) for s in sources)
            end_s = args.duration
            if end_s is None and last_s is not None:
                end_s = last_s + LINGER_S
            if args.unpaced and end_s is None and not synced:  # a watched world bounds it
                raise ConfigError(
                    f"operator {args.tracker} --unpaced: its sources have no end, so it would "
                    "publish without bound as fast as it can; give --duration SECONDS (at "
                    "least the run's length)"
                )
            print(
                f"operator '{args.publish}': ready, {len(sources)} source(s)"
                + (
                    f"; waiting for a run listening to '{args.publish}'"
                    if args.wait_executive is not None
                    else ""
                ),
                flush=True,
            )
            if args.wait_executive is not None and not _wait_for_executive(
                session, args.publish, args.wait_executive
            ):
                raise ConfigError(
                    f"--wait-executive: no run listening to operator '{args.publish}' "
                    f"({keys.executive_listens_any(args.publish)}) appeared within "
                    f"{args.wait_executive:g} s"
                )
            if args.wait_executive is not None and not publisher.wait_subscribed(
                SUBSCRIBED_TIMEOUT_S
            ):
                print(
                    f"operator '{args.publish}': warning: a run listens, but its subscription "
                    f"did not reach this process within {SUBSCRIBED_TIMEOUT_S:g} s",
                    file=sys.stderr,
                )
            print(
                f"operator '{args.publish}' publishing on {publisher.key}"
                + (f" for {end_s:g} s" if end_s is not None else ""),
                flush=True,
            )
            truths = [s.truth for s in sources if isinstance(s, TruthSyncedSource)]
            try:
                with _stop_when_the_run_ends(session, args, truths):
                    _publish_loop(
                        sources, publisher, 1.0 / args.rate, end_s, paced=not args.unpaced
                    )
            except WorldStoppedError as e:  # the watched world's run ended: a normal end
                print(f"operator '{args.publish}': {e}; done", flush=True)
            print(
                f"operator '{args.publish}': {publisher.items} event(s) and command(s) sent, "
                f"{publisher.sent} message(s) with watermarks",
                flush=True,
            )
    except KeyboardInterrupt:
        print("ambidex: interrupted", file=sys.stderr)
        return 1
    except ConfigError:
        raise
    except AmbidexError as e:
        raise ConfigError(f"operator {args.tracker}: {e}") from e
    finally:
        for source in sources:
            close = getattr(source, "close", None)
            if callable(close):
                close()
    return 0


def _publish_loop(
    sources: Sequence[EventSource],
    publisher: OperatorPublisher,
    period_s: float,
    end_s: float | None,
    paced: bool = True,
) -> None:
    """Poll every source at ``t = k * period_s`` (0 at the start) until ``end_s`` [s], each
    poll followed by a watermark; paced on the monotonic clock unless ``paced`` is False."""
    start = time.monotonic()
    k = 0
    streams = _line_readers(sources)
    stop = threading.Event()
    while True:
        t = k * period_s  # the runner's formula, so operator and tick times are equal floats
        delay = start + t - time.monotonic()
        if paced and delay > 0:
            stop.wait(delay)  # pacing on the wall clock: the sender's clock is its own
        typed_all = bool(streams) and all(reader.at_eof for reader in streams)
        publisher.at(t)
        for source in sources:
            source.poll(t, publisher)
        publisher.watermark(t)
        if typed_all or (end_s is not None and t >= end_s):
            return
        k += 1


@contextlib.contextmanager
def _stop_when_the_run_ends(
    session: Any, args: argparse.Namespace, truths: Sequence[RemoteTruth]
) -> Iterator[None]:
    """With ``--wait-executive`` and a watched world: when the run that listens to this
    operator withdraws its token (the run ended), the world steps no more, so stop waiting for
    its truth (the operator then ends at once instead of after the truth timeout)."""
    if args.wait_executive is None or not truths:
        yield
        return
    import zenoh

    from drivers.zenoh import keys

    def on_token(sample: Any) -> None:
        if sample.kind == zenoh.SampleKind.DELETE:
            for truth in truths:
                truth.stop(f"the run listening to operator '{args.publish}' ended")

    subscriber = session.liveliness().declare_subscriber(
        keys.executive_listens_any(args.publish), on_token
    )
    try:
        yield
    finally:
        subscriber.undeclare()


def _line_readers(sources: Sequence[EventSource]) -> list[LineReader]:
    """The line readers of the sources fed from a stream (stdin, a tracker's pipe): publishing
    ends when they have all reached the end of their streams."""
    from drivers.operator.line_reader import LineReader

    readers = []
    for source in sources:
        for fed in (source, getattr(source, "skeleton", None)):
            reader = getattr(fed, "reader", None)
            if isinstance(reader, LineReader):
                readers.append(reader)
    return readers


def _wait_for_executive(session: Any, operator: str, timeout_s: float) -> bool:
    """Block until a run listening to ``operator`` declared its token; True if in time."""
    from drivers.zenoh import keys

    seen = threading.Event()

    def on_sample(sample: Any) -> None:
        seen.set()

    subscriber = session.liveliness().declare_subscriber(
        keys.executive_listens_any(operator), on_sample, history=True
    )
    try:
        return seen.wait(timeout_s)
    finally:
        subscriber.undeclare()


def remote_operator_source(args: argparse.Namespace) -> EventSource:
    """The source of ``ambidex run ... --events zenoh:NAME`` (``--connect``, ``--security``).

    Raises:
        ConfigError: a bad operator name, or the session could not be opened.
    """
    from drivers.zenoh import keys
    from drivers.zenoh.link import DEFAULT_ENDPOINT
    from drivers.zenoh.operator_link import connect_operator

    name = str(args.events).removeprefix("zenoh:")
    keys.check_name(name, "--events zenoh:NAME: operator name")
    connect = list(getattr(args, "connect", None) or [DEFAULT_ENDPOINT])
    try:
        return connect_operator(
            name,
            1.0 / args.rate,
            connect,
            getattr(args, "security", None),
            lockstep=not getattr(args, "realtime", False),
        )
    except AmbidexError as e:
        raise ConfigError(f"--events zenoh:{name}: {e}") from e


def _operator_session(args: argparse.Namespace) -> contextlib.AbstractContextManager[Any]:
    """A client of the world (``--connect``: the world routes for its clients, see
    ``open_client``), or a peer listening for the executive when there is no world."""
    from drivers.zenoh.certificates import operator_identity
    from drivers.zenoh.link import open_link
    from drivers.zenoh.operator_link import open_client

    identity = args.identity
    if identity is None and args.security is not None:
        identity = operator_identity(args.publish)
    if args.connect:
        if args.listen:
            raise ConfigError("operator: give --connect (to the world) or --listen, not both")
        return open_client("operator", args.connect, args.security, identity)
    return open_link("operator", args.listen, (), args.security, "peer", identity)
