"""URDF loader and composition: mesh paths, MuJoCo extension, sites, inertia balancing, names."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest

from ambidex.errors import ConfigError
from drivers.descriptions.allegro import allegro_hand, arm_hand
from drivers.descriptions.compose import (
    attach,
    balance_inertias,
    link_inertia,
    parse,
    pose,
    prefix_names,
    root_link,
)
from drivers.descriptions.panda import TIP_RADIUS_M, dual_panda, panda_urdf_path, tip_inertia
from drivers.mujoco.urdf_loader import (
    add_frame_sites,
    example_robot_data_dir,
    resolve_mesh_paths,
    urdf_to_mjspec,
)
from skills.kinematics.model import FrameSpec


def test_package_uris_become_existing_absolute_stl_files_and_dae_visuals_are_dropped() -> None:
    text = resolve_mesh_paths(panda_urdf_path().read_text())
    files = [m.get("filename", "") for m in ET.fromstring(text).iter("mesh")]
    assert len(files) == 9  # one collision mesh per link0..7 and the hand
    for f in files:
        assert Path(f).is_absolute() and Path(f).is_file() and f.endswith(".stl")
    assert "package://" not in text and ".dae" not in text


def test_example_robot_data_dir_holds_the_robots() -> None:
    assert (example_robot_data_dir() / "robots" / "panda_description" / "urdf").is_dir()


def test_missing_mesh_is_a_config_error_naming_the_uri() -> None:
    urdf = (
        '<robot name="r"><link name="a"><collision><geometry>'
        '<mesh filename="package://nowhere/x.stl"/></geometry></collision></link></robot>'
    )
    with pytest.raises(ConfigError, match=r"nowhere/x\.stl"):
        resolve_mesh_paths(urdf)


def test_fixed_joint_links_stay_named_bodies_in_mujoco() -> None:
    desc = dual_panda()
    model = urdf_to_mjspec(desc.urdf, desc.mesh_dirs, desc.frames).compile()
    bodies = {model.body(i).name for i in range(model.nbody)}
    assert {"left_panda_link8", "left_tip_link", "right_tip_link", "right_panda_link0"} <= bodies
    # the world root link is MuJoCo's worldbody: bases hang directly on it, 1.3 m apart
    assert model.body("left_panda_link0").parentid == 0
    np.testing.assert_allclose(
        model.body_pos[model.body("left_panda_link0").id]
        - model.body_pos[model.body("right_panda_link0").id],
        [0.0, 1.3, 0.0],
    )
    # the soft tip: a sphere geom of the tip radius on the tip body, with the computed inertia
    tip = model.body("left_tip_link").id
    radii = [
        model.geom_size[g][0]
        for g in range(model.ngeom)
        if model.geom_bodyid[g] == tip and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE
    ]
    assert radii == [pytest.approx(TIP_RADIUS_M)]
    m, com, inertia = tip_inertia()
    assert model.body_mass[tip] == pytest.approx(m)
    np.testing.assert_allclose(model.body_ipos[tip], com, atol=1e-12)
    np.testing.assert_allclose(
        np.sort(model.body_inertia[tip]), np.sort(np.diag(inertia)), rtol=1e-9
    )


def test_frame_site_on_a_missing_body_is_a_config_error_listing_bodies() -> None:
    spec = urdf_to_mjspec(dual_panda().urdf)
    with pytest.raises(ConfigError, match=r"no body 'hand'.*left_panda_link0"):
        add_frame_sites(spec, [FrameSpec("x", "hand", np.eye(4))])


def test_allegro_inertias_are_balanced_in_the_urdf_so_mujoco_needs_no_fix() -> None:
    raw = parse(
        (
            example_robot_data_dir()
            / "robots/allegro_hand_description/urdf/allegro_right_hand.urdf"
        ).read_text()
    )
    changed = balance_inertias(raw)
    assert changed == ["link_3.0", "link_7.0", "link_11.0", "link_15.0"]
    for link in allegro_hand().findall("link"):
        inertia = link_inertia(link)
        if inertia is None:
            continue
        w = np.sort(np.linalg.eigvalsh(inertia))
        assert w[0] > 0 and w[0] + w[1] >= w[2]


def test_composed_names_are_prefixed_and_unique() -> None:
    desc = arm_hand()
    robot = parse(desc.urdf)
    names = [e.get("name") for e in robot.findall("link")] + [
        e.get("name") for e in robot.findall("joint")
    ]
    assert len(names) == len(set(names))
    assert root_link(robot) == "world"
    assert desc.hands["hand"][0] == "allegro_joint_0.0"
    assert set(desc.q_home) == set(desc.arms["arm"]) | set(desc.hands["hand"])


def test_attach_refuses_name_clashes() -> None:
    a = prefix_names(parse(panda_urdf_path().read_text()), "a_")
    b = prefix_names(parse(panda_urdf_path().read_text()), "a_")
    with pytest.raises(ConfigError, match="names occur in both trees"):
        attach(a, b, "a_panda_link8", pose(), "mount")


def test_home_pose_lies_within_joint_limits() -> None:
    for desc in (dual_panda(), arm_hand()):
        model = desc.robot_model()
        q = np.array([desc.q_home[n] for n in model.joint_names])
        assert np.all(q >= model.q_min) and np.all(q <= model.q_max), desc.name


def test_collision_exclude_naming_an_unknown_body_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="unknown body 'nope'"):
        urdf_to_mjspec(dual_panda().urdf, excludes=[("left_panda_link0", "nope")])


def test_link_with_collision_but_no_inertial_is_rejected() -> None:
    urdf = (
        '<robot name="r"><link name="a"><collision><geometry><box size="1 1 1"/></geometry>'
        "</collision></link></robot>"
    )
    with pytest.raises(ConfigError, match=r"links \['a'\] have collision geometry but no"):
        urdf_to_mjspec(urdf)


def test_scene_objects_may_take_their_mass_from_geoms() -> None:
    spec = urdf_to_mjspec(dual_panda().urdf)
    body = spec.worldbody.add_body(name="box", pos=[0.6, 0.0, 0.2])
    body.add_freejoint()
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.2, 0.2, 0.15], mass=0.78)
    assert spec.compile().body("box").mass[0] == pytest.approx(0.78)
