"""URDF text to ``mujoco.MjSpec``: mesh paths, the MuJoCo compiler extension, and frame sites.

MuJoCo imports URDF natively (``MjSpec.from_string``; its parser is ``xml_urdf.cc``). What it
needs from us:

- ``package://`` mesh URIs are not understood: :func:`resolve_mesh_paths` rewrites them to
  absolute files (by default under example-robot-data's share directory, see
  :func:`example_robot_data_dir`). MuJoCo strips mesh directories by default on URDF import, so
  the extension sets ``strippath="false"``.
- MuJoCo cannot read COLLADA (.dae); visuals with .dae meshes are dropped, STL collision meshes
  are kept (they are what is drawn then).
- By default MuJoCo fuses links attached by fixed joints into their parent (``fusestatic``), which
  would lose the link bodies that frames hang on; the extension sets ``fusestatic="false"`` so every
  URDF link becomes a MuJoCo body with the link's name. A root link called ``world`` becomes the
  worldbody, so a composed URDF with a ``world`` root and fixed joints to each base places the
  bases exactly as pinocchio does.
- Inertia: a URDF link without ``<inertial>`` is massless in pinocchio, but MuJoCo would give it
  the mass of its geoms, so :func:`urdf_to_mjspec` rejects links with collisions and no inertial.
  After parsing, the spec's ``compiler.inertiafromgeom`` is back at MuJoCo's default ``auto`` so
  objects a scene adds may give ``geom mass=`` (URDF links keep their explicit inertials).
  ``balanceinertia="true"`` is a safety net; descriptions fix physically invalid inertias in the
  URDF itself so pinocchio and MuJoCo read the same numbers.

URDF ``<dynamics damping friction>`` become MuJoCo joint ``damping`` and ``frictionloss``; URDF
velocity limits are not imported by MuJoCo (they live in the robot file / Arm limits).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

from ambidex.errors import ConfigError
from drivers.descriptions import Description
from drivers.descriptions.compose import example_robot_data_dir, parse
from skills.kinematics.model import FrameSpec

_PACKAGE = "package://"
_UNREADABLE_MESH_SUFFIXES = (".dae",)


def _resolve_uri(uri: str, mesh_dirs: Sequence[Path]) -> Path:
    rest = uri[len(_PACKAGE) :] if uri.startswith(_PACKAGE) else uri
    if Path(rest).is_absolute() and Path(rest).is_file():
        return Path(rest)
    parts = Path(rest).parts
    tries: list[Path] = []
    for d in mesh_dirs:
        tries.append(d / rest)
        if len(parts) > 1:
            tries.append(d / Path(*parts[1:]))  # drop the package name
    for path in tries:
        if path.is_file():
            return path.resolve()
    raise ConfigError(f"mesh {uri!r} not found; looked at {[str(t) for t in tries]}")


def resolve_mesh_paths(
    urdf_text: str,
    mesh_dirs: Sequence[str | Path] = (),
    *,
    drop_unreadable_visuals: bool = True,
) -> str:
    """Rewrite every mesh filename to an absolute path and drop visuals MuJoCo cannot read.

    Args:
        urdf_text: the URDF document.
        mesh_dirs: directories to resolve ``package://PKG/rest`` against (``DIR/PKG/rest`` or
            ``DIR/rest``) and relative paths (``DIR/path``); example-robot-data's share directory is
            always tried last.
        drop_unreadable_visuals: remove ``<visual>`` elements whose mesh is .dae.

    Returns:
        The rewritten URDF text.

    Raises:
        ConfigError: the URDF does not parse or a mesh file cannot be found.
    """
    root = parse(urdf_text)
    dirs = [Path(d) for d in mesh_dirs] + [example_robot_data_dir()]
    for link in root.iter("link"):
        for visual in list(link.findall("visual")):
            mesh = visual.find("geometry/mesh")
            if (
                drop_unreadable_visuals
                and mesh is not None
                and mesh.get("filename", "").lower().endswith(_UNREADABLE_MESH_SUFFIXES)
            ):
                link.remove(visual)
    for mesh in root.iter("mesh"):
        filename = mesh.get("filename")
        if filename is None:
            raise ConfigError("a <mesh> element has no filename")
        mesh.set("filename", str(_resolve_uri(filename, dirs)))
    return ET.tostring(root, encoding="unicode")


def _check_inertials(urdf_text: str) -> None:
    missing = [
        str(link.get("name"))
        for link in parse(urdf_text).findall("link")
        if link.find("collision") is not None and link.find("inertial") is None
    ]
    if missing:
        raise ConfigError(
            f"links {missing} have collision geometry but no <inertial>: MuJoCo would infer a "
            "mass from the geoms that pinocchio does not have; give them an <inertial>"
        )


def add_mujoco_extension(urdf_text: str, *, discard_visual: bool = True) -> str:
    """Insert (or replace) the ``<mujoco><compiler .../></mujoco>`` URDF extension.

    Sets ``fusestatic="false"`` (every link stays a named body), ``discardvisual``,
    ``balanceinertia="true"``, ``inertiafromgeom="false"`` and ``strippath="false"``.
    """
    root = parse(urdf_text)
    for old in root.findall("mujoco"):
        root.remove(old)
    ext = ET.Element("mujoco")
    ET.SubElement(
        ext,
        "compiler",
        {
            "fusestatic": "false",
            "discardvisual": "true" if discard_visual else "false",
            "balanceinertia": "true",
            "inertiafromgeom": "false",
            "strippath": "false",
            "angle": "radian",
        },
    )
    root.insert(0, ext)
    return ET.tostring(root, encoding="unicode")


def add_frame_sites(
    spec: mujoco.MjSpec, frames: Sequence[FrameSpec], size_m: float = 0.005
) -> None:
    """Add a site named after each frame on its parent body (the URDF link of the same name).

    Raises:
        ConfigError: a parent body does not exist or a site name is taken.
    """
    for frame in frames:
        body = spec.body(frame.parent)
        if body is None:
            raise ConfigError(
                f"frame {frame.name!r}: no body {frame.parent!r} in the MuJoCo spec; bodies are "
                f"{sorted(b.name for b in spec.bodies if b.name)}"
            )
        if spec.site(frame.name) is not None:
            raise ConfigError(f"site {frame.name!r} already exists")
        T = np.asarray(frame.T_parent_frame, dtype=float)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T[:3, :3]).ravel())
        body.add_site(
            name=frame.name,
            pos=T[:3, 3].copy(),
            quat=quat,
            size=[size_m, size_m, size_m],
            group=4,
        )


def add_collision_excludes(spec: mujoco.MjSpec, pairs: Sequence[tuple[str, str]]) -> None:
    """Add a MuJoCo ``<exclude>`` (no contacts) for each pair of body (== link) names.

    Raises:
        ConfigError: a body does not exist.
    """
    for a, b in pairs:
        for name in (a, b):
            if spec.body(name) is None:
                raise ConfigError(f"collision exclude names unknown body {name!r}")
        spec.add_exclude(bodyname1=a, bodyname2=b)


def description_to_mjspec(desc: Description, *, discard_visual: bool = True) -> mujoco.MjSpec:
    """:func:`urdf_to_mjspec` for a :class:`~drivers.descriptions.Description`.

    Uses its URDF, mesh dirs, frames (as sites) and collision excludes.
    """
    return urdf_to_mjspec(
        desc.urdf,
        desc.mesh_dirs,
        desc.frames,
        discard_visual=discard_visual,
        excludes=desc.collision_excludes,
    )


def urdf_to_mjspec(
    urdf_text: str,
    mesh_dirs: Sequence[str | Path] = (),
    frames: Sequence[FrameSpec] = (),
    *,
    discard_visual: bool = True,
    excludes: Sequence[tuple[str, str]] = (),
) -> mujoco.MjSpec:
    """Build a MuJoCo spec from URDF text: resolved meshes, the extension, and one site per frame.

    The spec is returned uncompiled so a scene can add objects, cameras, actuators and sensors.
    Sites are in group 4 (hidden by default). Geoms come from the URDF collisions, unnamed, on
    the body of their link; ``excludes`` lists body pairs whose contacts are ignored.

    Raises:
        ConfigError: mesh not found, URDF rejected by MuJoCo, or a frame's parent body missing.
    """
    _check_inertials(urdf_text)
    text = add_mujoco_extension(
        resolve_mesh_paths(urdf_text, mesh_dirs), discard_visual=discard_visual
    )
    try:
        spec = mujoco.MjSpec.from_string(text)
    except ValueError as e:
        raise ConfigError(f"MuJoCo rejected the URDF: {e}") from e
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_AUTO
    add_frame_sites(spec, frames)
    add_collision_excludes(spec, excludes)
    return spec
