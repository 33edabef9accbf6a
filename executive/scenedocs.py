"""``ambidex scenes``: the registered scenes, or one scene's names, as text or JSON."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from typing import Any

from drivers.describe import SceneInfo, describe_scene, scene_summaries


def describe_scenes(names: Sequence[str], fmt: str = "text") -> str:
    """The text of ``ambidex scenes [NAME...] [--format text|json]``.

    Raises:
        ConfigError: an unknown scene name (the message lists the known ones).
    """
    if not names:
        summaries = scene_summaries()
        if fmt == "json":
            rows = [{"name": n, "summary": s} for n, s in summaries.items()]
            return json.dumps(rows, indent=2) + "\n"
        width = max((len(n) for n in summaries), default=0)
        return "".join(f"{n:<{width}}  {s}\n" for n, s in summaries.items())
    infos = [describe_scene(n) for n in names]
    if fmt == "json":
        data = [dataclasses.asdict(i) for i in infos]
        return json.dumps(data if len(data) > 1 else data[0], indent=2, default=str) + "\n"
    return "\n".join(_text(i) for i in infos)


def _value(v: Any) -> str:
    return json.dumps(v, default=str)


def _text(info: SceneInfo) -> str:
    out = [f"scene {info.name}: {info.summary}", f"robot: {info.robot}", "arms / joint groups:"]
    for a in info.arms:
        out.append(
            f"  {a.name}: {len(a.joints)} joints, {a.mode} commands at {a.servo_rate_hz:g} Hz"
        )
        out.append(f"    joints: {', '.join(a.joints)}")
        frames = ", ".join(f"{role}={frame}" for role, frame in a.frames.items())
        out.append(f"    frames: {frames or '-'}")
    out.append("grippers:" + ("" if info.grippers else " -"))
    for g in info.grippers:
        fingers = ", ".join(g.finger_joints) or "no finger joints"
        out.append(f"  {g.name}: {g.kind or '?'} ({fingers})")
    out.append("cameras:" + ("" if info.cameras else " -"))
    for c in info.cameras:
        fov = f", {c.fovy_deg:g} deg vertical" if c.fovy_deg is not None else ""
        mount = f"on frame {c.frame}" if c.frame else "fixed"
        out.append(f"  {c.name}: {c.width_px} x {c.height_px} px{fov}, {mount}")
    out.append("F/T sensors:" + ("" if info.ft_sensors else " -"))
    out.extend(f"  {s.name}: frame {s.frame}" for s in info.ft_sensors)
    out.append("objects (nominal size):" + ("" if info.objects else " -"))
    for o in info.objects:
        size = " x ".join(f"{v:g}" for v in o.size_m)
        out.append(f"  {o.name}: {o.shape} {size} m" if size else f"  {o.name}: {o.shape}")
    out.append(
        "scene options (top-level keys: --scene-option KEY=YAML; a.b nests, [] is a list item):"
    )
    cells = [
        (o.key, "required" if o.required else _value(o.default), o.unit, o.description)
        for o in info.options
    ]
    widths = [max((len(c[k]) for c in cells), default=0) for k in range(3)]
    for key, default, unit, desc in cells:
        out.append(
            f"  {key:<{widths[0]}}  {default:<{widths[1]}}  {unit:<{widths[2]}}  {desc}".rstrip()
        )
    if not info.options:
        out.append("  -")
    out.append(f"fault kinds (options faults.KIND): {', '.join(info.fault_kinds) or '-'}")
    return "\n".join(out) + "\n"
