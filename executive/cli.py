"""The ``ambidex`` command: validate, show, run, nodes, replay.

Exit codes: 0 success, 1 the tree failed (or was halted), 2 configuration error (nothing ran).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ambidex.errors import AmbidexError, ConfigError
from executive.diagnostics import Problems, TreeLoadError

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_CONFIG = 2


def _parser() -> argparse.ArgumentParser:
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

    p = sub.add_parser("validate", help="check a tree file and report every problem")
    tree_args(p)

    p = sub.add_parser("show", help="draw a tree (text, dot or svg)")
    tree_args(p)
    p.add_argument("--format", choices=("text", "dot", "svg"), default="text")
    p.add_argument("-o", "--output", type=Path, help="write to FILE instead of stdout")
    p.add_argument("--run", type=Path, metavar="RUN_DIR", help="show statuses of a recorded run")
    p.add_argument("--at", type=float, metavar="T", help="with --run: statuses at time T [s]")

    p = sub.add_parser("run", help="run a tree")
    tree_args(p)
    p.add_argument("--scene", help="scene to build the world from (default: the tree's scene:)")
    p.add_argument("--scene-option", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--events", type=Path, metavar="TIMELINE", help="scripted operator timeline")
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
    p.add_argument("--summary-json", type=Path, metavar="FILE", help="also write the summary")
    p.add_argument("--view", action="store_true", help="serve a live view on 127.0.0.1")
    p.add_argument("--view-port", type=int, default=8765, help="port of the live view")
    p.add_argument("-q", "--quiet", action="store_true", help="print only the summary line")

    p = sub.add_parser("nodes", help="list node types and their parameters")
    p.add_argument("types", nargs="*", help="only these types")
    p.add_argument("--format", choices=("text", "json", "markdown"), default="text")

    p = sub.add_parser("replay", help="print a recorded run and draw it at a time")
    p.add_argument("run_dir", type=Path)
    p.add_argument("--at", type=float, metavar="T", help="draw the tree at time T [s]")
    p.add_argument("--format", choices=("text", "dot", "svg"), default="text")
    p.add_argument("-o", "--output", type=Path)
    p.add_argument("--no-history", action="store_true", help="only draw the tree")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ambidex`` console script."""
    args = _parser().parse_args(argv)
    handlers = {
        "validate": _validate,
        "show": _show,
        "run": _run,
        "nodes": _nodes,
        "replay": _replay,
    }
    try:
        code = handlers[args.command](args)
    except TreeLoadError as e:
        for d in e.diagnostics:
            print(d, file=sys.stderr)
        code = EXIT_CONFIG
    except ConfigError as e:
        print(f"ambidex: error: {e}", file=sys.stderr)
        code = EXIT_CONFIG
    except BrokenPipeError:  # output piped into a pager or head that closed early
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        code = EXIT_OK
    return code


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
        output.write_text(text, encoding="utf-8")


def _draw(rows: Any, statuses: Any, feedback: Any, fmt: str) -> str:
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

    rows = node_table(load_tree(args.tree, args.overrides))
    statuses = feedback = None
    if args.run is not None:
        recording = Recording.read(args.run)
        if [(r.name, r.type) for r in recording.rows] != [(r.name, r.type) for r in rows]:
            raise ConfigError(f"run '{args.run}' recorded a different tree than '{args.tree}'")
        statuses, feedback = recording.state_at(args.at)
    _emit(_draw(rows, statuses, feedback, args.format), args.output)
    return EXIT_OK


def _key_values(items: list[str], flag: str) -> dict[str, Any]:
    import yaml

    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"{flag} expects KEY=VALUE, got '{item}'")
        out[key] = yaml.safe_load(text) if text else ""
    return out


def _run(args: argparse.Namespace) -> int:
    from drivers.scenes import build_world
    from executive.loader import load_tree
    from executive.recorder import Recorder
    from executive.runner import Runner, RunOptions, SetupError
    from executive.timeline import load_timeline
    from executive.views import render_text

    tree = load_tree(args.tree, args.overrides)
    if args.rate <= 0:
        raise ConfigError(f"--rate must be positive, got {args.rate}")
    if args.max_time is not None and args.max_time < 0:
        raise ConfigError(f"--max-time must not be negative, got {args.max_time}")
    sources = []
    if args.events is not None:
        problems = Problems()
        sources = load_timeline(args.events, args.seed, problems)
        problems.raise_if_any()
    options = RunOptions(
        rate_hz=args.rate,
        realtime=args.realtime,
        max_time_s=args.max_time,
        setup_timeout_s=args.setup_timeout,
        exit_event=args.exit_event or tree.exit_event,
        record_keys=tuple(args.signal),
        seed=args.seed,
    )
    scene = args.scene or tree.scene
    world = None
    if scene:
        world = build_world(scene, args.seed, _key_values(args.scene_option, "--scene-option"))
    run_dir = args.record or Path("runs") / f"{tree.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    runner = Runner(tree, world, sources, options, Recorder(run_dir))
    if not args.quiet:
        runner.on_start = lambda r: print(
            f"running '{tree.name}' ({len(r.nodes)} nodes, {options.rate_hz:g} Hz, "
            f"{'wall' if options.realtime else 'sim'} clock); recording in {run_dir}",
            flush=True,
        )
    server = None
    if args.view:
        from executive.liveview import LiveView

        server = LiveView(runner, port=args.view_port)
        print(f"live view on {server.url}", flush=True)
    try:
        result = runner.run()
    except SetupError as e:
        print(f"ambidex: error: {e}", file=sys.stderr)
        return EXIT_CONFIG
    except AmbidexError as e:
        print(f"ambidex: error while running: {e}", file=sys.stderr)
        return EXIT_FAILED
    finally:
        if server is not None:
            server.close()
    summary = result.summary()
    if args.summary_json is not None:
        args.summary_json.parent.mkdir(parents=True, exist_ok=True)
        args.summary_json.write_text(json.dumps(summary, indent=1) + "\n", encoding="utf-8")
    if not args.quiet:
        sys.stdout.write(render_text(runner.rows, runner.statuses(), None, show_params=False))
    ticks = result.tick_stats
    print(
        f"{result.outcome}: root {result.root_status} at {result.sim_time_s:.3f} s sim, "
        f"{result.wall_time_s:.3f} s wall, {ticks['ticks']} ticks, {ticks['overruns']} overruns; "
        f"recording in {run_dir}"
    )
    return result.exit_code


def _nodes(args: argparse.Namespace) -> int:
    from executive.nodedocs import describe

    text = describe(args.types, args.format)
    sys.stdout.write(text)
    return EXIT_OK


def _replay(args: argparse.Namespace) -> int:
    from executive.replay import Recording

    try:
        recording = Recording.read(args.run_dir)
    except AmbidexError as e:
        raise ConfigError(str(e)) from e
    if not args.no_history and args.output is None:
        for line in recording.history_lines():
            print(line)
        outcome = recording.summary["outcome"] if recording.summary else "incomplete (no summary)"
        print(f"outcome: {outcome}")
    at = args.at
    statuses, feedback = recording.state_at(at)
    if args.output is None and args.format == "text":
        when = f"t = {at:.3f} s" if at is not None else "end of run"
        print(f"tree at {when}:")
    _emit(_draw(recording.rows, statuses, feedback, args.format), args.output)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
