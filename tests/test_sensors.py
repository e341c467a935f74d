"""The sensor rig: camera geometry, collision, lane invasion, rays, render on demand."""

import mujoco
import numpy as np
import pytest

import mjdrive  # noqa: F401
from mjdrive.controllers import FollowerConfig, RouteFollower
from mjdrive.semantics import SemanticClass as C
from mjdrive.sensors import SensorConfig, SensorRig
from mjdrive.vehicle import Controls
from mjdrive.world import World

pytestmark = pytest.mark.render


@pytest.fixture(scope="module")
def highway():
    world = World("highway", mocap_cars=2)
    rig = SensorRig(world)
    yield world, rig
    rig.close()


def park(world: World, ahead: float, side: float = 0.0, turn: float = 0.0) -> np.ndarray:
    """Park traffic car 0 with its tail ``ahead`` m in front of the ego's bumper; the other far away."""
    s = world.progress + world.ego_front + ahead - world.footprint[:, 0].min()
    x, y, yaw = world.route.start_pose(s)
    pose = [x - side * np.sin(yaw), y + side * np.cos(yaw), yaw + turn]
    world.set_mocap_poses([pose, [2000.0, 2000.0, 0.0]])
    mujoco.mj_forward(world.model, world.data)
    return np.array(pose)


def test_depth_and_back_projection_match_the_scene(highway):
    world, rig = highway
    world.reset(route=1, s=20.0)
    world.frenet()
    pose = park(world, ahead=6.0)
    frame = rig.render()
    car = frame.classes == C.VEHICLE
    assert car.sum() > 100
    # The tail of the parked car is a plane 6 m ahead of the bumper.
    points = frame.world_points(car)
    tail_x = pose[0] + world.footprint[:, 0].min()
    assert np.percentile(points[:, 0], 5) == pytest.approx(tail_x, abs=0.05)
    assert np.all(np.abs(points[:, 1] - pose[1]) <= 0.95)  # within the car's half width
    # A pixel 7 rows below the centre sees the tail plane (the cabin, 0.85 m
    # further, fills the centre): planar depth is the distance to that plane,
    # range is longer by the ray's slant.
    row, col = frame.shape[0] // 2 + 7, frame.shape[1] // 2
    assert frame.classes[row, col] == C.VEHICLE
    expected = tail_x - frame.position[0]
    assert frame.depth[row, col] == pytest.approx(expected, abs=0.02)
    slant = np.hypot(1.0, np.hypot(row + 0.5 - 64, col + 0.5 - 64) / frame.focal)
    assert frame.distance()[row, col] == pytest.approx(expected * slant, abs=0.02)
    # Sky is class NONE at the top of the image; the road is below the horizon.
    assert frame.classes[0, col] == C.NONE
    assert C.ROAD in frame.classes[int(0.62 * frame.shape[0])]


def test_camera_renders_only_when_asked(highway):
    world, rig = highway
    world.reset(route=1)
    before = rig.renders
    for _ in range(5):
        world.step(Controls(throttle=0.5))
        reading = rig.read()
        assert reading.camera is None
    assert rig.renders == before
    assert rig.read(camera=True).camera.depth.shape == (128, 128)
    assert rig.renders == before + 1


def test_rays_measure_a_parked_car_ahead_and_nothing_to_the_sides(highway):
    world, rig = highway
    world.reset(route=1, s=30.0)
    world.frenet()
    park(world, ahead=12.0)
    front, left, right = rig.rays()
    assert front == pytest.approx(12.0, abs=0.05)
    assert left == right == rig.config.ray_range


def test_collision_sensor_reports_class_and_impulse(highway):
    world, rig = highway
    world.reset(route=1, s=30.0, speed=8.0)
    world.frenet()
    park(world, ahead=4.0)
    hits = []
    for _ in range(30):
        world.step(Controls(throttle=0.3))
        hits.append(rig.read().collision)
    hit = next(h for h in hits if h.collided)
    assert hit.other_class == C.VEHICLE
    # Roughly the momentum of a 1500 kg car at about 8 m/s, spread over a few steps.
    assert sum(h.impulse for h in hits) > 1500 * 4.0
    assert not hits[0].collided  # before the bumper reached it


def test_lane_invasion_when_changing_lanes_and_leaving_the_road(highway):
    world, rig = highway
    world.reset(route=0, s=20.0, speed=12.0)  # the leftmost lane
    rig.reset()
    world.set_mocap_poses([[2000.0, 2000.0, 0.0], [2100.0, 2000.0, 0.0]])
    events = []
    for _ in range(60):  # drift left: across the edge line, then off the road
        world.step(Controls(throttle=0.2, steer=-0.08))
        events.append(rig.read().lane_invasion)
    crossed = [i for i, e in enumerate(events) if e.crossed_marking]
    left = [i for i, e in enumerate(events) if e.left_road]
    assert len(crossed) == 1 and len(left) == 1
    assert crossed[0] < left[0]
    assert events[-1].outside_lane


def test_straight_driving_raises_no_lane_events(highway):
    world, rig = highway
    world.reset(route=1, speed=10.0)
    rig.reset()
    follower = RouteFollower(world.route, world.car.params, FollowerConfig(cruise_speed=10.0))
    for _ in range(80):
        state = world.frenet()
        world.step(follower(world.car.pose(world.data), world.car.speed(world.data), state.s[0], 0.05))
        reading = rig.read()
        assert not (reading.lane_invasion.crossed_marking or reading.lane_invasion.left_road)
    assert reading.speed == pytest.approx(10.0, abs=0.5)
    assert abs(reading.yaw_rate) < 0.05 and np.all(np.abs(reading.acceleration) < 1.0)


def test_bad_sensor_settings_name_the_field():
    with pytest.raises(ValueError, match=r"SensorConfig.camera_width must be in \[8, 2048\]"):
        SensorConfig(camera_width=4).validate()
    with pytest.raises(ValueError, match=r"SensorConfig.camera_fovy must be in \[0.1, 3\] rad"):
        SensorConfig(camera_fovy=90.0).validate()
