"""Free box bodies of the scenes: plain, or with AprilTag decals placed as a ``BoxTagLayout`` says.

Each tagged face gets one visual-only decal: a flat quad mesh with the face texture of
``skills.perception.tag_layout.face_texture``, laid ``DECAL_OFFSET_M`` outside the face, so a
rendered tag sits where ``BoxTagLayout.T_box_tag`` puts it (to the offset, well below 1 mm).
The collision and inertia come from the box geom alone.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from skills.perception.tag_layout import BoxTagLayout, T_box_face, face_size_m, face_texture

DECAL_OFFSET_M = 2e-4
"""How far each decal floats outside its face [m] (keeps it in front of the box in depth)."""

TEXTURE_PX_PER_M = 2500.0
"""Texture resolution of the decals [px/m]; 8 cm tags get 200 px."""


def _mat_to_quat(R: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R, dtype=float).reshape(9))
    return quat


def add_free_box(
    spec: mujoco.MjSpec,
    name: str,
    extents_m: np.ndarray | Sequence[float],
    mass_kg: float,
    friction: Sequence[float] = (1.0, 0.005, 0.0001),
    pos: Sequence[float] = (0.0, 0.0, 0.0),
    quat: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
    rgba: Sequence[float] = (0.85, 0.75, 0.55, 1.0),
) -> mujoco.MjsBody:
    """Add a free body ``name`` holding one box geom ``name``; return the body.

    Args:
        spec: the model spec to add to.
        name: body, free joint (``<name>_free``) and box geom name.
        extents_m: full edge lengths along the body axes [m], shape (3,).
        mass_kg: box mass [kg] (uniform density).
        friction: MuJoCo geom friction (sliding, torsional, rolling).
        pos: initial body position in the world [m].
        quat: initial body orientation (w, x, y, z).
        rgba: colour of the box.
    """
    body = spec.worldbody.add_body(name=name, pos=list(pos), quat=list(quat))
    body.add_freejoint(name=f"{name}_free")
    body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=(np.asarray(extents_m, dtype=float) / 2).tolist(),
        mass=mass_kg,
        friction=list(friction),
        rgba=list(rgba),
    )
    return body


def add_tagged_box(
    spec: mujoco.MjSpec,
    name: str,
    layout: BoxTagLayout,
    mass_kg: float,
    friction: Sequence[float] = (1.0, 0.005, 0.0001),
    pos: Sequence[float] = (0.0, 0.0, 0.0),
    quat: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
    rgba: Sequence[float] = (0.85, 0.75, 0.55, 1.0),
) -> None:
    """Add a free box body ``name`` with a box geom ``name`` and one tag decal per tagged face.

    The body frame is the layout's box frame (centre of the box, axes along its edges). The
    arguments after ``layout`` are those of :func:`add_free_box`; ``rgba`` colours the box
    where no decal covers it.
    """
    ext = np.asarray(layout.extents_m, dtype=float)
    body = add_free_box(spec, name, ext, mass_kg, friction, pos, quat, rgba)
    for face in layout.faces():
        tag = f"{name}_tags{face.replace('+', 'p').replace('-', 'n')}"
        img = face_texture(layout, face, TEXTURE_PX_PER_M)
        tex = spec.add_texture(
            name=tag,
            type=mujoco.mjtTexture.mjTEXTURE_2D,
            width=img.shape[1],
            height=img.shape[0],
            nchannel=3,
        )
        # MuJoCo's texture row 0 sits at texture coordinate v = 0: flip so the image reads upright.
        tex.data = np.ascontiguousarray(img[::-1]).tobytes()
        mat = spec.add_material(name=tag, rgba=[1.0, 1.0, 1.0, 1.0], specular=0.0, shininess=0.0)
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tag
        w, h = face_size_m(ext, face)
        mesh = spec.add_mesh(name=tag)
        mesh.uservert = [-w / 2, -h / 2, 0, w / 2, -h / 2, 0, w / 2, h / 2, 0, -w / 2, h / 2, 0]
        mesh.usertexcoord = [0, 0, 1, 0, 1, 1, 0, 1]
        mesh.userface = [0, 1, 2, 0, 2, 3]
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
        T = T_box_face(ext, face)
        body.add_geom(
            name=tag,
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=tag,
            material=tag,
            pos=(T[:3, 3] + T[:3, 2] * DECAL_OFFSET_M).tolist(),
            quat=_mat_to_quat(T[:3, :3]).tolist(),
            contype=0,
            conaffinity=0,
            mass=0.0,
            density=0.0,
        )
