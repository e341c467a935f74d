"""Seed 001's ray task's options: route guidance, route progress, goal ranges, round trips, the far corner.

The town's junctions sit at (i, j) x 70 m; street lanes run 1.75 m right of the centre lines.
"""

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from agents.learner.policies import POLICY_DIR, load_actor
from agents.registry import REGISTRY
from mjdrive.roads import make_town
from mjdrive.sensors import BEAM_RAY_SPACING, beam_rays
from mjdrive.tasks import RayConfig, make_task
from mjdrive.tasks.base import COMPLETED, RUNNING
from mjdrive.tasks.gap_follow import free_lengths, gap_heading
from mjdrive.tasks.rays import KEEP, LEFT, OBSERVATION_KEY, RIGHT, RayTask, fan_angles, memory_names
from mjdrive.tasks.scan_memory import hit_points

ROUTE = RayConfig(parked_cars=0, cones=0, guidance="route", progress="route", goal=(2, 1))


@pytest.fixture(scope="module")
def graph():
    return make_town().street_graph


@pytest.fixture(scope="module")
def route_task():
    task = make_task("rays", ROUTE)
    yield task
    task.close()


def place(task: RayTask, x: float, y: float, yaw: float) -> None:
    """Put the car at (x, y) heading ``yaw`` at the task's speed, the heading command on it and the
    task's last distances taken there (so that the next step's progress is judged from here)."""
    world = task.world
    world.car.place(world.data, x, y, yaw, task.config.speed)
    task._heading_command = yaw
    task._distance = task._goal_distance()
    task._update_route()


def test_street_routes_are_the_grids_shortest_paths(graph):
    goal = graph.index((3, 3))
    assert len(graph.nodes) == 16 and len(graph.edges) == 24
    assert graph.distance[graph.index((0, 0)), goal] == pytest.approx(420.0)
    # 30 m along the south street from (0, 0), in its eastbound lane: 40 m to (1, 0), then 2 + 3 streets.
    _, distance, first = graph.route([30.0, -1.75], goal)
    assert distance == pytest.approx(40.0 + 5 * 70.0) and graph.nodes[first] == (1, 0)
    # Never shorter than the straight line (less the offset from the centre line), on every street.
    rng = np.random.default_rng(0)
    for _ in range(200):
        edge = rng.integers(len(graph.edges))
        a, b = graph.centres[graph.edges[edge]]
        offset = rng.uniform(-1.75, 1.75)
        normal = np.array([-(b - a)[1], (b - a)[0]]) / 70.0
        xy = a + rng.uniform(0.0, 1.0) * (b - a) + offset * normal
        g = rng.integers(len(graph.nodes))
        straight = np.hypot(*(graph.centres[g] - xy))
        assert graph.route(xy, g)[1] >= straight - abs(offset) - 1e-9


def test_the_route_look_ahead_follows_the_street_and_turns_at_the_junction(graph):
    goal = graph.index((2, 1))  # (140, 70): east along the south street, then left (north) at (2, 0)
    point, distance, _ = graph.route([100.0, -1.75], goal, ahead=12.0)
    assert point == pytest.approx([112.0, 0.0]) and distance == pytest.approx(40.0 + 70.0)
    point, distance, _ = graph.route([135.0, -1.75], goal, ahead=12.0)  # 5 m before the junction
    assert point == pytest.approx([140.0, 7.0]) and distance == pytest.approx(75.0)
    point, distance, _ = graph.route([135.0, -1.75], goal, ahead=200.0)  # past the goal: the goal
    assert point == pytest.approx([140.0, 70.0])


def test_route_bearing_and_distance_observed(route_task):
    task = route_task
    task.reset(0)
    spec = task.observation_specs[OBSERVATION_KEY]
    assert spec.names == ("ray_centre", "ray_left", "ray_right", "route_bearing", "route_distance")
    place(task, 100.0, -1.75, 0.0)  # heading east on the south street, the route straight on
    _, _, _, bearing, distance = task.observe()[OBSERVATION_KEY]
    assert bearing == pytest.approx(np.arctan2(1.75, 12.0), abs=1e-3)  # a little left, onto the centre line
    assert distance == pytest.approx(110.0, abs=1e-3)
    straight = np.hypot(140.0 - 100.0, 70.0 + 1.75)
    assert distance >= straight  # the straight-line bearing would point 62 degrees left, into the block
    place(task, 135.0, -1.75, 0.0)  # 5 m before the junction where the route turns left
    _, _, _, bearing, distance = task.observe()[OBSERVATION_KEY]
    assert bearing == pytest.approx(np.arctan2(7.0 + 1.75, 5.0), abs=1e-3)  # 60 degrees left
    assert distance == pytest.approx(75.0, abs=1e-3)
    place(task, 100.0, 1.75, np.pi)  # westbound, away from the route: it lies behind the car
    assert abs(task.observe()[OBSERVATION_KEY][3]) > np.radians(160)


def test_observation_names_say_the_guidance():
    names = {g: RayTask.policy_specs(RayConfig(guidance=g))[OBSERVATION_KEY].names[3:]
             for g in ("bearing", "route", "both")}
    assert names == {"bearing": ("bearing", "distance"), "route": ("route_bearing", "route_distance"),
                     "both": ("bearing", "distance", "route_bearing", "route_distance")}
    with pytest.raises(ValueError, match="RayConfig.guidance"):
        RayConfig(guidance="gps").validate()
    with pytest.raises(ValueError, match="RayConfig.progress"):
        RayConfig(progress="manhattan").validate()
    # Seed 001's policy (issue 7) was trained with the straight-line bearing, and still loads as such.
    _, policy = load_actor(POLICY_DIR / "rays_dqn_seed0.pt", "rays")
    assert policy.observation_names[3:] == ["bearing", "distance"]


def test_route_progress_pays_driving_along_the_route_and_charges_the_other_way(route_task):
    task, cfg = route_task, route_task.config
    task.reset(0)
    place(task, 90.0, -1.75, 0.0)  # eastbound, towards (2, 0) where the route turns
    for _ in range(3):
        result = task.step(KEEP)
        assert result.reward_terms["progress"] == cfg.closer_reward and result.info["reason"] == RUNNING
    assert result.info["route_distance"] < 120.0 - 3 * 0.4 * cfg.speed * 0.8
    place(task, 90.0, 1.75, np.pi)  # westbound: away from the route's next junction
    for _ in range(3):
        result = task.step(KEEP)
        assert result.reward_terms["progress"] == cfg.farther_reward and result.info["reason"] == RUNNING


def test_goal_range_draws_the_destination_by_route_distance():
    task = make_task("rays", replace(ROUTE, goal_range=(110.0, 135.0)))
    try:
        goals = set()
        for seed in range(8):
            task.reset(seed)  # from 8-18 m along the south street: (2, 0) and (1, 1) are 122-132 m away
            goals.add(tuple(task.goal))
            assert 110.0 <= task.observe()[OBSERVATION_KEY][4] <= 135.0
        assert goals == {(140.0, 0.0), (70.0, 70.0)}
    finally:
        task.close()


def test_a_round_trip_switches_the_destination_back_and_forth():
    cfg = RayConfig(parked_cars=0, cones=0, goal=(1, 0), round_trip=True, guidance="both", max_decisions=50)
    task = make_task("rays", cfg)
    try:
        task.reset(0)
        place(task, 64.0, -1.75, 0.0)  # 6 m from the destination (70, 0)
        result = task.step(KEEP)
        assert result.reward_terms["goal"] == cfg.goal_reward and not result.terminated
        assert result.info["legs"] == 1 and list(task.goal) == [0.0, 0.0]  # now back to the start corner
        assert result.info["distance"] > 60.0
        assert result.observations[OBSERVATION_KEY][4] == pytest.approx(result.info["distance"], abs=1e-3)
        assert result.observations[OBSERVATION_KEY][6] == pytest.approx(result.info["route_distance"], abs=1e-3)
        result = task.step(KEEP)  # still heading east, away from the new destination
        assert result.reward_terms["goal"] == 0.0 and result.reward_terms["progress"] == cfg.farther_reward
        place(task, 6.0, 1.75, np.pi)  # by the start corner, westbound
        result = task.step(KEEP)
        assert result.info["legs"] == 2 and list(task.goal) == [70.0, 0.0] and result.info["reason"] == RUNNING
        task.reset(1)
        assert task.legs == 0 and list(task.goal) == [70.0, 0.0]
    finally:
        task.close()
    # Without a round trip, reaching the destination ends the episode as before.
    task = make_task("rays", replace(cfg, round_trip=False))
    try:
        task.reset(0)
        place(task, 64.0, -1.75, 0.0)
        result = task.step(KEEP)
        assert result.terminated and result.info["reason"] == COMPLETED and result.info["legs"] == 1
    finally:
        task.close()


def test_the_far_corner_start_drives_the_trip_the_other_way():
    task = make_task("rays", RayConfig(parked_cars=0, cones=0, start="far_corner", guidance="both"))
    try:
        observation = task.reset(0)[OBSERVATION_KEY]
        x, y, yaw = task.world.car.pose(task.world.data)
        assert 190.0 < x < 203.0 and y == pytest.approx(211.75, abs=0.1) and abs(abs(yaw) - np.pi) < 0.1
        assert list(task.goal) == [0.0, 0.0]
        assert observation[6] == pytest.approx(x - 140.0 + 5 * 70.0, abs=0.1)  # route: west, then south
        assert abs(observation[5]) < 0.2  # straight on along the north street
    finally:
        task.close()


def test_an_evaluation_runs_from_the_far_corner_on_request_and_refuses_to_change_a_policys_inputs():
    import argparse

    from agents.evaluation.commands import load_policy

    record = REGISTRY["rays"]
    shipped = load_policy(record, argparse.Namespace(random=False, checkpoint=None, task_overrides=[]))
    assert shipped.config.start == "corner"  # trained from anywhere, evaluated from its corner
    far = load_policy(record, argparse.Namespace(random=False, checkpoint=None,
                                                 task_overrides=["task.start=far_corner"]))
    assert far.config.start == "far_corner" and far.config.guidance == shipped.config.guidance
    assert shipped.config.guidance != "both"
    with pytest.raises(ValueError, match="changes the inputs"):  # the shipped policy reads one guidance, not both
        load_policy(record, argparse.Namespace(random=False, checkpoint=None, task_overrides=["task.guidance=both"]))
    with pytest.raises(ValueError, match="task.KEY=VALUE"):
        load_policy(record, argparse.Namespace(random=False, checkpoint=None, task_overrides=["dqn.lr=1"]))


def test_more_beams_see_a_cone_beside_the_path_that_seed_001s_three_pass():
    five = (0.0, np.radians(15.0), np.radians(-15.0), np.radians(30.0), np.radians(-30.0))
    task = make_task("rays", RayConfig(parked_cars=0, cones=1, ray_angles=five))
    try:
        task.reset(0)
        names = task.observation_specs[OBSERVATION_KEY].names
        assert names == ("ray_+0deg", "ray_+15deg", "ray_-15deg", "ray_+30deg", "ray_-30deg", "bearing", "distance")
        world = task.world
        place(task, 100.0, -1.75, 0.0)  # heading east along the south street's lane
        world.set_cone_positions(np.zeros((1, 2)), active=np.array([False]))
        mujoco.mj_forward(world.model, world.data)
        clear = task.observe()[OBSERVATION_KEY][:5]
        bumper = 100.0 + world.ego_front
        along = 6.0  # m along the +15 degree beam: 1.55 m left of the car's centre line, 5.8 m ahead
        world.set_cone_positions(np.array([[bumper + along * np.cos(five[1]), -1.75 + along * np.sin(five[1])]]))
        mujoco.mj_forward(world.model, world.data)
        seen = task.observe()[OBSERVATION_KEY][:5]
        assert 5.0 < seen[1] < along + 0.05 < clear[1]  # the cone's near side, on the 15 degree beam
        assert np.allclose(seen[[0, 2, 3, 4]], clear[[0, 2, 3, 4]])  # the other four, seed 001's three among them
    finally:
        task.close()


@pytest.mark.parametrize("angles", [(), (0.0, 2.0), (0.1, 0.1), (0.0, -0.0), (0.185, 0.199)])
def test_beam_angles_outside_the_range_or_repeated_are_refused_naming_the_field(angles):
    with pytest.raises(ValueError, match="RayConfig.ray_angles"):
        RayConfig(ray_angles=angles).validate()


def test_the_heading_lead_input_reads_the_command_the_actions_turn():
    task = make_task("rays", replace(ROUTE, observe_lead=True))
    try:
        task.reset(0)
        spec = task.observation_specs[OBSERVATION_KEY]
        assert spec.names[-1] == "heading_lead" and spec.high[-1] == pytest.approx(np.radians(60.0))
        place(task, 100.0, -1.75, 0.0)  # heading east along the south street's lane
        assert task.observe()[OBSERVATION_KEY][-1] == pytest.approx(0.0, abs=1e-6)
        task.apply(2)  # LEFT: the command leads the heading by 20 degrees before the car turns
        assert task.observe()[OBSERVATION_KEY][-1] == pytest.approx(np.radians(20.0), abs=1e-4)
        leads = []
        for _ in range(3):  # keeping the command, the car turns onto it and the lead falls towards 0
            task.step(KEEP)
            yaw = task.world.car.pose(task.world.data)[2]
            leads.append(float(task.observe()[OBSERVATION_KEY][-1]))
            assert leads[-1] == pytest.approx(np.radians(20.0) - yaw, abs=1e-4)
        assert 0.0 <= leads[-1] < leads[0] < np.radians(20.0)
    finally:
        task.close()


@pytest.mark.parametrize("yaw, turn, clearance", [(0.0, KEEP, False), (-0.5, 2, False), (0.5, 1, False),
                                                   (0.5, 1, True)])  # 2: LEFT, 1: RIGHT; the shield's planner aside
def test_the_guide_reward_pays_the_turn_towards_the_route_ahead(yaw, turn, clearance):
    task = make_task("rays", replace(ROUTE, guide_reward=0.3, clearance=clearance))
    try:
        task.reset(0)
        place(task, 100.0, -1.75, yaw)  # on the south street; the route runs on east to (2, 0), then north
        task._update_route()
        assert task.guide_action() == turn
        for action in (KEEP, 1, 2):
            place(task, 100.0, -1.75, yaw)
            task._update_route()
            result = task.step(action)
            assert result.reward_terms["guide"] == pytest.approx(0.3 if action == turn else 0.0)
            assert result.info["guide_action"] == turn
    finally:
        task.close()


def test_a_wide_beam_sees_a_cone_in_the_cars_path_that_the_thin_beams_pass():
    thin = make_task("rays", RayConfig(parked_cars=0, cones=1))
    wide = make_task("rays", RayConfig(parked_cars=0, cones=1, beam_width=np.radians(10.0)))
    try:
        changes = []
        for task in (thin, wide):
            task.reset(0)
            place(task, 100.0, -1.75, 0.0)  # heading east along the south street's lane
            world = task.world
            world.set_cone_positions(np.zeros((1, 2)), active=np.array([False]))
            mujoco.mj_forward(world.model, world.data)
            clear = task.observe()[OBSERVATION_KEY][:3]  # the curbs, where the beams reach them
            ahead, beside = 8.0, 0.5  # m: 3.6 degrees off the centre beam, within the car's 1.8 m path
            world.set_cone_positions(np.array([[100.0 + world.ego_front + ahead, -1.75 + beside]]))
            mujoco.mj_forward(world.model, world.data)
            changes.append((clear, task.observe()[OBSERVATION_KEY][:3]))
        (thin_clear, thin_seen), (wide_clear, wide_seen) = changes
        assert np.array_equal(thin_seen, thin_clear)  # the thin lines at 0 and +-30 degrees pass the cone
        assert wide_clear[0] == 20.0 and ahead - 0.5 < wide_seen[0] < ahead + 0.1  # the wide centre beam (-5 to +5 degrees) sees it
        assert np.array_equal(wide_seen[1:], wide_clear[1:])  # the side beams (25 to 35 degrees) do not
    finally:
        thin.close()
        wide.close()


def test_beam_rays_span_each_beam_at_most_a_degree_apart():
    beam_of_ray, directions = beam_rays((0.0, 0.5), np.radians(30.0))
    angles = np.arctan2(directions[:, 1], directions[:, 0])
    for beam, centre in enumerate((0.0, 0.5)):
        mine = np.sort(angles[beam_of_ray == beam])
        assert mine[0] == pytest.approx(centre - np.radians(15.0)) and mine[-1] == pytest.approx(centre + np.radians(15.0))
        assert np.diff(mine).max() <= BEAM_RAY_SPACING + 1e-12 and BEAM_RAY_SPACING <= np.radians(1.0)
    single, one = beam_rays((0.0, 0.5), 0.0)
    assert list(single) == [0, 1] and np.allclose(np.arctan2(one[:, 1], one[:, 0]), (0.0, 0.5))


def test_following_the_gap_takes_the_free_heading_nearest_the_bearing():
    angles = np.radians(np.arange(-90.0, 91.0, 3.0))
    ranges = np.full(len(angles), 20.0)
    headings = np.radians(np.arange(-60.0, 60.5, 2.0))
    assert np.all(free_lengths(ranges, angles, headings, 20.0, 1.5) == 20.0)  # nothing read: all free
    assert gap_heading(ranges, angles, np.radians(9.0), 20.0, 1.5, 10.0) == pytest.approx(np.radians(8.0))
    ahead = int(np.argmin(np.abs(angles)))
    ranges[ahead] = 6.0  # a thing 6 m straight ahead, 0.3 m right of the line
    ranges[ahead - 1] = 6.0 / np.cos(angles[ahead - 1])
    free = free_lengths(ranges, angles, headings, 20.0, 1.5)
    assert free[np.argmin(np.abs(headings))] == pytest.approx(6.0)  # straight on meets it at 6 m
    assert np.all(free[np.abs(np.sin(headings) * 6.0) > 1.5 + 0.4] == 20.0)  # headings passing it 1.9 m off
    wanted = gap_heading(ranges, angles, 0.0, 20.0, 1.5, 10.0)
    assert np.radians(14.0) <= wanted <= np.radians(30.0)  # the nearest free heading passes it on the left
    ranges[:] = 5.0  # no heading free for 10 m: the freest one, towards the things read farthest
    ranges[angles > np.radians(40.0)] = 8.0
    assert gap_heading(ranges, angles, 0.0, 20.0, 1.5, 10.0) > np.radians(40.0)


def test_the_gap_guide_turns_from_a_cone_in_the_cars_path_that_the_route_guide_drives_into():
    scan = fan_angles(90.0, 3.0)
    assert len(scan) == 61 and scan[0] == pytest.approx(-np.pi / 2) and scan[-1] == pytest.approx(np.pi / 2)
    route = make_task("rays", replace(ROUTE, cones=1, ray_angles=scan, guide_reward=0.3))
    gap = make_task("rays", replace(ROUTE, cones=1, ray_angles=scan, guide_reward=0.3, guide="gap"))
    try:
        for cone in (False, True):
            guides = []
            for task in (route, gap):
                task.reset(0)
                world = task.world
                if cone:  # 5 m ahead of the bumper, 0.3 m right of the car's line
                    world.set_cone_positions(np.array([[100.0 + world.ego_front + 5.0, -2.05]]))
                else:
                    world.set_cone_positions(np.zeros((1, 2)), active=np.array([False]))
                place(task, 100.0, -1.75, 0.0)  # heading east along the south street's lane
                mujoco.mj_forward(world.model, world.data)
                task.observe()  # the beams' readings the gap guide turns by
                guides.append(task.guide_action())
            assert guides == ([KEEP, KEEP] if not cone else [KEEP, LEFT])
        result = gap.step(LEFT)  # the cone still in its path: the gap guide's turn is paid
        assert result.info["guide_action"] == LEFT and result.reward_terms["guide"] == pytest.approx(0.3)
    finally:
        route.close()
        gap.close()


def test_the_plan_guides_arcs_predict_where_the_simulated_car_goes():
    task = make_task("rays", replace(ROUTE, guide="plan"))
    try:
        task.reset(0)
        world = task.world
        place(task, 80.0, -1.75, 0.0)
        task._heading_command = 0.0
        mujoco.mj_forward(world.model, world.data)
        actions = (LEFT, KEEP, RIGHT, RIGHT)
        predicted = task.planner.poses(lead=0.0)[int(np.flatnonzero((task.planner.sequences == actions).all(axis=1))[0])]
        for action in actions:
            task.step(action)
        x, y, yaw = world.car.pose(world.data)
        assert predicted[-1, :2] == pytest.approx([x - 80.0, y + 1.75], abs=0.3)  # 4.8 m driven
        assert predicted[-1, 2] == pytest.approx(yaw, abs=0.08)
        assert abs(predicted[-1, 1]) > 0.3  # the sequence does bend the path
    finally:
        task.close()


def test_the_scan_memory_keeps_a_cone_beside_the_body_after_the_beams_have_passed_it():
    scan = fan_angles(90.0, 3.0)
    remembering = make_task("rays", replace(ROUTE, cones=1, ray_angles=scan, scan_memory=6))
    try:
        rings = {}
        for cone in (True, False):
            remembering.reset(0)
            world = remembering.world
            cone_xy = np.array([100.0 + world.ego_front + 2.0, -3.25])  # ahead, 1.5 m right of the car's line
            world.set_cone_positions(cone_xy[None, :], active=np.array([cone]))
            place(remembering, 100.0, -1.75, 0.0)
            remembering._heading_command = 0.0
            mujoco.mj_forward(world.model, world.data)
            remembering.observe()
            for _ in range(3):  # 3.6 m on: the cone is beside the car, behind its bumper
                result = remembering.step(KEEP)
            names = remembering.observation_specs[OBSERVATION_KEY].names
            observation = dict(zip(names, result.observations[OBSERVATION_KEY], strict=True))
            x, y, _ = world.car.pose(world.data)
            local = cone_xy - np.array([x, y])  # the car heads east: car frame = world axes
            beams = np.array([observation[f"ray_{a + 0.0:+.0f}deg"] for a in np.degrees(scan)])
            rings[cone] = np.array([observation[name] for name in memory_names()])
        assert local[0] < world.ego_front  # behind the bumper the beams start from
        assert np.hypot(*(hit_points(beams, np.array(scan), 20.0, world.ego_front) - local).T).min() > 0.5  # no beam reads it
        sector = int(np.floor((np.arctan2(local[1], local[0]) + np.pi) / np.radians(5.0)))
        assert rings[True][sector] == pytest.approx(np.hypot(*local), abs=0.2)  # the ring still holds it
        assert rings[False][sector] > rings[True][sector] + 0.3  # without the cone: the curb, farther off
    finally:
        remembering.close()


def test_the_plan_guide_drives_round_a_cone_on_its_line_that_the_route_guide_hits():
    scan = fan_angles(90.0, 3.0)
    outcomes = {}
    for guide, memory in (("route", 6), ("plan", 0), ("plan", 6)):  # the plan guide on the beams, then on the memory
        task = make_task("rays", replace(ROUTE, cones=1, ray_angles=scan, scan_memory=memory, guide=guide))
        try:
            task.reset(0)
            world = task.world
            world.set_cone_positions(np.array([[115.0, -1.95]]))  # 0.2 m right of the lane's centre
            place(task, 100.0, -1.75, 0.0)
            task._heading_command = 0.0
            mujoco.mj_forward(world.model, world.data)
            task.observe()
            for _ in range(20):  # 24 m: past the cone
                result = task.step(task.guide_action())
                if result.terminated:
                    break
            outcomes[guide, memory] = (task._hit, float(world.car.pose(world.data)[0]))
        finally:
            task.close()
    assert outcomes["route", 6][0]  # the route guide does not see it
    for memory in (0, 6):
        assert not outcomes["plan", memory][0] and outcomes["plan", memory][1] > 120.0  # the plan guide passed it


@pytest.mark.parametrize("field, value", [("guide", "nearest"), ("gap_half_width", 0.1), ("gap_clearance", 25.0),
                                          ("plan_horizon", 6), ("plan_margin", 2.0), ("scan_memory", 21),
                                          ("ray_angles", tuple(np.radians(np.arange(-91.0, 91.0, 1.0))))])
def test_gap_guide_settings_outside_their_range_are_refused_naming_the_field(field, value):
    with pytest.raises(ValueError, match=f"RayConfig.{field}"):
        replace(RayConfig(), **{field: value}).validate()
