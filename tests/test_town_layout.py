"""The town's layout as a field of every town task (``task.town``): the world, its routes, the ray
task's corners and obstacles follow it; a bad value names the field and its range; the default
layout gives the same episodes as the fixed ``World("town")`` did."""

import argparse
from dataclasses import replace

import numpy as np
import pytest

import mjdrive.tasks.driving as driving_module
import mjdrive.tasks.pixels as pixels_module
import mjdrive.tasks.rays as rays_module
from mjdrive.configs import flatten, from_flat, override
from mjdrive.roads import TownConfig, make_town
from mjdrive.tasks import DrivingConfig, PixelConfig, RayConfig, SupervisorConfig, make_task
from mjdrive.tasks.base import COMPLETED
from mjdrive.world import World

TOWN_CONFIGS = (DrivingConfig, SupervisorConfig, PixelConfig, RayConfig)


@pytest.mark.parametrize("config_class", TOWN_CONFIGS, ids=lambda c: c.__name__)
def test_every_town_task_takes_the_layout_as_dotted_overrides_and_names_a_bad_value(config_class):
    config = override(config_class(), {"town.blocks_x": "4", "town.lane_width": "3.0"})
    assert config.town == TownConfig(blocks_x=4, lane_width=3.0)
    assert override(config_class(), {"town.blocks_x": 4, "town.lane_width": 3.0}) == config  # a gymnasium config dict
    assert config_class().town == TownConfig()
    with pytest.raises(ValueError, match=r"TownConfig\.blocks_x must be in \[3, 12\], got 2"):
        override(config_class(), {"town.blocks_x": "2"})
    with pytest.raises(ValueError, match=r"TownConfig\.lane_width must be in \[2\.5, 5\], got 9"):
        override(config_class(), {"town.lane_width": "9"})
    for field, value in (("crosswalk_width", "-3"), ("margin", "-30"), ("curb_height", "-0.5"), ("line_width", "10")):
        with pytest.raises(ValueError, match=rf"TownConfig\.{field} must be in \["):
            override(config_class(), {f"town.{field}": value})
    with pytest.raises(ValueError, match=r"unknown config key 'town.block_x': TownConfig has blocks_x, blocks_y"):
        override(config_class(), {"town.block_x": "4"})
    # A policy file records the layout among its flat task config and gives it back; one written
    # before the field existed (no town.* keys) gets the default town.
    assert from_flat(config_class(), flatten(config)) == config
    old = {k: v for k, v in flatten(config_class()).items() if not k.startswith("town.")}
    assert from_flat(config_class(), old).town == TownConfig()


def test_training_takes_the_layout():
    from agents.registry import train_config

    assert train_config("rays", {"task.town.blocks_y": "5"}).task.town.blocks_y == 5
    with pytest.raises(ValueError, match=r"TownConfig\.blocks_x must be in \[3, 12\], got 2"):
        train_config("driving", {"task.town.blocks_x": "2"})


def test_a_gymnasium_environment_takes_the_layout():
    gymnasium = pytest.importorskip("gymnasium", reason="gymnasium is optional: pip install -e '.[gym]'")
    import mjdrive.gym_envs  # noqa: F401  (registers the environments)

    env = gymnasium.make("mjdrive/Driving-v0", config={"town.blocks_x": 4, "traffic": 0})
    try:
        assert env.unwrapped.task.config.town.blocks_x == 4
        assert len(env.unwrapped.task.world.network.junctions) == 5 * 4
    finally:
        env.close()


def test_a_4_by_3_town_has_its_extent_and_junctions_and_every_route_lies_on_its_lanes():
    town = TownConfig(blocks_x=4)
    task = make_task("driving", DrivingConfig(town=town, traffic=0, random_start=False))
    try:
        network, world = task.world.network, task.world
        edge = town.lane_width + town.margin
        assert network.layout.extent == (-edge, -edge, 4 * town.pitch + edge, 3 * town.pitch + edge)
        assert {j.node for j in network.junctions} == {(i, j) for i in range(5) for j in range(4)}
        assert any(lane.name == "street (4, 1)->(3, 1)" for lane in network.lanes)  # the new east column
        assert world.model.stat.center[0] == pytest.approx(2.0 * town.pitch)  # the scene is built from it
        for r in range(len(network.routes)):
            task.reset(0, route=r)
            start = world.frenet()
            assert abs(start.d[0]) < 1e-9 and abs(start.phi[0]) < 1e-9 and bool(start.on_road[0])
            route = network.route(r)
            end = network.frenet(route, route.start_pose(route.length - 1e-6)[None], s_hint=route.length)
            assert abs(end.d[0]) < 1e-6 and bool(end.on_road[0])
    finally:
        task.close()


def test_a_route_waypoint_outside_the_town_is_refused_by_name():
    with pytest.raises(ValueError, match=r"route waypoint \(4, 0\) lies outside .* i in \[0, 3\], j in \[0, 3\]"):
        make_town(routes=(("too far east", ((0, 0), (4, 0))),))
    assert make_town(TownConfig(blocks_x=4), routes=(("east", ((0, 0), (4, 0))),)).route(0).length > 4 * 60.0


def test_a_narrower_lane_moves_the_start_and_the_curb_and_the_guide_keeps_to_it():
    town = TownConfig(lane_width=3.0)
    task = make_task("driving", DrivingConfig(town=town, traffic=0, random_start=False))
    try:
        network = task.world.network
        assert {lane.width for lane in network.lanes} == {3.0}
        task.reset(0, route=0)  # heading east on street (0, 1)->(1, 1), its lane right of the centre line
        x, y, _ = task.world.car.pose(task.world.data)
        assert y == pytest.approx(town.pitch - 1.5, abs=0.02) and x == pytest.approx(town.stop_distance, abs=0.05)
        # The curb is half a lane right of the lane centre: 1.5 m here, 1.75 m in the default town.
        probe = np.array([[60.0, town.pitch - 1.5 - 1.6]])
        assert not network.layout.on_road(probe)[0] and make_town().layout.on_road(probe)[0]
        d = []
        for _ in range(3000):
            result = task.step(task.guide_action())
            d.append(abs(result.info["d"]))
            if result.terminated or result.truncated:
                break
        assert result.info["reason"] == COMPLETED
        assert np.mean(d) < 0.15 and np.max(d) < 1.0
    finally:
        task.close()


def _old_world(scene, **kwargs):
    """What the town tasks built before they had a layout: ``World("town")``."""
    assert scene.name == "town"
    return World("town", **kwargs)


def _state(task):
    return np.concatenate([task.world.data.qpos, task.world.data.qvel, task.world.data.mocap_pos.ravel()])


def _same_episodes(module, monkeypatch, name, config, actions):
    """The first observations, rewards and states of ``config``'s task match a task built on
    ``World("town")``, bitwise."""
    new = make_task(name, config)
    monkeypatch.setattr(module, "World", _old_world)
    old = make_task(name, config)
    try:
        for a, b in zip(new.reset(3).values(), old.reset(3).values()):
            assert np.array_equal(a, b)
        assert np.array_equal(_state(new), _state(old))
        for action in actions:
            x, y = new.step(action), old.step(action)
            assert x.reward == y.reward and x.info == y.info
            for a, b in zip(x.observations.values(), y.observations.values()):
                assert np.array_equal(a, b)
            assert np.array_equal(_state(new), _state(old))
    finally:
        new.close()
        old.close()


def test_the_default_layout_drives_the_same_episodes_as_the_fixed_town(monkeypatch):
    _same_episodes(driving_module, monkeypatch, "driving", DrivingConfig(traffic=6, pedestrians=4),
                   [2, 2, 0, 1, 3, 4] * 3)
    _same_episodes(rays_module, monkeypatch, "rays", RayConfig(guidance="both"), [0, 1, 2, 0, 0])
    old_goal = np.array((3, 3), dtype=float) * TownConfig().pitch
    task = make_task("rays", RayConfig(parked_cars=0, cones=0))
    try:
        assert np.array_equal(task.goal, old_goal)  # goal (-1, -1): the far corner, node (3, 3)
    finally:
        task.close()


@pytest.mark.render
def test_the_default_layout_gives_the_pixel_task_the_same_frames(monkeypatch):
    _same_episodes(pixels_module, monkeypatch, "pixels", PixelConfig(traffic=4, image_size=32), [6, 2, 10])


def test_the_ray_task_follows_the_layout_corners_destination_and_obstacles():
    town = TownConfig(blocks_x=4, lane_width=3.0)
    task = make_task("rays", RayConfig(town=town, parked_cars=8, cones=8))
    try:
        layout = task.world.network.layout
        assert np.array_equal(task.goal, [4 * town.pitch, 3 * town.pitch])  # the far corner, node (4, 3)
        task.reset(0)
        x, y, _ = task.world.car.pose(task.world.data)
        assert town.stop_distance - 0.5 < x < town.stop_distance + 10.5 and y == pytest.approx(-1.5, abs=0.05)
        cars = task.world.mocap_poses()[:, :2]
        cones = task.world.cone_positions()
        assert len(cars) == 8 and len(cones) == 8
        assert layout.on_road(cars).all() and layout.on_road(cones).all()
        # The parked cars stand 1 m in from the curb side of a street lane of this town's width.
        lanes, _, d = task.world.network.locate(task.world.mocap_poses())
        assert all(task.world.network.lane(int(k)).name.startswith("street") for k in lanes)
        assert np.allclose(d, -(0.5 * town.lane_width - 1.0), atol=1e-6)
    finally:
        task.close()
    far = make_task("rays", RayConfig(town=town, parked_cars=0, cones=0, start="far_corner"))
    try:
        far.reset(0)
        x, y, yaw = far.world.car.pose(far.world.data)
        assert 4 * town.pitch - town.stop_distance - 10.5 < x < 4 * town.pitch - town.stop_distance + 0.5
        assert y == pytest.approx(3 * town.pitch + 1.5, abs=0.05) and abs(abs(yaw) - np.pi) < 0.1
        assert np.array_equal(far.goal, [0.0, 0.0])  # the far corner's goal mirrored through the centre
    finally:
        far.close()


def test_the_ray_task_names_a_goal_or_layout_its_inputs_cannot_hold():
    with pytest.raises(ValueError, match=r"RayConfig\.goal: town node \(4, 0\) lies outside .* i in \[0, 3\]"):
        RayConfig(goal=(4, 0)).validate()
    RayConfig(goal=(4, 0), town=TownConfig(blocks_x=4)).validate()
    # A 4 x 4 town's corner junctions lie 407 m apart, beyond the distance input's 400 m.
    with pytest.raises(ValueError, match=r"RayConfig\.max_distance \(400 m\) is shorter .* \(407\.3 m\).*"
                                         r"task\.max_distance=408"):
        make_task("rays", RayConfig(town=TownConfig(blocks_x=4, blocks_y=4)))
    with pytest.raises(ValueError, match=r"RayConfig\.max_route_distance \(600 m\) .* \(700\.0 m\)"):
        make_task("rays", RayConfig(town=TownConfig(blocks_x=5, blocks_y=5), guidance="route"))


def test_the_shipped_policies_evaluate_in_another_layout_with_unchanged_inputs():
    from agents.evaluation.commands import RouteEvaluation, load_policy
    from agents.registry import REGISTRY
    from agents.rules.supervisor import BRAKING_POLICY, DRIVING_POLICY

    layout = ["task.town.blocks_x=4", "task.town.lane_width=3.0"]
    for name in ("driving", "pixels", "rays"):
        policy = load_policy(REGISTRY[name], argparse.Namespace(random=False, checkpoint=None, task_overrides=layout))
        assert policy.config.town == TownConfig(blocks_x=4, lane_width=3.0)
    supervisor = RouteEvaluation(supervisor=True)._policy(REGISTRY["supervisor"], argparse.Namespace(
        braking=str(BRAKING_POLICY), driving=str(DRIVING_POLICY),
        ttc_brake=False, task_overrides=layout))
    assert supervisor.config.town == TownConfig(blocks_x=4, lane_width=3.0)
    guide = RouteEvaluation()._policy(REGISTRY["driving"], argparse.Namespace(
        guide=True, random=False, checkpoint=None, task_overrides=["task.town.blocks_y=4"]))
    assert guide.config.town.blocks_y == 4
    with pytest.raises(ValueError, match="changes the inputs"):  # an input change is still refused
        load_policy(REGISTRY["driving"], argparse.Namespace(random=False, checkpoint=None,
                                                            task_overrides=["task.observe_speed=true"]))


def test_a_supervisor_deployed_from_a_driving_policy_keeps_its_town():
    trained = replace(DrivingConfig(), town=TownConfig(blocks_y=4))
    assert SupervisorConfig.deploying(trained).town == TownConfig(blocks_y=4)
