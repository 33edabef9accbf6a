"""The ``ambidex`` command: validate, show, run, nodes, scenes, replay.

Exit codes: 0 success, 1 the tree failed (or was halted), 2 configuration error (nothing ran).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ambidex.errors import AmbidexError, ConfigError, ExecutiveError, NodeExecutionError
from executive.diagnostics import Problems, TreeLoadError

if TYPE_CHECKING:
    from ambidex.events import EventSource
    from drivers.interfaces import World
    from executive.nodetable import NodeRow
    from executive.recorder import Recorder
    from executive.runner import Runner, RunOptions, RunResult
    from executive.tree import LoadedTree
    from executive.viewer.server import ViewerServer

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_CONFIG = 2

MIN_RATE_HZ = 1.0
MAX_RATE_HZ = 10_000.0
MAX_SEED = 2**32 - 1
MAX_PORT = 65_535
MAX_FLAG_TIME_S = 1e6
"""Longest ``--max-time``, ``--setup-timeout`` and latest ``--at`` [s] (about 11.6 days)."""


COMMANDS = (
    "validate", "show", "run", "nodes", "scenes", "replay", "operator", "serve", "certs", "view",
    "sweep",
)  # fmt: skip
"""The ``ambidex`` sub-commands."""


def _parser(only: str | None = None) -> argparse.ArgumentParser:
    """The ``ambidex`` command-line parser; ``only``: with that sub-command's options alone (what
    :func:`main` parses a command line with: the other commands' options import zenoh,
    cryptography and the Foxglove server, ~0.1 s of CPU that a run does not need)."""
    parser = argparse.ArgumentParser(
        prog="ambidex", description="Behaviour-tree task executive (py_trees) for manipulation."
    )
    sub = parser.add_subparsers(dest="command", required=True)

    def tree_args(p: argparse.ArgumentParser) -> None:
        p.add_argument("tree", type=Path, help="tree file (YAML)")
        p.add_argument(
            "--set",
            dest="overrides",
            action="append",
            default=[],
            metavar="NAME=VALUE",
            help="override a tree parameter (VALUE is YAML); repeatable",
        )

    def wanted(command: str) -> bool:
        return only is None or only == command

    if wanted("validate"):
        p = sub.add_parser("validate", help="check a tree file and report every problem")
        tree_args(p)
    if wanted("show"):
        _add_show(sub, tree_args)
    if wanted("run"):
        _add_run(sub, tree_args)
    if wanted("nodes"):
        p = sub.add_parser("nodes", help="list node types and their parameters")
        p.add_argument("types", nargs="*", help="only these types")
        p.add_argument("--format", choices=("text", "json", "markdown"), default="text")
    if wanted("scenes"):
        p = sub.add_parser(
            "scenes", help="list scenes, or one scene's arms, frames, objects, options"
        )
        p.add_argument("names", nargs="*", metavar="NAME", help="describe these scenes")
        p.add_argument("--format", choices=("text", "json"), default="text")
    if wanted("replay"):
        _add_replay(sub)
    if wanted("operator"):
        from executive import operator_cli

        operator_cli.add_operator_parser(sub)
    if wanted("serve"):
        from executive import serve_cli

        serve_cli.add_serve_parser(sub)
    if wanted("certs"):
        from executive import certs_cli

        certs_cli.add_certs_parser(sub)
    if wanted("view"):
        from executive import view_cli

        view_cli.add_view_parser(sub)
    if wanted("sweep"):
        from executive import sweep_cli

        sweep_cli.add_sweep_parser(sub)
    return parser


def _add_show(sub: Any, tree_args: Callable[[argparse.ArgumentParser], None]) -> None:
    p = sub.add_parser("show", help="draw a tree (text, dot or svg)")
    tree_args(p)
    p.add_argument("--format", choices=("text", "dot", "svg"), default="text")
    p.add_argument("-o", "--output", type=Path, help="write to FILE instead of stdout")
    p.add_argument("--run", type=Path, metavar="RUN_DIR", help="show statuses of a recorded run")
    p.add_argument("--at", type=float, metavar="T", help="with --run: statuses at time T [s]")


def _add_run(sub: Any, tree_args: Callable[[argparse.ArgumentParser], None]) -> None:
    p = sub.add_parser("run", help="run a tree")
    tree_args(p)
    p.add_argument("--scene", help="scene to build the world from (default: the tree's scene:)")
    p.add_argument("--scene-option", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--events",
        type=Path,
        metavar="TIMELINE",
        help="scripted operator timeline, or zenoh:NAME (an ambidex operator ... --publish NAME)",
    )
    p.add_argument("--realtime", action="store_true", help="pace ticks to wall time")
    p.add_argument("--rate", type=float, default=100.0, metavar="HZ", help="tick rate [Hz]")
    p.add_argument("--max-time", type=float, metavar="SECONDS", help="halt and fail after [s]")
    p.add_argument("--exit-event", metavar="NAME", help="halt the run on this event")
    p.add_argument(
        "--signal",
        action="append",
        default=[],
        metavar="KEY",
        help="record this blackboard key whenever it changes (besides the tree's record:)",
    )
    p.add_argument("--setup-timeout", type=float, default=30.0, metavar="SECONDS")
    p.add_argument("--record", type=Path, metavar="DIR", help="run directory (default runs/...)")
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a recording already in the run directory (else the run is refused)",
    )
    p.add_argument("--summary-json", type=Path, metavar="FILE", help="also write the summary")
    p.add_argument(
        "--no-plots", action="store_true", help="do not draw RUN_DIR/plots/*.png after the run"
    )
    p.add_argument(
        "--view", action="store_true", help="serve the debugging viewer of the run (127.0.0.1)"
    )
    p.add_argument(
        "--world",
        metavar="zenoh:NAME|robotraconteur:URL|robotraconteur:FILE.yaml",
        help="run on a world served by ambidex serve, or on a standard Robot Raconteur robot",
    )
    p.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="zenoh endpoint of the world (default tcp/127.0.0.1:7447)",
    )
    p.add_argument("--security", type=Path, metavar="DIR", help="certificates of ambidex certs")
    p.add_argument(
        "--view-port", type=int, default=8765, help="port of the viewer (0: any free port)"
    )
    p.add_argument(
        "--view-host",
        default="127.0.0.1",
        metavar="HOST",
        help="address of the viewer (default 127.0.0.1; any other needs the printed token)",
    )
    p.add_argument(
        "--view-paused", action="store_true", help="with --view: pause before the first tick"
    )
    p.add_argument(
        "--no-blackboard",
        action="store_true",
        help="do not record blackboard.jsonl (it costs each blackboard access a little)",
    )
    p.add_argument(
        "--view-linger",
        action="store_true",
        help="with --view: keep serving the finished run until Ctrl-C",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="print only the summary line")
    from executive import foxglove_cli

    foxglove_cli.add_run_arguments(p)


def _add_replay(sub: Any) -> None:
    p = sub.add_parser("replay", help="print a recorded run and draw it at a time")
    p.add_argument("run_dir", type=Path)
    p.add_argument("--at", type=float, metavar="T", help="draw the tree at time T [s]")
    p.add_argument(
        "--format",
        choices=("text", "dot", "svg", "json"),
        default="text",
        help="json: the state at --at as the viewer's /api/state gives it",
    )
    p.add_argument("-o", "--output", type=Path)
    p.add_argument("--no-history", action="store_true", help="only draw the tree")
    p.add_argument("--plots", action="store_true", help="(re)draw RUN_DIR/plots/*.png")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ambidex`` console script."""
    words = list(sys.argv[1:] if argv is None else argv)
    command = words[0] if words and words[0] in COMMANDS else None  # else: every command's
    # options, for the help and the error message
    args = _parser(command).parse_args(words)
    try:
        code = _handler(args.command)(args)
    except TreeLoadError as e:
        for d in e.diagnostics:
            print(d, file=sys.stderr)
        code = EXIT_CONFIG
    except AmbidexError as e:  # a bad input file or argument found before anything ran
        print(f"ambidex: error: {e}", file=sys.stderr)
        code = EXIT_CONFIG
    except BrokenPipeError:  # output piped into a pager or head that closed early
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        code = EXIT_OK
    except KeyboardInterrupt:  # Ctrl-C outside a run (a run handles it and ends 'interrupted')
        print("ambidex: interrupted", file=sys.stderr)
        code = EXIT_FAILED
    return code


def _handler(command: str) -> Callable[[argparse.Namespace], int]:
    """The function that runs a sub-command (the other commands' modules are not imported)."""
    if command == "operator":
        from executive import operator_cli

        return operator_cli.run_operator
    if command == "serve":
        from executive import serve_cli

        return serve_cli.run_serve
    if command == "certs":
        from executive import certs_cli

        return certs_cli.run_certs
    if command == "view":
        from executive import view_cli

        return view_cli.run_view
    if command == "sweep":
        from executive import sweep_cli

        return sweep_cli.run_sweep_command
    local = {
        "validate": _validate, "show": _show, "run": _run, "nodes": _nodes, "scenes": _scenes,
        "replay": _replay,
    }  # fmt: skip
    return local[command]


def _validate(args: argparse.Namespace) -> int:
    from executive.loader import load_tree

    tree = load_tree(args.tree, args.overrides)
    nodes = tree.nodes()
    params = ", ".join(f"{k}={v!r}" for k, v in tree.parameters.items())
    print(
        f"{args.tree}: ok: tree '{tree.name}', {len(nodes)} nodes, {len(tree.files)} file(s)"
        + (f", parameters {params}" if params else "")
    )
    return EXIT_OK


def _emit(text: str, output: Path | None) -> None:
    if output is None:
        sys.stdout.write(text)
    else:
        _write_text(output, text, "-o")


def _draw(
    rows: Sequence[NodeRow],
    statuses: Sequence[str] | None,
    feedback: Sequence[str] | None,
    fmt: str,
) -> str:
    from executive.views import render_dot, render_svg, render_text

    if fmt == "dot":
        return render_dot(rows, statuses)
    if fmt == "svg":
        return render_svg(rows, statuses)
    return render_text(rows, statuses, feedback)


def _show(args: argparse.Namespace) -> int:
    from executive.loader import load_tree
    from executive.nodetable import node_table
    from executive.replay import Recording

    _check_time_flag(args.at, "--at")
    _check_path_text(args.output, "-o")
    rows = node_table(load_tree(args.tree, args.overrides))
    statuses = feedback = None
    if args.run is not None:
        recording = Recording.read(args.run)
        if [(r.name, r.type) for r in recording.rows] != [(r.name, r.type) for r in rows]:
            raise ConfigError(f"run '{args.run}' recorded a different tree than '{args.tree}'")
        statuses, feedback = recording.state_at(args.at)
        for message in recording.damage:
            print(f"ambidex: warning: {message}", file=sys.stderr)
    _emit(_draw(rows, statuses, feedback, args.format), args.output)
    return EXIT_OK


def _run(args: argparse.Namespace) -> int:
    from executive.loader import load_tree
    from executive.recorder import Recorder

    _check_run_flags(args)
    tree = load_tree(args.tree, args.overrides)
    scene_options = _scene_options(args)
    options = _run_options(args, tree, scene_options)
    if not options.realtime:
        # on the simulated clock only CPU time counts: the software renderer's (osmesa /
        # llvmpipe) rasteriser threads cost 22 instead of 14.5 CPU-ms per 640 x 480 frame for
        # bit-identical images, and a sweep already runs one trial per core. Read when the
        # first GL context is made (the first capture); a user's value wins.
        os.environ.setdefault("LP_NUM_THREADS", "0")
        # likewise OpenCV's worker thread: aruco's marker search split over two threads cost
        # system A 0.1-0.46 CPU-s on the second thread for at most 0.2 saved on the first (the
        # same detections). Read when cv2 is imported, which nothing does before this line.
        os.environ.setdefault("OPENCV_FOR_THREADS_NUM", "1")
    sources = _timeline_sources(args, tree)
    if args.summary_json is not None:
        _check_writable(args.summary_json, "--summary-json")
    safe_name = re.sub(r"[^A-Za-z0-9._-]", "_", tree.name).lstrip(".") or "run"
    run_dir = args.record or Path("runs") / f"{safe_name}-{time.strftime('%Y%m%d-%H%M%S')}"
    _check_writable(run_dir / "run.json", "--record")
    try:
        recorder = Recorder(run_dir, overwrite=args.overwrite)
        recorder.prepare()
    except ExecutiveError as e:
        raise ConfigError(f"--record: {e}") from e
    try:
        return _run_recorded(args, tree, options, sources, scene_options, recorder)
    except ConfigError:
        recorder.discard()  # nothing started: leave no run directory behind
        raise


def _run_recorded(
    args: argparse.Namespace,
    tree: LoadedTree,
    options: RunOptions,
    sources: list[EventSource],
    scene_options: dict[str, Any],
    recorder: Recorder,
) -> int:
    """Build the world, run the tree into ``recorder`` and report; exit code."""
    from executive.runner import Runner, SetupError
    from executive.views import render_text

    run_dir = recorder.run_dir
    with contextlib.ExitStack() as stack:
        for source in sources:  # a remote operator's session, a keyboard's reader
            if isinstance(source, contextlib.AbstractContextManager):
                stack.enter_context(source)
        world = _build_world(args, tree.scene, scene_options)
        if world is not None:
            stack.enter_context(world)
        runner = Runner(tree, world, sources, options, stack.enter_context(recorder))
        if not args.quiet:

            def announce(r: Runner) -> None:
                """Say once, after the first tick, that the run is under way."""
                r.on_tick = None
                print(
                    f"running '{tree.name}' ({len(r.nodes)} nodes, {options.rate_hz:g} Hz, "
                    f"{'wall' if options.realtime else 'sim'} clock); recording in {run_dir}",
                    flush=True,
                )

            runner.on_tick = announce
        from executive import foxglove_cli

        foxglove_url = foxglove_cli.attach(args, runner, recorder, stack)
        if foxglove_url is not None:
            print(f"foxglove: {foxglove_url}", flush=True)
        server = _serve_view(args, runner, run_dir, stack) if args.view else None
        error: Exception | None = None
        try:
            result = runner.run()
        except Exception as e:  # reported, with the recording's place; a bug with its traceback
            error = e
        if server is not None:
            _finish_view(args, server, runner)
    if isinstance(error, SetupError):  # nothing ticked: no recording is left behind
        recorder.discard()
        print(f"ambidex: error: {error}; nothing was recorded", file=sys.stderr)
        return EXIT_CONFIG
    if not args.no_plots:
        _write_plots(run_dir)
    if error is not None:
        _write_summary(args.summary_json, runner.result)
        return _report_run_error(error, runner.result, run_dir)
    if not _write_summary(args.summary_json, result):
        return EXIT_FAILED
    if not args.quiet:
        sys.stdout.write(render_text(runner.rows, runner.statuses(), None, show_params=False))
    ticks = result.tick_stats
    print(
        f"{result.outcome}: root {result.root_status} at {result.sim_time_s:.3f} s sim, "
        f"{result.wall_time_s:.3f} s wall, {ticks['ticks']} ticks, {ticks['overruns']} overruns; "
        f"recording in {run_dir}"
    )
    return result.exit_code


def _serve_view(
    args: argparse.Namespace, runner: Runner, run_dir: Path, stack: contextlib.ExitStack[Any]
) -> ViewerServer:
    """Serve the run's viewer (``--view``) and print its address; the server."""
    from executive.view_cli import announce
    from executive.viewer.live import serve_live

    try:
        server = stack.enter_context(
            serve_live(
                runner, run_dir, args.view_host, args.view_port, start_paused=args.view_paused
            )
        )
    except ExecutiveError as e:
        raise ConfigError(f"--view-port: {e}") from e
    announce(server.url)
    return server


def _finish_view(args: argparse.Namespace, server: ViewerServer, runner: Runner) -> None:
    """Tell the page the run ended; with ``--view-linger`` serve on until Ctrl-C or SIGTERM."""
    from executive.view_cli import serve_until_signal
    from executive.viewer.live import finish_live

    outcome = str(runner.result.outcome) if runner.result is not None else "error"
    finish_live(server, outcome)
    if args.view_linger:
        print(f"viewer: the run ended ({outcome}); serving until Ctrl-C", flush=True)
        serve_until_signal()


def _write_plots(run_dir: Path) -> None:
    """Draw the run's plots into ``RUN_DIR/plots``; a failure to draw is a warning only."""
    from executive.plots import write_run_plots

    try:
        write_run_plots(run_dir)
    except (ExecutiveError, OSError) as e:
        print(f"ambidex: warning: no plots for {run_dir}: {e}", file=sys.stderr)


def _report_run_error(error: Exception, result: RunResult | None, run_dir: Path) -> int:
    """Print why a run stopped on an exception and return the exit code.

    A setup failure is a configuration error (nothing ticked); an ``AmbidexError`` while
    ticking is a fault with its own message; anything else is a bug, shown with its traceback
    and the node that raised it.
    """
    from executive.runner import SetupError

    if isinstance(error, SetupError):
        print(f"ambidex: error: {error}; recording in {run_dir}", file=sys.stderr)
        return EXIT_CONFIG
    cause = error.__cause__ if isinstance(error, NodeExecutionError) else None
    if cause is not None and not isinstance(cause, AmbidexError):
        traceback.print_exception(cause)  # a bug inside the node: show where
    if isinstance(error, AmbidexError):
        message = str(error)
    else:
        traceback.print_exception(error)
        node = result.extra.get("error_node") if result is not None else None
        where = f"node '{node}' raised" if node else "the run failed with"
        message = f"{where} {type(error).__name__}: {error}"
    print(f"ambidex: error while running: {message}; recording in {run_dir}", file=sys.stderr)
    return EXIT_FAILED


def _scene_options(args: argparse.Namespace) -> dict[str, Any]:
    """The ``--scene-option KEY=VALUE`` arguments as a mapping (VALUE read as YAML).

    Raises:
        TreeLoadError: a malformed or repeated ``--scene-option``.
    """
    from executive.parameters import parse_set

    problems = Problems()
    parsed = parse_set(args.scene_option, problems, "--scene-option")
    problems.raise_if_any()
    return {key: value for key, (value, _) in parsed.items()}


def _run_options(
    args: argparse.Namespace, tree: LoadedTree, scene_options: dict[str, Any]
) -> RunOptions:
    from executive.runner import RunOptions

    return RunOptions(
        rate_hz=args.rate,
        # a Robot Raconteur robot runs on its own clock: such a run is always on wall time
        realtime=args.realtime or str(getattr(args, "world", "")).startswith("robotraconteur:"),
        max_time_s=args.max_time,
        setup_timeout_s=args.setup_timeout,
        exit_event=args.exit_event or tree.exit_event,
        record_keys=tuple(args.signal),
        seed=args.seed,
        scene=args.scene or tree.scene,
        scene_options=scene_options if (args.scene or tree.scene) else {},
        events_path=args.events if _remote_events(args) is None else None,
        overrides=tuple(args.overrides),
        record_blackboard=not args.no_blackboard,
        remote=_remote_args(args),
        robot_rate_hz=args.robot_rate,
    )


def _remote_args(args: argparse.Namespace) -> tuple[str, ...]:
    """``--world zenoh:NAME``, ``--connect``, ``--security``, ``--events zenoh:NAME`` as given."""
    out: list[str] = []
    if args.world:
        out += ["--world", args.world]
    if args.world or _remote_events(args) is not None:
        for endpoint in args.connect:
            out += ["--connect", endpoint]
        if args.security is not None:
            out += ["--security", str(args.security)]
    if _remote_events(args) is not None:
        out += ["--events", str(args.events)]
    return tuple(out)


def _check_run_flags(args: argparse.Namespace) -> None:
    """Refuse, before anything is read, a run flag outside what a run can use.

    Raises:
        ConfigError: ``--FLAG: ...`` naming the flag, its value and the valid range.
    """
    if not (MIN_RATE_HZ <= args.rate <= MAX_RATE_HZ):  # also false for nan
        raise ConfigError(
            f"--rate: {args.rate:g} Hz is outside {MIN_RATE_HZ:g} Hz .. {MAX_RATE_HZ:g} Hz"
        )
    _check_time_flag(args.max_time, "--max-time")
    if not (0 < args.setup_timeout <= MAX_FLAG_TIME_S):
        raise ConfigError(
            f"--setup-timeout: expected a time in (0, {MAX_FLAG_TIME_S:g}] s, "
            f"got {args.setup_timeout:g}"
        )
    if not (0 <= args.seed <= MAX_SEED):
        raise ConfigError(f"--seed: expected an integer in 0 .. {MAX_SEED}, got {args.seed}")
    if (args.view_paused or args.view_linger) and not args.view:
        raise ConfigError("--view-paused and --view-linger need --view")
    if not (0 <= args.view_port <= MAX_PORT):
        raise ConfigError(
            f"--view-port: expected a TCP port in 0 .. {MAX_PORT} (0: any free port), "
            f"got {args.view_port}"
        )
    for flag, path in (("--record", args.record), ("--summary-json", args.summary_json)):
        _check_path_text(path, flag)
    from executive import foxglove_cli

    foxglove_cli.check_flags(args)


def _check_path_text(path: Path | None, flag: str) -> None:
    """Refuse a path with a control character (a newline pasted into a flag).

    Raises:
        ConfigError: ``path`` holds a control character.
    """
    if path is None:
        return
    bad = next((c for c in str(path) if ord(c) < 32 or ord(c) == 127), None)
    if bad is not None:
        raise ConfigError(
            f"{flag}: the path {str(path)!r} holds the control character {bad!r}; "
            "give a plain file name"
        )


def _check_time_flag(value: float | None, flag: str) -> None:
    """Refuse a time [s] that is not finite or negative.

    Raises:
        ConfigError: ``FLAG: ...`` with the value.
    """
    if value is not None and not (0 <= value <= MAX_FLAG_TIME_S):
        raise ConfigError(f"{flag}: expected a time in [0, {MAX_FLAG_TIME_S:g}] s, got {value:g}")


def _timeline_sources(args: argparse.Namespace, tree: LoadedTree) -> list[EventSource]:
    from executive.timeline import check_conditions, load_timeline

    if args.events is None:
        return []
    if _remote_events(args) is not None:
        from executive.operator_publish_cli import remote_operator_source

        return [remote_operator_source(args)]
    problems = Problems()
    sources = load_timeline(args.events, args.seed, problems)
    problems.raise_if_any()
    check_conditions(sources, tree, problems)
    problems.raise_if_any()
    return sources


def _remote_events(args: argparse.Namespace) -> str | None:
    """The operator name of ``--events zenoh:NAME``, or None for a timeline file."""
    text = str(args.events) if args.events is not None else ""
    return text.removeprefix("zenoh:") if text.startswith("zenoh:") else None


def _build_world(
    args: argparse.Namespace, default_scene: str | None, options: dict[str, Any]
) -> World | None:
    """The world of ``--scene`` (else the tree's ``scene:``), or None when there is neither.

    Raises:
        ConfigError: the scene is unknown, rejects its options or fails to build.
    """
    from drivers.scenes import build_world

    if getattr(args, "world", None):
        if args.world.startswith("robotraconteur:"):
            from drivers.robotraconteur.world import connect_robotraconteur

            target = args.world.removeprefix("robotraconteur:")
            try:
                return connect_robotraconteur(target, args.scene or default_scene)
            except AmbidexError as e:
                raise ConfigError(f"--world {args.world}: {e}") from e
        from executive.serve_cli import connect_remote

        return connect_remote(args.world, args.connect, args.security)
    scene = args.scene or default_scene
    if not scene:
        return None
    try:
        return build_world(scene, args.seed, options)
    except ConfigError:
        raise
    except AmbidexError as e:
        raise ConfigError(f"scene '{scene}' could not be built: {e}") from e


def _check_writable(path: Path, flag: str) -> None:
    """Refuse before the run a file that could not be written after it (nothing is created).

    Raises:
        ConfigError: ``path`` is a directory, or its nearest existing ancestor is not a
            writable directory, or it exists read-only.
    """
    if path.is_dir():
        raise ConfigError(f"{flag}: '{path}' is a directory; give a file name")
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(f"{flag}: cannot write '{path}': '{parent}' is not a writable directory")
    if path.exists() and not os.access(path, os.W_OK):
        raise ConfigError(f"{flag}: cannot write '{path}': it is read-only")


def _write_summary(path: Path | None, result: RunResult | None) -> bool:
    """Write ``--summary-json`` if asked; False (with a message) when it cannot be written."""
    from executive.recorder import dumps

    if path is None or result is None:
        return True
    try:
        _write_text(path, dumps(result.summary(), indent=1) + "\n", "--summary-json")
    except ConfigError as e:
        where = f"; the summary is in {result.run_dir}/summary.json" if result.run_dir else ""
        print(f"ambidex: error: the run ended ({result.outcome}) but {e}{where}", file=sys.stderr)
        return False
    return True


def _write_text(path: Path, text: str, flag: str) -> None:
    """Write ``text`` to ``path``, creating its directory.

    Raises:
        ConfigError: the file cannot be written (the message names the flag and the reason).
    """
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    except OSError as e:
        raise ConfigError(f"{flag}: cannot write '{path}': {e.strerror}") from e


def _nodes(args: argparse.Namespace) -> int:
    from executive.nodedocs import describe

    text = describe(args.types, args.format)
    sys.stdout.write(text)
    return EXIT_OK


def _scenes(args: argparse.Namespace) -> int:
    from executive.scenedocs import describe_scenes

    sys.stdout.write(describe_scenes(args.names, args.format))
    return EXIT_OK


def _replay(args: argparse.Namespace) -> int:
    from executive.recorder import dumps
    from executive.replay import Recording

    _check_time_flag(args.at, "--at")
    _check_path_text(args.output, "-o")
    recording = Recording.read(args.run_dir)
    if args.plots:
        _write_plots(args.run_dir)
    for message in recording.damage:
        print(f"ambidex: {message}", file=sys.stderr)
    if not args.no_history and args.output is None and args.format != "json":
        for line in recording.history_lines():
            print(line)
        print(f"outcome: {recording.outcome}")
    at = args.at
    if args.format == "json":
        from executive.viewer.state import RunData, state_at

        data = RunData(args.run_dir)
        _emit(dumps(state_at(data.recording, data.period_s, at)) + "\n", args.output)
        return EXIT_FAILED if recording.damage else EXIT_OK
    statuses, feedback = recording.state_at(at)
    if args.output is None and args.format == "text":
        when = f"t = {at:.3f} s" if at is not None else "end of run"
        print(f"tree at {when}:")
    _emit(_draw(recording.rows, statuses, feedback, args.format), args.output)
    if recording.damage:
        print(
            f"ambidex: the recording is damaged ({len(recording.damage)} problem(s) above); "
            "shown is what could be read",
            file=sys.stderr,
        )
        return EXIT_FAILED
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
