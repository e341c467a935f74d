"""The world and the classical driver: route following, collisions, determinism."""

import numpy as np
import pytest

import mjdrive  # noqa: F401
from mjdrive.controllers import FollowerConfig, RouteFollower, speed_profile
from mjdrive.semantics import SemanticClass as C
from mjdrive.vehicle import Controls
from mjdrive.world import World


@pytest.fixture(scope="module")
def town():
    return World("town")


def drive(world: World, route: int, seconds: float, cruise: float = 8.33):
    """Follow ``route`` with pure pursuit; returns the Frenet trace (d, phi, s) and collisions."""
    world.reset(route)
    follower = RouteFollower(world.route, world.car.params, FollowerConfig(cruise_speed=cruise))
    d, phi, s, hits = [], [], [], 0
    while world.time < seconds:
        state = world.frenet()
        d.append(state.d[0])
        phi.append(state.phi[0])
        s.append(state.s[0])
        hits += len(world.collisions()) > 0
        if state.s[0] >= world.route.length - 0.5:
            break
        world.step(follower(world.car.pose(world.data), world.car.speed(world.data), state.s[0],
                            world.control_period))
    return np.array(d), np.array(phi), np.array(s), hits


@pytest.mark.parametrize("route", [0, 1, 2])
def test_pure_pursuit_follows_every_town_route(town, route):
    d, phi, s, hits = drive(town, route, seconds=90.0)
    assert s[-1] >= town.route.length - 0.5, "the route was not completed"
    assert np.abs(d).mean() < 0.3
    assert np.abs(phi).max() < np.radians(30)
    assert hits == 0


def test_speed_profile_slows_for_turns_and_respects_braking(town):
    route = town.network.route(0)
    config = FollowerConfig()
    s, v = speed_profile(route, config)
    k = np.abs(route.path.curvature(s))
    assert v.max() == pytest.approx(config.cruise_speed)
    assert np.all(v ** 2 * k <= config.max_lateral_accel + 1e-9)
    assert np.all(np.diff(v ** 2) >= -2 * config.max_decel * (s[1] - s[0]) - 1e-9)


def test_same_inputs_give_the_same_trajectory():
    first = drive(World("town"), 2, seconds=6.0)
    second = drive(World("town"), 2, seconds=6.0)
    for a, b in zip(first[:3], second[:3]):
        np.testing.assert_array_equal(a, b)


def test_driving_into_a_parked_car_is_a_collision():
    world = World("highway", mocap_cars=1)
    world.reset(route=1, s=50.0, speed=10.0)
    x, y, yaw = world.route.start_pose(65.0)
    world.set_mocap_poses([[x, y, yaw]])
    classes = []
    for _ in range(60):
        world.step(Controls(throttle=0.3))
        classes += list(world.collisions())
    assert C.VEHICLE in classes
    assert world.car.speed(world.data) < 5.0  # the parked car stopped us
    assert len(world.traffic_footprints()) == 1
    world.reset(route=1, s=50.0)
    assert len(world.collisions()) == 0  # a new episode starts without the last one's collision
    assert len(world.traffic_footprints()) == 0  # the car waits under the ground again


def test_bad_world_settings_are_rejected(town):
    with pytest.raises(ValueError, match="control_period must be a positive multiple"):
        World("town", control_period=0.0123)
    with pytest.raises(IndexError, match=r"route must be an integer in \[0, 6\]"):
        town.reset(route=7)
    with pytest.raises(ValueError, match=r"s must be in \[0, "):
        town.reset(route=0, s=-1.0)
    with pytest.raises(ValueError, match=r"poses must have shape \(0, 3\)"):
        town.set_mocap_poses(np.zeros((2, 3)))
