"""Scene composition with ``mujoco.MjSpec``: a road network's layout drawn as geoms,
scenery, the ego car and optional mocap cars.

Every geom carries its :class:`~mjdrive.semantics.SemanticClass` in
``userdata[0]`` (MJCF ``user``), so segmentation needs no side table and a
written XML file keeps its labels. The static dressing (road, markings,
sidewalks, buildings, trees) is drawn as a few merged meshes (see
:mod:`mjdrive.meshes`); what must collide is also there as primitives in a
hidden geom group. Tyres roll on the ground plane (z = 0) and climb the raised
sidewalks, which are the curbs. Contact bits follow ``assets/vehicles/car.xml``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from mjdrive.kinematic_car import add_kinematic_car
from mjdrive.meshes import MeshBuilder
from mjdrive.paths import CAR_XML, CONE_XML
from mjdrive.roads import Disc, Layout, Rect, RoadNetwork, Strip
from mjdrive.semantics import SemanticClass as C
from mjdrive.vehicle import STATIC_SINK, set_physics_options

EGO_PREFIX = "ego/"
CHASE_CAMERA = "chase"
FRONT_CAMERA = EGO_PREFIX + "front"  # the sensor camera, at the car's camera_mount site
FRONT_CAMERA_FOVY = 90.0  # degrees (MJCF unit); sensors may change model.cam_fovy

# Heights (m) of the painted layers above the ground, far enough apart that a
# 24-bit depth buffer with a 5 cm near plane does not mix them up to ~60 m.
ROAD_TOP = 0.005
MARKING_TOP = 0.012

# Contact bits (see car.xml): bit 1 drivable surfaces, bit 2 solid bodies,
# bit 3 kinematic road users (traffic, pedestrians), which only the ego feels:
# their contacts with each other or with buildings would be wasted work.
SURFACE = dict(contype=1, conaffinity=0)
SOLID = dict(contype=2, conaffinity=2)
KINEMATIC = dict(contype=4, conaffinity=0)
VISUAL = dict(contype=0, conaffinity=0)

# Geom groups: 0 what cameras see, 2 the car's visual details (video only),
# 3 collision-only shapes (hidden; the car's tyres use it too).
COLLISION_GROUP = 3

MATERIALS = {
    "terrain": (0.33, 0.45, 0.28, 1),
    "asphalt": (0.22, 0.22, 0.24, 1),
    "marking": (0.92, 0.92, 0.88, 1),
    "sidewalk": (0.62, 0.60, 0.57, 1),
    "grass": (0.30, 0.50, 0.24, 1),
    "bark": (0.35, 0.25, 0.15, 1),
    "leaves": (0.16, 0.42, 0.16, 1),
    "pole": (0.45, 0.46, 0.48, 1),
    "building0": (0.70, 0.62, 0.52, 1),
    "building1": (0.55, 0.57, 0.62, 1),
    "building2": (0.78, 0.74, 0.66, 1),
    "building3": (0.50, 0.40, 0.36, 1),
}


@dataclass(frozen=True)
class SceneConfig:
    """Scenery choices; ``seed`` fixes the buildings and trees so scenes are reproducible."""

    seed: int = 0
    building_height: tuple[float, float] = (8.0, 30.0)  # m
    tree_spacing: float = 18.0      # m between street trees
    pole_spacing: float = 45.0      # m between street lights on the highway
    parcel_size: float = 22.0       # m, target building footprint edge
    park_fraction: float = 0.2      # share of town parcels left as parks


def build_scene(network: RoadNetwork, config: SceneConfig | None = None,
                with_ego: bool = True) -> mujoco.MjSpec:
    """An ``MjSpec`` of the network's layout and scenery, with the ego car if asked."""
    config = config or SceneConfig()
    rng = np.random.default_rng(config.seed)
    spec = mujoco.MjSpec()
    spec.modelname = network.name
    _set_options(spec, network.layout)
    _add_assets(spec)
    layout = network.layout
    dressing = Dressing()
    _add_ground(spec.worldbody, layout)
    _add_road(dressing, layout)
    _add_markings(dressing, layout)
    _add_raised(spec.worldbody, dressing, layout)
    _add_buildings(spec.worldbody, dressing, layout, config, rng)
    _add_trees(spec.worldbody, dressing, layout, config, rng)
    _add_poles(spec.worldbody, dressing, layout, config)
    _add_signals(spec.worldbody, dressing, network)
    dressing.emit(spec)
    if with_ego:
        add_ego(spec)
    return spec


# --- model-wide settings ----------------------------------------------------------------


def _set_options(spec: mujoco.MjSpec, layout: Layout) -> None:
    set_physics_options(spec.option)  # the car's tuning: dt, integrator, friction cone
    # Fold jointless child bodies (a kinematic car's wheels) into their parent:
    # 7 bodies per traffic car become 1, which halves the physics step with 50 cars.
    spec.compiler.fusestatic = True
    xmin, ymin, xmax, ymax = layout.extent
    # znear/zfar are relative to the model extent; fix the extent so the
    # planes are known in metres: near 5 cm, far 800 m.
    extent = 0.5 * float(np.hypot(xmax - xmin, ymax - ymin))
    spec.stat.extent = extent
    spec.stat.center = [0.5 * (xmin + xmax), 0.5 * (ymin + ymax), 0.0]
    spec.visual.map.znear = 0.05 / extent
    spec.visual.map.zfar = 800.0 / extent
    spec.visual.quality.shadowsize = 4096
    spec.visual.quality.offsamples = 4  # video camera; sensor cameras render without
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.45, 0.45, 0.45]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    spec.visual.global_.offwidth = 1920
    spec.visual.global_.offheight = 1080
    spec.visual.global_.azimuth = 120
    spec.visual.global_.elevation = -35


def _add_assets(spec: mujoco.MjSpec) -> None:
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     rgb1=[0.55, 0.72, 0.92], rgb2=[0.95, 0.97, 1.0], width=256, height=256)
    for name, rgba in MATERIALS.items():
        spec.add_material(name=name, rgba=list(rgba), specular=0.05, shininess=0.1)
    spec.worldbody.add_light(name="sun", type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, castshadow=True,
                             pos=[0, 0, 200], dir=[0.35, 0.25, -1.0],
                             diffuse=[0.75, 0.75, 0.72], specular=[0.1, 0.1, 0.1])


# --- merged visual meshes and hidden collision shapes -------------------------------------


class Dressing:
    """The static visuals of a scene, merged into one mesh per (class, material).

    See :mod:`mjdrive.meshes` for why. Each mesh becomes one visual-only geom
    labelled with its class; shapes that must collide are added separately as
    primitives in the hidden ``COLLISION_GROUP``.
    """

    def __init__(self):
        self.parts: dict[tuple[str, C, str, bool], MeshBuilder] = {}

    def builder(self, name: str, cls: C, material: str, shadow: bool = True) -> MeshBuilder:
        return self.parts.setdefault((name, cls, material, shadow), MeshBuilder())

    def emit(self, spec: mujoco.MjSpec) -> None:
        for (name, cls, material, shadow), builder in self.parts.items():
            verts, faces = builder.arrays()
            if not len(faces):
                continue
            mesh = f"{name}/{material}"
            spec.add_mesh(name=mesh, uservert=verts.ravel().tolist(), userface=faces.ravel().tolist())
            spec.worldbody.add_geom(name=mesh, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh,
                                    material=material, userdata=[float(cls)], group=0,
                                    castshadow=shadow, **VISUAL)


def _box_of(rect: Rect, bottom: float, top: float) -> tuple[list[float], list[float], float]:
    """Centre (3,), half sizes (3,) and yaw of the box over ``rect`` between two heights (m)."""
    return ([rect.x, rect.y, 0.5 * (bottom + top)],
            [0.5 * rect.length, 0.5 * rect.width, 0.5 * (top - bottom)], rect.yaw)


def _collision_box(world, name: str, rect: Rect, bottom: float, top: float, cls: C,
                   contact: dict) -> None:
    centre, half, yaw = _box_of(rect, bottom, top)
    world.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=half, pos=centre,
                   quat=_yaw_quat(yaw), userdata=[float(cls)], group=COLLISION_GROUP, **contact)


def _collision_cylinder(world, name: str, x: float, y: float, radius: float, bottom: float,
                        top: float, cls: C, contact: dict) -> None:
    world.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                   size=[radius, 0.5 * (top - bottom), 0], pos=[x, y, 0.5 * (bottom + top)],
                   userdata=[float(cls)], group=COLLISION_GROUP, **contact)


def _yaw_quat(yaw: float) -> list[float]:
    return [float(np.cos(0.5 * yaw)), 0.0, 0.0, float(np.sin(0.5 * yaw))]


# --- the ground and the road -------------------------------------------------------------


def _add_ground(world, layout: Layout) -> None:
    xmin, ymin, xmax, ymax = layout.extent
    margin = 200.0
    world.add_geom(
        name="ground", type=mujoco.mjtGeom.mjGEOM_PLANE,
        # The third size is the render grid spacing: coarse is cheaper to draw.
        size=[0.5 * (xmax - xmin) + margin, 0.5 * (ymax - ymin) + margin, 50.0],
        pos=[0.5 * (xmin + xmax), 0.5 * (ymin + ymax), 0.0], castshadow=False,
        material="terrain", friction=[1.0, 0.005, 0.0001], userdata=[float(C.TERRAIN)], **SURFACE,
    )


def _rects_of(shape, max_piece: float = 8.0) -> list[Rect]:
    return shape.pieces(max_piece) if isinstance(shape, Strip) else [shape]


def _add_road(dressing: Dressing, layout: Layout) -> None:
    road = dressing.builder("road", C.ROAD, "asphalt", shadow=False)
    for rect in (r for shape in layout.road for r in _rects_of(shape)):
        road.box(*_box_of(rect, 0.0, ROAD_TOP))


def _add_markings(dressing: Dressing, layout: Layout) -> None:
    paint = dressing.builder("markings", C.LANE_MARKING, "marking", shadow=False)

    def stroke(rect: Rect) -> None:
        paint.box(*_box_of(rect, ROAD_TOP, MARKING_TOP))

    for strip in layout.solid_lines:
        for rect in strip.pieces(8.0):
            stroke(rect)
    dash, gap = layout.dash
    for strip in layout.dashed_lines:
        width = strip.left + strip.right
        starts = np.arange(0.5 * gap, strip.path.length - dash, dash + gap)
        mids = starts + 0.5 * dash
        for (x, y), h in zip(strip.path.frame_at(mids, np.zeros(len(mids))), strip.path.heading(mids)):
            stroke(Rect(float(x), float(y), float(h), dash, width))
    for walk in layout.crosswalks:
        _paint_zebra(walk, stroke)


def _paint_zebra(walk: Rect, stroke, stripe: float = 0.5, gap: float = 0.6) -> None:
    """Zebra stripes: bars along the street's direction, repeated across its width."""
    count = int((walk.width + gap) // (stripe + gap))
    offsets = (np.arange(count) - 0.5 * (count - 1)) * (stripe + gap)
    nx, ny = -np.sin(walk.yaw), np.cos(walk.yaw)
    for off in offsets:
        stroke(Rect(walk.x + off * nx, walk.y + off * ny, walk.yaw, walk.length, stripe))


def _add_raised(world, dressing: Dressing, layout: Layout) -> None:
    """Sidewalk platforms: the curbs that tyres climb and bodies hit."""
    visual = dressing.builder("sidewalks", C.SIDEWALK, "sidewalk", shadow=False)
    top = layout.curb_height
    for i, shape in enumerate(layout.raised):
        name = f"sidewalk/{i}"
        if isinstance(shape, Disc):
            _collision_cylinder(world, name, shape.x, shape.y, shape.radius, 0.0, top, C.SIDEWALK, SURFACE)
            visual.cylinder([shape.x, shape.y, 0.5 * top], shape.radius, 0.5 * top, sides=32)
        else:
            _collision_box(world, name, shape, 0.0, top, C.SIDEWALK, SURFACE)
            visual.box(*_box_of(shape, 0.0, top))


# --- scenery ------------------------------------------------------------------------------


def _parcels(lot: Rect, size: float) -> list[Rect]:
    """Split a lot into a grid of parcels about ``size`` m across, 2 m apart."""
    nx = max(1, int(round(lot.length / size)))
    ny = max(1, int(round(lot.width / size)))
    px, py = lot.length / nx, lot.width / ny
    c, s = np.cos(lot.yaw), np.sin(lot.yaw)
    parcels = []
    for i in range(nx):
        for j in range(ny):
            u = -0.5 * lot.length + (i + 0.5) * px
            v = -0.5 * lot.width + (j + 0.5) * py
            parcels.append(Rect(lot.x + c * u - s * v, lot.y + s * u + c * v, lot.yaw, px - 2.0, py - 2.0))
    return parcels


def _add_buildings(world, dressing: Dressing, layout: Layout, config: SceneConfig,
                   rng: np.random.Generator) -> None:
    top = layout.curb_height
    parks = dressing.builder("parks", C.VEGETATION, "grass", shadow=False)
    for i, parcel in enumerate(p for lot in layout.lots for p in _parcels(lot, config.parcel_size)):
        if rng.random() < config.park_fraction:
            parks.box(*_box_of(parcel, top, top + 0.02))
        else:
            height = rng.uniform(*config.building_height)
            material = f"building{rng.integers(4)}"
            dressing.builder("buildings", C.BUILDING, material).box(*_box_of(parcel, top, top + height))
            _collision_box(world, f"building/{i}", parcel, top, top + height, C.BUILDING, SOLID)


def _tree_spots(layout: Layout, config: SceneConfig, rng) -> np.ndarray:
    """Tree positions (K, 2): along town sidewalks, or scattered on highway verges."""
    spots = []
    for lot in layout.lots:  # town: a row inside each sidewalk, facing the street
        inset = 0.5 * layout.sidewalk_width + 1.0  # lots start sidewalk + 1 m from the curb
        for side in range(4):
            yaw = lot.yaw + 0.5 * np.pi * side
            along = lot.length if side % 2 == 0 else lot.width
            across = lot.width if side % 2 == 0 else lot.length
            ts = np.arange(-0.5 * along + 5.0, 0.5 * along - 5.0, config.tree_spacing)
            c, s = np.cos(yaw), np.sin(yaw)
            # edge of the lot on this side, pushed out to the sidewalk's middle
            off = -(0.5 * across + inset)
            for t in ts:
                spots.append((lot.x + c * t - s * off, lot.y + s * t + c * off))
    for strip in layout.roadside:  # highway: jittered rows on both verges
        s = np.arange(10.0, strip.path.length, config.tree_spacing * 1.5)
        d = rng.uniform(-0.8, 0.8, len(s)) * 0.5 * (strip.left + strip.right)
        spots += [tuple(p) for p in strip.path.frame_at(s, d)]
    return np.array(spots, dtype=float).reshape(-1, 2)


def _add_trees(world, dressing: Dressing, layout: Layout, config: SceneConfig, rng) -> None:
    base = layout.curb_height if layout.lots else 0.0
    trunks = dressing.builder("trees", C.VEGETATION, "bark")
    crowns = dressing.builder("trees", C.VEGETATION, "leaves")
    for i, (x, y) in enumerate(_tree_spots(layout, config, rng)):
        height = rng.uniform(3.0, 5.0)
        trunks.cylinder([x, y, base + 0.5 * height], 0.15, 0.5 * height, sides=6)
        crowns.sphere([x, y, base + height + 0.8], rng.uniform(1.4, 2.2))
        _collision_cylinder(world, f"tree/{i}/trunk", x, y, 0.15, base, base + height, C.VEGETATION, SOLID)


def _add_poles(world, dressing: Dressing, layout: Layout, config: SceneConfig) -> None:
    """Street lights on highway shoulders (the town's sidewalks have trees instead)."""
    poles = dressing.builder("poles", C.POLE, "pole")
    count = 0
    for strip in layout.road:
        if not isinstance(strip, Strip) or layout.lots:
            continue
        s = np.arange(20.0, strip.path.length, config.pole_spacing)
        for d in (strip.left + 1.0, -strip.right - 1.0):
            for x, y in strip.path.frame_at(s, np.full(len(s), d)):
                poles.cylinder([x, y, 4.0], 0.1, 4.0, sides=6)
                _collision_cylinder(world, f"pole/{count}", x, y, 0.1, 0.0, 8.0, C.POLE, SOLID)
                count += 1


# Lamp colours of a traffic light by state (red, yellow, green): RGBA.
SIGNAL_RGBA = ((0.95, 0.1, 0.05, 1.0), (1.0, 0.75, 0.05, 1.0), (0.1, 0.9, 0.25, 1.0))
SIGNAL_HEIGHT = 3.2  # m, the lamp's centre


def signal_geom(index: int) -> str:
    """Name of the lamp geom of signalised approach ``index`` (the order of mjdrive.traffic.Signals)."""
    return f"signal/{index}"


def _add_signals(world, dressing: Dressing, network: RoadNetwork) -> None:
    """A pole and a lamp beside each approach of every junction with three or more arms.

    Approaches are numbered over all junctions, as ``Signals`` numbers them; a
    lamp's colour (geom_rgba) is what the world shows of that approach's light.
    """
    poles = dressing.builder("signal_poles", C.POLE, "pole")
    index = 0
    for junction in network.junctions:
        for approach in junction.approaches:
            if junction.signalised:
                x, y = approach.signal
                base = network.layout.curb_height
                poles.cylinder([x, y, base + 0.5 * SIGNAL_HEIGHT], 0.08, 0.5 * SIGNAL_HEIGHT, sides=6)
                world.add_geom(name=signal_geom(index), type=mujoco.mjtGeom.mjGEOM_SPHERE,
                               size=[0.3, 0, 0], pos=[x, y, base + SIGNAL_HEIGHT + 0.3],
                               rgba=list(SIGNAL_RGBA[0]), userdata=[float(C.TRAFFIC_LIGHT)], **VISUAL)
            index += 1


# --- cars and pedestrians --------------------------------------------------------------------


def add_ego(spec: mujoco.MjSpec, pose=(0.0, 0.0, 0.0)) -> None:
    """Attach the car asset as the ego: free joint, EGO class, chase camera."""
    car = mujoco.MjSpec.from_file(str(CAR_XML))
    frame = spec.worldbody.add_frame(pos=[pose[0], pose[1], 0.0], quat=_yaw_quat(pose[2]))
    spec.attach(car, frame=frame, prefix=EGO_PREFIX)
    chassis = spec.body(EGO_PREFIX + "chassis")
    chassis.add_freejoint(name=EGO_PREFIX + "root")
    for geom in chassis.find_all(mujoco.mjtObj.mjOBJ_GEOM):
        geom.userdata = [float(C.EGO)]
        if geom.contype & SOLID["contype"]:
            geom.conaffinity |= KINEMATIC["contype"]  # the ego feels traffic
    chassis.add_camera(name=CHASE_CAMERA, pos=[-8.0, 0.0, 3.2], fovy=55.0,
                       xyaxes=[0, -1, 0, 0.26, 0, 0.97])
    mount = spec.site(EGO_PREFIX + "camera_mount")
    chassis.add_camera(name=FRONT_CAMERA, pos=list(mount.pos), fovy=FRONT_CAMERA_FOVY,
                       xyaxes=[0, -1, 0, 0, 0, 1])  # looking straight ahead along +x


# Where a kinematic car waits until it is placed: under the ground, out of
# sight and out of reach (they do not collide with each other).
PARKED = (0.0, 0.0, -50.0)


def add_mocap_car(spec: mujoco.MjSpec, name: str, pose=None, paint: int = 0) -> None:
    """A kinematic car ``{name}/chassis`` moved through ``data.mocap_pos``/``mocap_quat``.

    It has no degrees of freedom and one geom, a mesh of the asset's look that
    is also its collision shape (see :mod:`mjdrive.kinematic_car`); it collides
    with the ego only (bit 3), not with the ground, buildings or other
    kinematic cars. ``pose``
    is [x, y, yaw]; without one the car waits at ``PARKED``, which is also
    where ``mj_resetData`` puts it back.
    """
    body = add_kinematic_car(spec, name, PARKED if pose is None else (pose[0], pose[1], 0.0),
                             KINEMATIC, paint)
    if pose is not None:
        body.quat = _yaw_quat(pose[2])


def add_pedestrian(spec: mujoco.MjSpec, name: str) -> None:
    """A kinematic walker ``{name}/body``: a 1.75 m capsule with a head, class PEDESTRIAN.

    Like kinematic cars it waits at ``PARKED`` until placed and collides with the ego only.
    """
    body = spec.worldbody.add_body(name=f"{name}/body", mocap=True, pos=list(PARKED))
    label = [float(C.PEDESTRIAN)]
    body.add_geom(name=f"{name}/torso", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.2, 0.5, 0],
                  pos=[0, 0, 0.85], rgba=[0.25, 0.3, 0.55, 1], userdata=label, **KINEMATIC)
    body.add_geom(name=f"{name}/head", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.12, 0, 0],
                  pos=[0, 0, 1.63], rgba=[0.85, 0.68, 0.55, 1], userdata=label, **VISUAL)


def add_cone(spec: mujoco.MjSpec, name: str) -> None:
    """A traffic cone (``assets/props/cone.xml``) on a mocap body ``{name}/body``.

    Like kinematic cars it waits at ``PARKED`` until placed and collides with the ego only.
    """
    cone = mujoco.MjSpec.from_file(str(CONE_XML))
    body = spec.worldbody.add_body(name=f"{name}/body", mocap=True, pos=list(PARKED))
    spec.attach(cone, frame=body.add_frame(), prefix=f"{name}/")


def add_home_keyframe(spec: mujoco.MjSpec) -> None:
    """Add keyframe ``home``: the ego at rest where the spec puts it, its tyres
    ``STATIC_SINK`` into the ground so it neither drops nor bounces; every other
    joint at ``qpos0``, velocities and controls zero (no throttle, no brake).

    Compiles ``spec`` once to learn ``nq`` and where the ego's free joint sits.
    """
    model = spec.compile()
    qpos = model.qpos0.copy()
    qpos[model.jnt_qposadr[model.joint(EGO_PREFIX + "root").id] + 2] -= STATIC_SINK
    spec.add_key(name="home", qpos=qpos.tolist())


def scene_xml(name: str, config: SceneConfig | None = None) -> str:
    """The standalone MJCF text of a named scene ('town' or 'highway') with the ego
    and its ``home`` keyframe (:func:`add_home_keyframe`)."""
    from mjdrive.roads import make_network  # local: roads' registry is only needed here

    spec = build_scene(make_network(name), config)
    add_home_keyframe(spec)
    return spec.to_xml()
