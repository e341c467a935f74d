"""Scene composition: labels, contact bits, render planes, drawn = computed geometry."""

import mujoco
import numpy as np
import pytest

import mjdrive  # noqa: F401
from mjdrive.paths import SCENES_DIR
from mjdrive.roads import make_network
from mjdrive.scene import EGO_PREFIX, add_mocap_car, build_scene, scene_xml
from mjdrive.semantics import SemanticClass as C
from mjdrive.semantics import geom_classes

SCENES = ["town", "highway"]


@pytest.fixture(scope="module", params=SCENES)
def compiled(request):
    network = make_network(request.param)
    return network, build_scene(network).compile()


def test_every_geom_has_a_class_and_names_agree(compiled):
    _, model = compiled
    classes = geom_classes(model)
    assert (classes != C.NONE).all()
    expected = {"road/": C.ROAD, "markings/": C.LANE_MARKING, "sidewalk": C.SIDEWALK,
                "building/": C.BUILDING, "tree/": C.VEGETATION, "pole/": C.POLE, EGO_PREFIX: C.EGO}
    for i in range(model.ngeom):
        name = model.geom(i).name
        for prefix, cls in expected.items():
            if name.startswith(prefix):
                assert classes[i] == cls, name
    assert (classes == C.EGO).sum() >= 4


def test_tyres_touch_only_ground_and_curbs(compiled):
    _, model = compiled
    classes = geom_classes(model)
    surfaces = model.geom_contype == 1
    assert set(classes[surfaces]) <= {C.TERRAIN, C.SIDEWALK}
    tyres = [i for i in range(model.ngeom) if model.geom(i).name.endswith("_tyre")
             and model.geom(i).name.startswith(EGO_PREFIX)]
    assert len(tyres) == 4
    for tyre in tyres:
        touches = (model.geom_contype & model.geom_conaffinity[tyre]) | (
            model.geom_conaffinity & model.geom_contype[tyre])
        assert set(classes[touches != 0]) <= {C.TERRAIN, C.SIDEWALK}
    # The painted road is visual only; the ground plane carries the car.
    road = classes == C.ROAD
    assert (model.geom_contype[road] == 0).all() and (model.geom_conaffinity[road] == 0).all()


def test_render_planes_are_set_in_metres(compiled):
    _, model = compiled
    assert model.vis.map.znear * model.stat.extent == pytest.approx(0.05)
    assert model.vis.map.zfar * model.stat.extent == pytest.approx(800.0)


def _drawn_class(model, data, xy: np.ndarray) -> np.ndarray:
    """Class of the first visible (group 0) surface straight below each point (N, 2)."""
    classes = geom_classes(model)
    visible = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)
    hit = np.zeros(1, dtype=np.int32)
    out = np.empty(len(xy), dtype=int)
    for i, (x, y) in enumerate(xy):
        mujoco.mj_ray(model, data, np.array([x, y, 1.0]), np.array([0.0, 0.0, -1.0]), visible, 1, -1, hit)
        out[i] = classes[hit[0]] if hit[0] >= 0 else -1
    return out


def test_drawn_road_is_where_the_lanes_are(compiled):
    """Looking down from 1 m, every lane point shows road or paint, and the
    drawn road agrees with the layout's on_road query everywhere."""
    network, _ = compiled
    model = build_scene(network, with_ego=False).compile()  # nothing standing on the road
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    painted = (C.ROAD, C.LANE_MARKING)
    lane_points = np.concatenate([lane.path.sample(2.0)[1][1:-1] for lane in network.lanes])  # ends lie on edges
    assert np.isin(_drawn_class(model, data, lane_points), painted).all()
    rng = np.random.default_rng(1)
    xmin, ymin, xmax, ymax = network.layout.extent
    probe = rng.uniform([xmin, ymin], [xmax, ymax], size=(4000, 2))
    drawn = np.isin(_drawn_class(model, data, probe), painted)
    agree = drawn == network.layout.on_road(probe)
    # Trees and buildings hide a little road from above, and chords of curved
    # strips differ from the arcs by millimetres.
    assert agree.mean() > 0.995


# What a scene file must give the same as the generator: every geom, body, joint, actuator, mesh,
# material and camera. MuJoCo's XML writer changes its layout between releases (4.1 moved
# mass="0" into default classes), so the files are compared as the models they load to.
_MODEL_FIELDS = ("ngeom", "nbody", "njnt", "nu", "nmesh", "nmat", "ncam", "nsensor", "geom_type", "geom_size",
                 "geom_pos", "geom_quat", "geom_contype", "geom_conaffinity", "geom_group", "geom_matid",
                 "geom_rgba", "geom_friction", "geom_user", "body_pos", "body_quat", "body_mass", "body_inertia",
                 "jnt_type", "jnt_range", "actuator_gainprm", "actuator_biasprm", "mesh_vertnum", "mesh_facenum",
                 "mesh_vert", "mat_rgba", "cam_pos", "cam_fovy")


@pytest.mark.parametrize("name", SCENES)
def test_checked_in_scene_files_match_the_generator(name):
    path = SCENES_DIR / f"{name}.xml"
    model = mujoco.MjModel.from_xml_path(str(path))
    generated = mujoco.MjModel.from_xml_string(scene_xml(name))
    for field in _MODEL_FIELDS:
        ours, theirs = np.asarray(getattr(model, field)), np.asarray(getattr(generated, field))
        assert ours.shape == theirs.shape and np.allclose(ours, theirs, atol=1e-6), (
            f"{path} is stale ({field} differs): run python scripts/export_scenes.py")
    names = [model.geom(i).name for i in range(model.ngeom)]
    assert names == [generated.geom(i).name for i in range(generated.ngeom)]
    assert (geom_classes(model) == C.EGO).any()


def test_mocap_cars_add_no_degrees_of_freedom():
    network = make_network("highway")
    plain = build_scene(network).compile()
    spec = build_scene(network)
    for i in range(5):
        add_mocap_car(spec, f"traffic/{i}", (20.0 * i, 0.0, 0.0))
    with_cars = spec.compile()
    assert with_cars.nv == plain.nv and with_cars.nmocap == 5
    classes = geom_classes(with_cars)
    car_geoms = [i for i in range(with_cars.ngeom) if with_cars.geom(i).name.startswith("traffic/")]
    assert set(classes[car_geoms]) == {C.VEHICLE}
    # They touch neither the ground, nor buildings, nor each other: only the ego.
    assert not (with_cars.geom_conaffinity[car_geoms] & 7).any()
    assert not (with_cars.geom_contype[car_geoms] & 3).any()
    ego_body = with_cars.geom("ego/body").id
    assert (with_cars.geom_conaffinity[ego_body] & with_cars.geom_contype[car_geoms]).any()
