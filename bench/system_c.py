"""System C end to end on the simulated clock: one JSON line per (timeline, seed) run.

``{"bench": "system_c", "timeline": ..., "seed": ..., "outcome": ..., "sim_time_s": ...,
"wall_time_s": ..., "realtime_factor": ..., "tick_p50_ms": ..., "tick_p99_ms": ...,
"tick_max_ms": ..., "overruns": ..., "corrections": ..., "offset_m": ..., "emg_classes": {...},
"grasp_success": ..., "max_lift_m": ..., "held_s": ..., "tilt_deg": ...}``.
Runs ``trees/system_c/emg_grasp.yaml`` on the ``arm_hand`` scene (seeded object placement) with
the nominal and the bisecting operator timelines. Usage: ``python bench/system_c.py [SEEDS]``
(default 3 seeds: 0, 1, 2).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")

import json
import sys
from pathlib import Path

from drivers.scenes import build_world
from executive.diagnostics import Problems
from executive.loader import load_tree
from executive.runner import Runner, RunOptions
from executive.timeline import load_timeline

SYSTEM_C = Path(__file__).resolve().parents[1] / "trees" / "system_c"
TIMELINES = ("operator_emg.yaml", "operator_emg_bisect.yaml")


def run(timeline: str, seed: int) -> dict[str, object]:
    tree = load_tree(SYSTEM_C / "emg_grasp.yaml")
    problems = Problems()
    sources = load_timeline(SYSTEM_C / timeline, seed, problems)
    problems.raise_if_any()
    with build_world(tree.scene or "arm_hand", seed, {}) as world:
        result = Runner(tree, world, sources, RunOptions(max_time_s=60.0, seed=seed)).run()
    m, ticks = result.metrics, result.tick_stats
    return {
        "bench": "system_c",
        "timeline": timeline,
        "seed": seed,
        "outcome": str(result.outcome),
        "sim_time_s": round(result.sim_time_s, 3),
        "wall_time_s": round(result.wall_time_s, 3),
        "realtime_factor": round(result.sim_time_s / result.wall_time_s, 2),
        "tick_p50_ms": round(ticks["duration_ms"]["p50"], 3),
        "tick_p99_ms": round(ticks["duration_ms"]["p99"], 3),
        "tick_max_ms": round(ticks["duration_ms"]["max"], 1),
        "overruns": ticks["overruns"],
        "corrections": m.get("correct.steps"),
        "offset_m": m.get("correct.offset_m"),
        "emg_classes": m.get("emg_commands.classes"),
        "grasp_success": m.get("grasp_metrics.success"),
        "max_lift_m": m.get("grasp_metrics.max_lift_m"),
        "held_s": m.get("grasp_metrics.held_s"),
        "tilt_deg": m.get("grasp_metrics.tilt_deg"),
    }


def main() -> None:
    seeds = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    for timeline in TIMELINES:
        for seed in range(seeds):
            print(json.dumps(run(timeline, seed)), flush=True)


if __name__ == "__main__":
    main()
