"""URDF composition: prefix names, graft a tree onto a link, fix inertias, add a world root.

Descriptions are composed as URDF text (not as MuJoCo or pinocchio objects) so that pinocchio and
MuJoCo read one document and therefore identical kinematics and inertias. The composed URDF has a
root link ``world`` and a fixed joint ``<base>_world_joint`` to each base; MuJoCo maps a root link
named ``world`` onto its worldbody and pinocchio fixes the root link to its universe, so both put
each base at the same pose.
"""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from importlib import util as importlib_util
from pathlib import Path

import numpy as np
import pinocchio as pin

from ambidex.errors import ConfigError

WORLD_LINK = "world"


def example_robot_data_dir() -> Path:
    """The example-robot-data share directory (it holds ``robots/<name>_description``).

    The PyPI wheel installs it under ``site-packages/cmeel.prefix/share/example-robot-data``
    (found through the ``cmeel`` package beside it); a system install under
    ``<prefix>/share/example-robot-data``.

    Raises:
        ConfigError: example-robot-data is not installed.
    """
    candidates: list[Path] = []
    spec = importlib_util.find_spec("cmeel")
    if spec is not None and spec.origin is not None:
        site = Path(spec.origin).resolve().parent.parent
        candidates.append(site / "cmeel.prefix" / "share" / "example-robot-data")
    candidates.append(Path(sys.prefix) / "share" / "example-robot-data")
    for path in candidates:
        if (path / "robots").is_dir():
            return path
    raise ConfigError(
        "example-robot-data share directory not found (looked in "
        f"{[str(c) for c in candidates]}); install it with `pip install example-robot-data`"
    )


def parse(urdf_text: str) -> ET.Element:
    """Parse URDF text into its ``<robot>`` element.

    Raises:
        ConfigError: not XML, or the root element is not ``<robot>``.
    """
    try:
        root = ET.fromstring(urdf_text)
    except ET.ParseError as e:
        raise ConfigError(f"URDF does not parse: {e}") from e
    if root.tag != "robot":
        raise ConfigError(f"URDF root element is <{root.tag}>, expected <robot>")
    return root


def to_text(robot: ET.Element) -> str:
    """Serialise a ``<robot>`` element."""
    return ET.tostring(robot, encoding="unicode")


def _joint_link(joint: ET.Element, tag: str) -> str:
    ref = joint.find(tag)
    if ref is None or ref.get("link") is None:
        raise ConfigError(f"joint {joint.get('name')!r} has no <{tag} link=...>")
    return str(ref.get("link"))


def root_link(robot: ET.Element) -> str:
    """The single link that is no joint's child.

    Raises:
        ConfigError: zero or several root links.
    """
    children = {_joint_link(j, "child") for j in robot.findall("joint")}
    roots = [link.get("name") for link in robot.findall("link") if link.get("name") not in children]
    if len(roots) != 1:
        raise ConfigError(f"URDF {robot.get('name')!r} must have one root link, found {roots}")
    return str(roots[0])


def prefix_names(robot: ET.Element, prefix: str) -> ET.Element:
    """Prefix every link, joint and material name (and the references to them), in place."""
    for link in robot.findall("link"):
        link.set("name", prefix + str(link.get("name")))
    for joint in robot.findall("joint"):
        joint.set("name", prefix + str(joint.get("name")))
        for tag in ("parent", "child"):
            ref = joint.find(tag)
            if ref is not None:
                ref.set("link", prefix + str(ref.get("link")))
        mimic = joint.find("mimic")
        if mimic is not None:
            mimic.set("joint", prefix + str(mimic.get("joint")))
    for material in robot.iter("material"):
        if material.get("name"):
            material.set("name", prefix + str(material.get("name")))
    return robot


def remove_links(robot: ET.Element, links: Iterable[str]) -> ET.Element:
    """Remove the named links and every joint whose parent or child is one of them, in place."""
    drop = set(links)
    names = {str(link.get("name")) for link in robot.findall("link")}
    missing = drop - names
    if missing:
        raise ConfigError(
            f"cannot remove unknown links {sorted(missing)}; links are {sorted(names)}"
        )
    for link in robot.findall("link"):
        if link.get("name") in drop:
            robot.remove(link)
    for joint in robot.findall("joint"):
        ends = {_joint_link(joint, "parent"), _joint_link(joint, "child")}
        if ends & drop:
            robot.remove(joint)
    return robot


def origin_element(T: np.ndarray) -> ET.Element:
    """A URDF ``<origin xyz rpy>`` for a 4x4 pose (rpy: fixed-axis X-Y-Z, R = Rz Ry Rx)."""
    T = np.asarray(T, dtype=float)
    rpy = pin.rpy.matrixToRpy(T[:3, :3])
    return ET.Element(
        "origin",
        {
            "xyz": " ".join(repr(float(v)) for v in T[:3, 3]),
            "rpy": " ".join(repr(float(v)) for v in rpy),
        },
    )


def fixed_joint(name: str, parent: str, child: str, T_parent_child: np.ndarray) -> ET.Element:
    """A URDF fixed joint placing ``child`` at ``T_parent_child`` in ``parent``."""
    joint = ET.Element("joint", {"name": name, "type": "fixed"})
    joint.append(origin_element(T_parent_child))
    ET.SubElement(joint, "parent", {"link": parent})
    ET.SubElement(joint, "child", {"link": child})
    return joint


def attach(
    parent: ET.Element,
    child: ET.Element,
    parent_link: str,
    T_link_child: np.ndarray,
    joint_name: str,
) -> ET.Element:
    """Graft ``child``'s tree onto ``parent``'s link ``parent_link`` with a fixed joint, in place.

    Raises:
        ConfigError: ``parent_link`` missing, or a link/joint name occurs in both trees.
    """
    links = {str(link.get("name")) for link in parent.findall("link")}
    if parent_link not in links:
        raise ConfigError(
            f"cannot attach to unknown link {parent_link!r}; links are {sorted(links)}"
        )
    names = links | {str(j.get("name")) for j in parent.findall("joint")} | {joint_name}
    clash = names & (
        {str(e.get("name")) for e in child.findall("link")}
        | {str(e.get("name")) for e in child.findall("joint")}
    )
    if clash:
        raise ConfigError(f"names occur in both trees: {sorted(clash)}; prefix one of them")
    child_root = root_link(child)
    for element in child:
        if element.tag != "mujoco":
            parent.append(element)
    parent.append(fixed_joint(joint_name, parent_link, child_root, T_link_child))
    return parent


def on_world(name: str, parts: Sequence[tuple[ET.Element, np.ndarray]]) -> ET.Element:
    """One ``<robot>`` with a ``world`` root link and each part's root fixed at its pose.

    Args:
        name: the composed robot's name.
        parts: (robot element with unique, already-prefixed names, T_world_base 4x4).
    """
    robot = ET.Element("robot", {"name": name})
    ET.SubElement(robot, "link", {"name": WORLD_LINK})
    for part, T_world_base in parts:
        attach(robot, part, WORLD_LINK, T_world_base, f"{root_link(part)}_world_joint")
    return robot


def link_inertia(link: ET.Element) -> np.ndarray | None:
    """The 3x3 inertia matrix of a link [kg m^2], or None without ``<inertial>``."""
    el = link.find("inertial/inertia")
    if el is None:
        return None

    def g(key: str) -> float:
        return float(el.get(key, "0"))

    return np.array(
        [
            [g("ixx"), g("ixy"), g("ixz")],
            [g("ixy"), g("iyy"), g("iyz")],
            [g("ixz"), g("iyz"), g("izz")],
        ]
    )


def balance_inertias(robot: ET.Element, margin: float = 1e-3) -> list[str]:
    """Make every positive-mass link's inertia physical (the triangle inequality), in place.

    MuJoCo rejects principal moments with ``l1 + l2 < l3``; instead of letting MuJoCo's
    ``balanceinertia`` change them behind pinocchio's back, the two smaller principal moments of a
    violating link are raised (same principal axes) until ``l1 + l2 = (1 + margin) l3``, and the
    URDF is rewritten, so both engines read the corrected numbers.

    Returns:
        The names of the links whose inertia changed.
    """
    changed: list[str] = []
    for link in robot.findall("link"):
        inertia = link_inertia(link)
        mass = link.find("inertial/mass")
        if inertia is None or mass is None or float(mass.get("value", "0")) <= 0:
            continue
        w, V = np.linalg.eigh(inertia)
        if w[0] > 0 and w[0] + w[1] >= w[2]:
            continue
        w = np.maximum(w, 1e-12)
        w[:2] += max((1.0 + margin) * w[2] - (w[0] + w[1]), 0.0) / 2.0
        I_new = V @ np.diag(w) @ V.T
        el = link.find("inertial/inertia")
        if el is None:
            continue
        for key, (r, c) in {
            "ixx": (0, 0),
            "iyy": (1, 1),
            "izz": (2, 2),
            "ixy": (0, 1),
            "ixz": (0, 2),
            "iyz": (1, 2),
        }.items():
            el.set(key, repr(float(I_new[r, c])))
        changed.append(str(link.get("name")))
    return changed


def set_joint_dynamics(
    robot: ET.Element, joints: Iterable[str], damping: float, friction: float
) -> None:
    """Set ``<dynamics damping friction>`` of the named joints, in place (units N m s/rad, N m)."""
    by_name = {str(j.get("name")): j for j in robot.findall("joint")}
    for name in joints:
        joint = by_name.get(name)
        if joint is None:
            raise ConfigError(f"unknown joint {name!r}; joints are {sorted(by_name)}")
        dyn = joint.find("dynamics")
        if dyn is None:
            dyn = ET.SubElement(joint, "dynamics")
        dyn.attrib = {"damping": repr(float(damping)), "friction": repr(float(friction))}


def pose(
    xyz: Sequence[float] = (0.0, 0.0, 0.0), rpy: Sequence[float] = (0.0, 0.0, 0.0)
) -> np.ndarray:
    """A 4x4 pose from a translation [m] and fixed-axis roll-pitch-yaw [rad]."""
    T = np.eye(4)
    T[:3, :3] = pin.rpy.rpyToMatrix(*map(float, rpy))
    T[:3, 3] = xyz
    return T
