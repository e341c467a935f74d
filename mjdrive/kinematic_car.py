"""Kinematic (mocap) cars: the car asset's look in one textured mesh, its body in a few boxes.

Traffic cars are moved by writing ``data.mocap_pos``; they need no joints, and
every geom they carry costs physics time each step (MuJoCo computes each
geom's world pose and bounding box per step, whether it collides or not):
80 cars with the asset's 21 geoms each cost 2.5 times the step of the same
cars with 4, and 4 geoms cost 12 % more than 1. Each kinematic car is
therefore one body with one geom: a mesh made from the asset's visible
geoms, coloured through a tiny texture atlas (one texel per material colour;
the paint texel differs between the paint variants), which is also its
collision shape (its convex hull), with the kinematic contact bits (it
touches the ego only).

The shapes are read from ``assets/vehicles/car.xml``, so the traffic looks
like the ego whatever the asset becomes.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from mjdrive.meshes import MeshBuilder
from mjdrive.paths import CAR_XML
from mjdrive.semantics import SemanticClass

MESH = "kinematic_car"

# Paint of kinematic cars, cycled (the ego keeps the asset's red).
PAINTS = ((0.85, 0.85, 0.88, 1), (0.15, 0.2, 0.45, 1), (0.1, 0.1, 0.1, 1), (0.55, 0.58, 0.6, 1),
          (0.2, 0.45, 0.3, 1), (0.9, 0.75, 0.2, 1), (0.35, 0.55, 0.8, 1), (0.45, 0.15, 0.15, 1))

_VISIBLE_GROUPS = (0, 2)


@functools.lru_cache(maxsize=None)
def _asset_shapes(xml=CAR_XML):
    """The asset's visible geoms at its rest pose, as a list of (type, size (3,),
    position (3,), rotation (3, 3), material name), and its material colours by name."""
    model = mujoco.MjModel.from_xml_path(str(xml))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    visible = []
    for g in range(model.ngeom):
        material = model.material(model.geom_matid[g]).name if model.geom_matid[g] >= 0 else ""
        shape = (int(model.geom_type[g]), model.geom_size[g].copy(), data.geom_xpos[g].copy(),
                 data.geom_xmat[g].reshape(3, 3).copy(), material)
        if model.geom_group[g] in _VISIBLE_GROUPS and model.geom_rgba[g, 3] > 0:
            visible.append(shape)
    colours = {model.material(i).name: model.mat_rgba[i].copy() for i in range(model.nmat)}
    return visible, colours


class KinematicCarLook:
    """The shared mesh, atlas textures and materials of kinematic cars in one spec.

    Made once per spec by :func:`add_kinematic_car` (it looks for its mesh).
    """

    def __init__(self, spec: mujoco.MjSpec):
        visible, colours = _asset_shapes()
        names = ["paint"] + sorted(n for n in colours if n != "paint")
        slot = {name: i for i, name in enumerate(names)}
        mesh = MeshBuilder()
        for geom_type, size, pos, rot, material in visible:
            uv = ((slot.get(material, 0) + 0.5) / len(names), 0.5)
            if geom_type == mujoco.mjtGeom.mjGEOM_BOX:
                mesh.box(pos, size, rotation=rot, uv=uv)
            elif geom_type == mujoco.mjtGeom.mjGEOM_CYLINDER:
                mesh.cylinder(pos, size[0], size[1], sides=12, rotation=rot, uv=uv)
        verts, faces = mesh.arrays()
        spec.add_mesh(name=MESH, uservert=verts.ravel().tolist(), userface=faces.ravel().tolist(),
                      usertexcoord=mesh.texcoords().ravel().tolist())
        base = np.array([colours.get(n, (1, 1, 1, 1))[:3] for n in names])
        for k, paint in enumerate(PAINTS):
            texels = base.copy()
            texels[0] = paint[:3]
            texture = spec.add_texture(name=f"{MESH}/atlas{k}", type=mujoco.mjtTexture.mjTEXTURE_2D,
                                       width=len(names), height=1, nchannel=3)
            texture.data = bytes((255 * np.clip(texels, 0, 1)).astype(np.uint8).ravel())
            material = spec.add_material(name=f"{MESH}/paint{k}", specular=0.4, shininess=0.5)
            material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = texture.name


def add_kinematic_car(spec: mujoco.MjSpec, name: str, position, contact: dict,
                      paint: int = 0) -> mujoco.MjsBody:
    """A mocap body ``{name}/chassis`` at ``position`` (3,) with one geom: the car's look.

    The same mesh is its collision shape (MuJoCo collides a mesh as its convex
    hull: the outline of body, cabin and wheels), with the
    contype/conaffinity of ``contact``. Labelled VEHICLE.
    """
    if spec.mesh(MESH) is None:
        KinematicCarLook(spec)
    body = spec.worldbody.add_body(name=f"{name}/chassis", mocap=True, pos=list(position))
    body.add_geom(name=f"{name}/look", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=MESH,
                  material=f"{MESH}/paint{paint % len(PAINTS)}", group=0,
                  userdata=[float(SemanticClass.VEHICLE)], **contact)
    return body
