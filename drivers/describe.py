"""What a scene offers a tree: its arms, frames, grippers, cameras, sensors, objects and options.

``describe_scene(name)`` builds the scene's world (seed 0, nominal object values) and reads the
facts from the real drivers (``world.robot``, ``world.objects``) and, for the MuJoCo scenes, the
option model (``drivers.mujoco.scenes.SceneOptions`` with ``drivers.mujoco.faults``). The records
hold data only; ``ambidex scenes`` prints them.
"""

from __future__ import annotations

import inspect
import re
import types
import typing
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from ambidex.errors import ConfigError
from drivers import scenes as scene_registry

_UNIT = re.compile(r"\[([^\]]+)\]")


@dataclass(frozen=True)
class ArmInfo:
    """An arm or joint group: joints base to tip, command mode, servo rate [Hz], frames by role."""

    name: str
    joints: tuple[str, ...]
    mode: str
    servo_rate_hz: float
    frames: dict[str, str]


@dataclass(frozen=True)
class GripperInfo:
    """A gripper or hand: its kind (``rigid``, ``hand``; empty if unknown) and finger joints."""

    name: str
    kind: str
    finger_joints: tuple[str, ...]


@dataclass(frozen=True)
class CameraInfo:
    """A camera: resolution [px], vertical field of view [deg], mount frame (None: fixed)."""

    name: str
    width_px: int
    height_px: int
    fovy_deg: float | None
    frame: str | None


@dataclass(frozen=True)
class FtSensorInfo:
    """A wrist force/torque sensor and its frame."""

    name: str
    frame: str


@dataclass(frozen=True)
class ObjectInfo:
    """An object body: its shape (MuJoCo geom type) and nominal size [m].

    ``size_m`` is the full extents (x, y, z) for a box, (diameter, height) for a cylinder or
    capsule, (diameter,) for a sphere.
    """

    name: str
    shape: str
    size_m: tuple[float, ...]


@dataclass(frozen=True)
class OptionInfo:
    """A scene option key (dotted; ``[]``: a list item's key), type, default, unit, description."""

    key: str
    type: str
    required: bool
    default: Any
    unit: str
    description: str


@dataclass(frozen=True)
class SceneInfo:
    """Everything ``ambidex scenes NAME`` shows about one scene."""

    name: str
    summary: str
    robot: str
    arms: tuple[ArmInfo, ...]
    grippers: tuple[GripperInfo, ...]
    cameras: tuple[CameraInfo, ...]
    ft_sensors: tuple[FtSensorInfo, ...]
    objects: tuple[ObjectInfo, ...]
    options: tuple[OptionInfo, ...]
    fault_kinds: tuple[str, ...]


def _factories() -> dict[str, Any]:
    return scene_registry.scene_factories()


def scene_summaries() -> dict[str, str]:
    """Scene name -> the first line of its factory's docstring, sorted by name."""
    out = {}
    for name, factory in sorted(_factories().items()):
        doc = inspect.getdoc(factory) or ""
        out[name] = doc.splitlines()[0].strip() if doc else ""
    return out


def _unknown(name: str) -> ConfigError:
    known = ", ".join(scene_registry.scene_names())
    return ConfigError(f"unknown scene '{name}'; known scenes: {known}")


def describe_scene(name: str) -> SceneInfo:
    """Build scene ``name`` (seed 0, ``randomize: False``) and describe it.

    Raises:
        ConfigError: unknown scene (the message lists the known ones), or the scene fails to
            build.
    """
    summaries = scene_summaries()
    if name not in summaries:
        raise _unknown(name)
    from drivers.mujoco.world import MujocoWorld

    with scene_registry.build_world(name, 0, {"randomize": False}) as world:
        robot = world.robot
        robot_file = getattr(robot, "robot_file", None)
        arms = tuple(
            ArmInfo(
                a.name,
                tuple(a.joint_names),
                str(a.mode.value),
                float(a.servo_rate_hz),
                dict(a.frames),
            )
            for a in robot.arms.values()
        )
        grippers = []
        for gname, g in robot.grippers.items():
            spec = robot_file.grippers.get(gname) if robot_file is not None else None
            kind = spec.kind if spec is not None else ""
            grippers.append(GripperInfo(gname, kind, tuple(g.finger_joint_names)))
        cameras = []
        for cname, cam in robot.cameras.items():
            cspec = robot_file.cameras.get(cname) if robot_file is not None else None
            k = cam.intrinsics
            cameras.append(
                CameraInfo(
                    cname,
                    int(k.width_px),
                    int(k.height_px),
                    float(cspec.fovy_deg) if cspec is not None else None,
                    cspec.frame if cspec is not None else None,
                )
            )
        ft = (
            tuple(FtSensorInfo(s, spec.frame) for s, spec in robot_file.ft_sensors.items())
            if robot_file is not None
            else ()
        )
        objects: tuple[ObjectInfo, ...] = ()
        options: tuple[OptionInfo, ...] = ()
        fault_kinds: tuple[str, ...] = ()
        if isinstance(world, MujocoWorld):
            from drivers.mujoco.faults import FaultOptions
            from drivers.mujoco.scenes import SceneOptions

            objects = tuple(_object_info(world, o) for o in world.objects)
            options = tuple(option_rows(SceneOptions))
            fault_kinds = tuple(FaultOptions.model_fields)
        return SceneInfo(
            name=name,
            summary=summaries[name],
            robot=robot.name,
            arms=arms,
            grippers=tuple(grippers),
            cameras=tuple(cameras),
            ft_sensors=ft,
            objects=objects,
            options=options,
            fault_kinds=fault_kinds,
        )


def _object_info(world: Any, name: str) -> ObjectInfo:
    """Shape and nominal size of an object body: its geom of the same name, else its first."""
    import mujoco

    m = world.model
    body = m.body(name).id
    geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == body]
    named = [g for g in geoms if m.geom(g).name == name]
    if not geoms:
        return ObjectInfo(name, "none", ())
    g = (named or geoms)[0]
    kind = int(m.geom_type[g])
    size = [float(v) for v in m.geom_size[g]]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return ObjectInfo(name, "box", tuple(round(2 * v, 6) for v in size))
    if kind in (mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE):
        shape = "cylinder" if kind == mujoco.mjtGeom.mjGEOM_CYLINDER else "capsule"
        return ObjectInfo(name, shape, (round(2 * size[0], 6), round(2 * size[1], 6)))
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return ObjectInfo(name, "sphere", (round(2 * size[0], 6),))
    return ObjectInfo(name, mujoco.mjtGeom(kind).name.removeprefix("mjGEOM_").lower(), ())


def _submodel(annotation: Any) -> tuple[type[BaseModel] | None, bool]:
    """The pydantic model in ``M``, ``M | None`` or ``list[M]``, and whether it is a list item."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation, False
    origin = typing.get_origin(annotation)
    if isinstance(annotation, types.UnionType) or origin in (typing.Union, list, tuple):
        for arg in typing.get_args(annotation):
            model, _ = _submodel(arg)
            if model is not None:
                return model, origin is list
    return None, False


def _type_text(annotation: Any) -> str:
    if isinstance(annotation, type):
        return annotation.__name__
    return str(annotation).replace("typing.", "").replace("drivers.mujoco.faults.", "")


def _default(info: FieldInfo) -> Any:
    if info.default is PydanticUndefined:
        if info.default_factory is None:
            return None
        value = info.default_factory()  # type: ignore[call-arg]
        return value.model_dump() if isinstance(value, BaseModel) else value
    return info.default


def option_rows(model: type[BaseModel], prefix: str = "") -> list[OptionInfo]:
    """Every key of an option model, nested models flattened with dotted keys.

    A nested model field gets a row (``faults``, default ``{}``: every key at its default) and
    rows for its keys (``faults.latency_s``); a list model field gets rows for its items' keys
    (``faults.dropouts[].sensor``). Units come from the ``[unit]`` in each description.
    """
    rows: list[OptionInfo] = []
    for fname, info in model.model_fields.items():
        key = f"{prefix}{fname}"
        sub, is_list = _submodel(info.annotation)
        desc = info.description or (inspect.getdoc(sub) or "" if sub is not None else "")
        desc = desc.splitlines()[0] if desc else ""
        plain_sub = sub is not None and info.annotation is sub
        unit = _UNIT.search(desc)
        rows.append(
            OptionInfo(
                key=key,
                type=_type_text(info.annotation),
                required=info.is_required(),
                default={} if plain_sub else _default(info),
                unit=unit.group(1) if unit else "",
                description=desc,
            )
        )
        if sub is not None:
            rows.extend(option_rows(sub, f"{key}[]." if is_list else f"{key}."))
    return rows
