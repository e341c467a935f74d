"""Seed 000's perception: d_obs from rendered images agrees with the poses."""

import mujoco
import numpy as np
import pytest

import mjdrive  # noqa: F401
from mjdrive.perception import EgoState, PerceptionConfig, ground_truth_d_obs, perceive
from mjdrive.semantics import SemanticClass as C
from mjdrive.sensors import SensorRig
from mjdrive.world import World

pytestmark = pytest.mark.render


@pytest.fixture(scope="module", params=["highway", "town"])
def scene(request):
    world = World(request.param, mocap_cars=2)
    rig = SensorRig(world)
    yield world, rig
    rig.close()


def place(world: World, cars) -> None:
    """Put traffic cars at (s ahead of the ego's origin, lateral offset, yaw offset) on its route."""
    poses = []
    for ahead, side, turn in cars:
        x, y, yaw = world.route.start_pose(world.progress + ahead)
        poses.append([x - side * np.sin(yaw), y + side * np.cos(yaw), yaw + turn])
    world.set_mocap_poses(poses)
    mujoco.mj_forward(world.model, world.data)


def ego_of(world: World) -> EgoState:
    return EgoState.of(world)


def reset(world: World, s: float = 20.0) -> None:
    world.reset(route=1 if world.network.name == "highway" else 0, s=s)
    world.frenet()


@pytest.mark.parametrize("ahead", [8.0, 20.0, 40.0])
def test_d_obs_agrees_with_the_poses(scene, ahead):
    world, rig = scene
    reset(world)
    place(world, [(ahead, 0.3, 0.05), (500.0, 0.0, 0.0)])
    ego = ego_of(world)
    truth = ground_truth_d_obs(world.network, ego, world.traffic_footprints())
    percept = perceive(rig.render(), world.network, ego)
    assert truth == pytest.approx(ahead - world.ego_front - 2.2, abs=0.3)  # tail 2.2 m behind its origin
    assert percept.d_obs == pytest.approx(truth, abs=0.5)
    assert set(percept.per_class) == {C.VEHICLE}


def test_nothing_ahead_reads_max_range(scene):
    world, rig = scene
    reset(world)
    place(world, [(500.0, 0.0, 0.0), (600.0, 0.0, 0.0)])
    ego = ego_of(world)
    config = PerceptionConfig()
    assert perceive(rig.render(), world.network, ego, config).d_obs == config.max_range
    assert ground_truth_d_obs(world.network, ego, world.traffic_footprints(), config) == config.max_range


def test_a_car_in_the_neighbouring_lane_is_not_an_obstacle(scene):
    world, rig = scene
    reset(world)
    lane = 4.0 if world.network.name == "highway" else 3.5
    oncoming = world.network.name == "town"
    place(world, [(15.0, lane, np.pi if oncoming else 0.0), (500.0, 0.0, 0.0)])
    ego = ego_of(world)
    frame = rig.render()
    percept = perceive(frame, world.network, ego)
    assert (frame.classes == C.VEHICLE).sum() > 30  # it is in view ...
    assert percept.d_obs == PerceptionConfig().max_range  # ... but not in the way
    if oncoming:  # in town it is opposing traffic, dropped by the lane-direction test
        assert percept.opposing.sum() > 30
        kept = perceive(frame, world.network, ego, PerceptionConfig(drop_opposing_lanes=False))
        assert kept.opposing.sum() == 0


def test_perception_uses_only_the_images_and_geometry(scene):
    """Moving the car after rendering changes nothing: d_obs comes from the frame."""
    world, rig = scene
    reset(world)
    place(world, [(25.0, 0.0, 0.0), (500.0, 0.0, 0.0)])
    frame = rig.render()
    ego = ego_of(world)
    before = perceive(frame, world.network, ego).d_obs
    place(world, [(12.0, 0.0, 0.0), (500.0, 0.0, 0.0)])
    assert perceive(frame, world.network, ego).d_obs == before
    assert perceive(rig.render(), world.network, ego).d_obs < before - 10.0


def test_statistics_and_bad_configs():
    with pytest.raises(ValueError, match="PerceptionConfig.statistic must be one of"):
        PerceptionConfig(statistic="mode").validate()
    with pytest.raises(ValueError, match=r"PerceptionConfig.max_range must be in \[1, 500\] m"):
        PerceptionConfig(max_range=0.0).validate()
