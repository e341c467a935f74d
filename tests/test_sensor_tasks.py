"""Seed 003's camera steering task and seed 001's ray task: observations, actions, rewards, endings."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from mjdrive.controllers import FollowerConfig, PurePursuit
from mjdrive.envs import make_env
from mjdrive.roads.town import STRAIGHT_ROUTES
from mjdrive.semantics import SemanticClass
from mjdrive.tasks import PixelConfig, RayConfig, make_task
from mjdrive.tasks.base import COLLISION, COMPLETED, OFF_ROAD
from mjdrive.tasks.pixels import (
    COMMAND_KEY,
    COMMANDS,
    GO_STRAIGHT,
    SPEED_KEY,
    TURN_LEFT,
    TURN_RIGHT,
    junction_commands,
    steering_values,
)
from mjdrive.tasks.pixels import OBSERVATION_KEY as PIXELS
from mjdrive.tasks.rays import KEEP, LEFT, RIGHT
from mjdrive.tasks.rays import OBSERVATION_KEY as RAYS


@pytest.fixture(scope="module")
def pixel_task():
    task = make_task("pixels", PixelConfig(traffic=0, random_start=False))
    yield task
    task.close()


@pytest.fixture(scope="module")
def ray_task():
    task = make_task("rays", RayConfig(parked_cars=2, cones=2))
    yield task
    task.close()


def test_the_13_bins_span_seed_003s_steering_range():
    steers = steering_values(PixelConfig())
    assert len(steers) == 13
    assert steers[0] == pytest.approx(-0.75) and steers[6] == pytest.approx(0.0) and steers[12] == pytest.approx(0.75)
    assert np.allclose(np.diff(steers), 0.125)


def test_pixel_observations_match_their_specs():
    env = make_env("pixels", PixelConfig(traffic=0), num_worlds=2, seed=0)
    try:
        td = env.reset()
        spec = env.observation_spec
        assert td[PIXELS].dtype == torch.uint8 and td[PIXELS].shape == (2, 1, 128, 128)
        assert td[SPEED_KEY].dtype == torch.float32 and td[SPEED_KEY].shape == (2, 1)
        assert spec[PIXELS].dtype == torch.uint8 and spec[PIXELS].is_in(td[PIXELS])
        assert spec[SPEED_KEY].is_in(td[SPEED_KEY])
        td = env.rand_step(td)
        assert spec[PIXELS].is_in(td["next", PIXELS])
        # A camera image of a town street: sky, buildings and road, not a blank frame.
        assert td["next", PIXELS].float().std() > 20
    finally:
        env.close()


def test_a_right_bin_turns_the_car_right_and_the_pid_holds_30_kmh(pixel_task):
    pixel_task.reset(0, route=STRAIGHT_ROUTES[0])
    for _ in range(250):  # 12.5 s straight from rest
        result = pixel_task.step(6)
    assert result.info["speed"] == pytest.approx(30 / 3.6, abs=0.3)
    yaw = pixel_task.world.car.pose(pixel_task.world.data)[2]
    for _ in range(10):
        result = pixel_task.step(12)
    assert result.info["steer"] == pytest.approx(0.75)
    turned = pixel_task.world.car.pose(pixel_task.world.data)[2] - yaw
    assert turned < -0.2  # CARLA: positive steer turns right, yaw falls


def test_the_info_names_the_route_each_episode_drives(pixel_task):
    drawn = set()
    for seed in range(6):  # each episode's route drawn from the config's straight routes
        pixel_task.reset(seed)
        x, y, _ = pixel_task.world.car.pose(pixel_task.world.data)
        route = int(pixel_task.step(6).info["route"])
        start_x, start_y, _ = pixel_task.world.network.route(route).start_pose(0.0)
        assert np.hypot(x - start_x, y - start_y) < 0.5  # the episode began at that route's start
        drawn.add(route)
    assert len(drawn) > 1 and drawn <= set(STRAIGHT_ROUTES)


def test_pixel_reward_pays_for_the_lane_centre_and_ends_on_departure(pixel_task):
    cfg = pixel_task.config
    pixel_task.reset(0, route=STRAIGHT_ROUTES[0])
    for _ in range(100):
        centred = pixel_task.step(6)
    assert abs(centred.info["d"]) < 0.3
    assert centred.reward_terms["lane"] > 0.8 * cfg.lane_reward
    assert centred.reward_terms["speed"] > 0.8 * cfg.speed_reward
    for _ in range(100):  # hard left until it leaves its lane (about 1.5 s)
        result = pixel_task.step(0)
        if result.terminated:
            break
    assert result.info["reason"] in (OFF_ROAD, COLLISION)
    assert abs(result.info["d"]) > cfg.departure_distance or result.info["reason"] == COLLISION
    assert result.reward < -50
    # Over the curb on the right is a departure too.
    pixel_task.reset(0, route=STRAIGHT_ROUTES[0])
    for _ in range(100):
        centred = pixel_task.step(6)
    for _ in range(100):
        result = pixel_task.step(12)
        if result.terminated:
            break
    assert result.info["reason"] in (OFF_ROAD, COLLISION) and result.reward < -50


def test_mask_channels_are_the_segmentation_cameras_classes_and_frames_stack_oldest_first():
    task = make_task("pixels", PixelConfig(traffic=0, random_start=False, image_size=64, image="masks_depth",
                                           frame_stack=2))
    try:
        first = task.reset(0, route=STRAIGHT_ROUTES[0])[PIXELS]
        assert first.shape == (8, 64, 64) and first.dtype == np.uint8
        assert np.array_equal(first[:4], first[4:])  # the episode's first frame stands in for the one before
        for _ in range(20):
            result = task.step(6)
        image = result.observations[PIXELS]
        frame = task.rig.render()  # the same state, rendered again
        road, marking, _, depth = image[4:]
        assert np.array_equal(road > 0, frame.classes == SemanticClass.ROAD)
        assert np.array_equal(marking > 0, frame.classes == SemanticClass.LANE_MARKING)
        assert road.mean() > 20 and marking.any()  # a street ahead, its markings in sight
        assert set(np.unique(road)) <= {0, 255}
        # Depth: bright near the camera, dark at the sky (beyond depth_range).
        assert depth[frame.classes == SemanticClass.NONE].max() == 0
        assert depth[-1].mean() > 200
        # The older frame is the previous decision's newest: the stack moves on by one frame a decision.
        assert not np.array_equal(image[:4], image[4:])
        assert np.array_equal(task.step(6).observations[PIXELS][:4], image[4:])
    finally:
        task.close()


def test_the_command_names_the_next_junctions_turn_from_20_m_before_it_until_through_it(pixel_task):
    task = make_task("pixels", replace(pixel_task.config, command=True, routes=(0,)))
    try:
        assert task.policy_keys == (PIXELS, SPEED_KEY, COMMAND_KEY)
        observation = task.reset(0, route=0)
        assert observation[COMMAND_KEY].tolist() == [1, 0, 0, 0]  # follow the lane from the start
        route = task.world.route  # route 0: east, straight over the first junction, left at the second

        def command_at(s: float) -> str:
            x, y, yaw = route.start_pose(s)
            task.world.car.place(task.world.data, x, y, yaw, 5.0)
            task.measure()
            return COMMANDS[task.command()]  # what observe() one-hot encodes, without rendering

        # Along the route 2 m at a time (the Frenet state tracks progress from its last reading).
        seen = {s: command_at(s) for s in np.arange(0.0, 180.0, 2.0)}
        junctions = junction_commands(route)
        (first_in, first_out, first), (left_in, left_out, left) = junctions[:2]
        assert (first, left) == (GO_STRAIGHT, TURN_LEFT)

        def at(s: float) -> str:
            return seen[2.0 * round(s / 2.0)]

        # (a few metres either side of each edge: the car's reference point is not the route's)
        assert at(first_in - 24.0) == "follow_lane" and at(first_in - 16.0) == "go_straight"
        assert at(first_out + 4.0) == "follow_lane"
        assert at(left_in - 10.0) == "turn_left" and at(left_out - 4.0) == "turn_left"
        assert at(left_out + 25.0) == "follow_lane"
        task.reset(0, route=0)
        for s in np.arange(0.0, left_in, 2.0):  # back to the left turn, 2 m at a time again
            command_at(s)
        assert task.observe()[COMMAND_KEY].tolist() == [0, 1, 0, 0]  # turn left, one-hot
    finally:
        task.close()


def test_with_curve_speed_the_car_slows_for_a_right_turn_and_the_steering_bins_hold_the_lane_through_it(walk_to):
    """Route 1 turns right round a 6 m corner: 30 km/h there would ask 11 m/s^2 of the tyres.
    With curve_speed the speed controller brakes for it, and pure pursuit snapped to the
    nearest of the 13 steering bins (what a policy can choose) keeps the lane."""
    config = PixelConfig(image_size=16, traffic=0, random_start=False, routes=(0, 1, 2), curve_speed=True)
    task = make_task("pixels", config)
    try:
        task.reset(0, route=1)
        world = task.world
        turn_in, turn_out, turn = junction_commands(world.route)[1]
        assert turn == TURN_RIGHT
        walk_to(task, turn_in - 30.0, config.target_speed)  # 30 m before the turn
        steering = PurePursuit(world.route, world.car.params, FollowerConfig())
        steers = steering_values(config)
        speeds, offsets = [], []
        while task.info()["s"] < turn_out + 5.0:
            info = task.info()
            steer = steering.steer(np.array(world.car.pose(world.data)), info["speed"], info["s"])
            step = task.step(int(np.argmin(np.abs(steers - steer))))
            assert not step.terminated
            if turn_in <= step.info["s"] <= turn_out:
                speeds.append(step.info["speed"])
                offsets.append(abs(step.info["d"]))
        radius = 1.0 / np.abs(world.route.path.curvature(np.linspace(turn_in, turn_out, 50))).max()
        curve_speed = np.sqrt(config.speed_control.max_lateral_accel * radius)
        assert radius < 7.0 and curve_speed < 0.5 * config.target_speed
        assert max(speeds) < curve_speed + 0.5  # braked before the corner, not in it
        assert max(offsets) < 0.5
    finally:
        task.close()


def test_the_guide_reward_pays_for_steering_as_pure_pursuit_does_and_it_steers_right_into_a_right_turn(walk_to):
    """guide_reward: the bin nearest the guide's steer earns (almost) all of it, one guide_width
    away earns none; in route 1's right turn the guide asks for the right half of the bins."""
    config = PixelConfig(image_size=16, traffic=0, random_start=False, routes=(0, 1, 2), curve_speed=True,
                         guide_reward=2.0, guide_width=0.25)
    task = make_task("pixels", config)
    try:
        task.reset(0, route=1)
        turn_in, turn_out, turn = junction_commands(task.world.route)[1]
        assert turn == TURN_RIGHT
        walk_to(task, turn_in - 20.0, config.target_speed)
        steers, followed, in_turn = task.steers, [], []
        while task.info()["s"] < turn_out:
            guide = task.guide_steer()
            nearest = int(np.argmin(np.abs(steers - guide)))
            step = task.step(nearest)
            assert not step.terminated
            assert step.info["guide_steer"] == pytest.approx(guide)
            followed.append(step.reward_terms["guide"])
            if turn_in <= step.info["s"]:
                in_turn.append(guide)
        spacing = steers[1] - steers[0]
        assert min(followed) >= config.guide_reward * (1.0 - 0.5 * spacing / config.guide_width) - 1e-9
        assert np.mean(in_turn) > 0.4 and min(in_turn) > 0.0  # + is right (CARLA)
        away = int(np.argmin(np.abs(steers - (task.guide_steer() - config.guide_width - 0.01))))
        assert task.step(away).reward_terms["guide"] == 0.0
    finally:
        task.close()


def test_curve_speed_changes_nothing_on_a_straight_route():
    config = PixelConfig(image_size=16, traffic=0)
    tasks = [make_task("pixels", replace(config, curve_speed=flag)) for flag in (False, True)]
    try:
        infos = [[], []]
        for task, seen in zip(tasks, infos):
            task.reset(3, route=STRAIGHT_ROUTES[0])
            seen.extend(task.step(a).info for a in [6, 7, 5, 6] * 10)
        assert infos[0] == infos[1]
        assert infos[1][-1]["speed"] > 0.9 * config.target_speed
    finally:
        for task in tasks:
            task.close()


def test_progress_reward_pays_for_speed_along_the_lane(pixel_task):
    task = make_task("pixels", replace(pixel_task.config, progress_reward=1.0))
    try:
        task.reset(0, route=STRAIGHT_ROUTES[0])
        for _ in range(60):
            along = task.step(6)
        assert along.reward_terms["progress"] == pytest.approx(along.info["speed"] * np.cos(along.info["phi"])
                                                               / task.config.target_speed)
        assert along.reward_terms["progress"] > 0.3  # moving off along the lane
        for _ in range(6):  # turning hard: heading away from the lane, part of the speed is not progress
            turning = task.step(0)
        speed_share = turning.info["speed"] / task.config.target_speed
        assert abs(turning.info["phi"]) > 0.05 and turning.reward_terms["progress"] < speed_share - 0.001
    finally:
        task.close()


def test_ray_observation_matches_its_spec_and_sees_a_cone_ahead(ray_task):
    env = make_env("rays", RayConfig(parked_cars=0, cones=0), num_worlds=1, seed=0)
    try:
        td = env.reset()
        assert td[RAYS].dtype == torch.float32 and td[RAYS].shape == (1, 5)
        assert env.observation_spec[RAYS].is_in(td[RAYS])
    finally:
        env.close()
    task = ray_task
    task.reset(3)
    world = task.world
    x, y, yaw = world.car.pose(world.data)
    ahead = np.array([x, y]) + 8.0 * np.array([np.cos(yaw), np.sin(yaw)])
    world.set_cone_positions(np.array([ahead, [500.0, 500.0]]), active=np.array([True, False]))
    world.set_mocap_poses(np.zeros((2, 3)), active=np.zeros(2, bool))
    import mujoco

    mujoco.mj_forward(world.model, world.data)
    rays = task.rig.rays()
    # The beam starts at the front bumper; the cone's surface is 8 m from the car's centre minus ~0.1 m.
    assert rays[0] == pytest.approx(8.0 - world.ego_front - 0.1, abs=0.15)


def test_ray_actions_turn_the_heading_command_and_a_hit_ends_the_episode(ray_task):
    task = ray_task
    task.reset(5)
    world = task.world
    world.set_cone_positions(np.full((2, 2), 500.0), active=np.zeros(2, bool))
    world.set_mocap_poses(np.zeros((2, 3)), active=np.zeros(2, bool))
    yaw = world.car.pose(world.data)[2]
    result = task.step(LEFT)
    task.step(KEEP)
    task.step(KEEP)  # 1.2 s: the car has settled on the command (19 degrees measured at 3 m/s)
    assert world.car.pose(world.data)[2] - yaw == pytest.approx(np.radians(20), abs=np.radians(3))  # + = left
    yaw = world.car.pose(world.data)[2]
    for action in (RIGHT, KEEP, KEEP):
        task.step(action)
    assert world.car.pose(world.data)[2] - yaw == pytest.approx(-np.radians(20), abs=np.radians(3))
    # Rewards: +0.1 closer, -0.05 farther, as seed 001.
    assert result.reward_terms["progress"] in (task.config.closer_reward, task.config.farther_reward)
    # Drive straight at a cone: the episode ends in a hit with seed 001's -5.
    x, y, yaw = world.car.pose(world.data)
    world.set_cone_positions(np.array([[x + 6 * np.cos(yaw), y + 6 * np.sin(yaw)], [500, 500]]),
                             active=np.array([True, False]))
    for _ in range(10):
        result = task.step(KEEP)
        if result.terminated:
            break
    assert result.info["reason"] == COLLISION
    assert result.reward_terms["hit"] == task.config.hit_reward


def test_the_ray_car_reaches_a_near_destination_and_is_paid_for_it():
    task = make_task("rays", RayConfig(parked_cars=0, cones=0, goal=(1, 0)))
    try:
        task.reset(0)  # heading east along the south street, the goal 50-60 m ahead
        for _ in range(100):
            # Turn the heading command onto the bearing: a perfect policy on an empty street.
            bearing = task.observe()[RAYS][3]
            result = task.step(LEFT if bearing > 0.05 else RIGHT if bearing < -0.05 else KEEP)
            if result.terminated or result.truncated:
                break
        assert result.info["reason"] == COMPLETED
        assert result.info["distance"] <= task.config.goal_radius
        assert result.reward_terms["goal"] == task.config.goal_reward
    finally:
        task.close()


def test_bad_task_settings_name_the_field():
    with pytest.raises(ValueError, match="PixelConfig.steering_bins"):
        make_task("pixels", PixelConfig(steering_bins=1))
    with pytest.raises(ValueError, match="RayConfig.goal"):
        make_task("rays", RayConfig(goal=(5, 5)))
    with pytest.raises(ValueError, match="pixels action"):
        task = make_task("pixels", replace(PixelConfig(), traffic=0))
        try:
            task.reset(0)
            task.step(13)
        finally:
            task.close()
