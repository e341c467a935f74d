"""Road geometry: exact projection on lines and arcs, lanes, routes and layouts."""

import numpy as np
import pytest

from mjdrive.roads import (HighwayConfig, Path, Segment, TownConfig, make_highway, make_network,
                           make_town, wrap_angle)
from mjdrive.roads.highway import lane_offset
from mjdrive.roads.town import STRAIGHT_ROUTES


def s_curve() -> Path:
    """Straight 20 m, left arc R=15 over 90 deg, right arc R=30 over 60 deg, straight 10 m."""
    first = Segment(1.0, -2.0, 0.3, 20.0)
    left = Segment.following(first, 15.0 * np.pi / 2, 1 / 15.0)
    right = Segment.following(left, 30.0 * np.pi / 3, -1 / 30.0)
    return Path([first, left, right, Segment.following(right, 10.0)])


def test_projection_recovers_s_and_d_on_lines_and_arcs():
    path = s_curve()
    rng = np.random.default_rng(0)
    s = rng.uniform(0.0, path.length, 2000)
    d = rng.uniform(-5.0, 5.0, 2000)
    s_hat, d_hat, dist = path.project(path.frame_at(s, d))
    np.testing.assert_allclose(s_hat, s, atol=1e-9)
    np.testing.assert_allclose(d_hat, d, atol=1e-9)
    np.testing.assert_allclose(dist, np.abs(d), atol=1e-9)


def test_arc_points_lie_on_the_circle_and_headings_turn_with_curvature():
    arc = Path([Segment(0.0, 0.0, 0.0, 10.0 * np.pi, 0.1)])  # half circle of radius 10, centre (0, 10)
    s = np.linspace(0.0, arc.length, 50)
    xy = arc.position(s)
    np.testing.assert_allclose(np.hypot(xy[:, 0], xy[:, 1] - 10.0), 10.0, atol=1e-12)
    np.testing.assert_allclose(arc.end, [0.0, 20.0], atol=1e-12)
    np.testing.assert_allclose(wrap_angle(arc.heading(s) - 0.1 * s), 0.0, atol=1e-12)


def test_offset_of_an_arc_is_the_concentric_arc():
    path = s_curve()
    left = path.offset(2.0)
    # Every point of the offset path is 2 m left of the original, at matching progress.
    s, d, _ = path.project(left.sample(0.5)[1])
    np.testing.assert_allclose(d, 2.0, atol=1e-9)
    assert left.segments[1].curvature == pytest.approx(1 / 13.0)
    assert left.segments[2].curvature == pytest.approx(-1 / 32.0)
    assert left.length == pytest.approx(path.length - 2.0 * np.pi / 2 + 2.0 * np.pi / 3)


def test_window_disambiguates_a_path_that_comes_back():
    # A hairpin: out along y=0, a half circle, back along y=10.
    out = Segment(0.0, 0.0, 0.0, 50.0)
    turn = Segment.following(out, 5.0 * np.pi, 0.2)
    path = Path([out, turn, Segment.following(turn, 50.0)])
    point = np.array([[25.0, 4.0]])  # 4 m from the way out, 6 m from the way back
    s_near, d_near, _ = path.project(point)
    assert s_near[0] == pytest.approx(25.0) and d_near[0] == pytest.approx(4.0)
    s_back, d_back, _ = path.project(point, s_min=path.length - 40.0, s_max=path.length)
    assert s_back[0] == pytest.approx(path.length - 25.0) and d_back[0] == pytest.approx(6.0)


def test_town_routes_are_continuous_and_turn():
    town = make_town()
    assert len(town.routes) == 7
    turn_signs = set()
    for index, route in enumerate(town.routes):
        for a, b in zip(route.lanes[:-1], route.lanes[1:]):
            assert b.id in town.successors[a.id]
            np.testing.assert_allclose(a.path.end, b.path.start, atol=1e-9)
            assert wrap_angle(a.path.heading([a.length])[0] - b.path.heading([0.0])[0]) == pytest.approx(0.0, abs=1e-9)
        curvatures = np.concatenate([lane.path.k for lane in route.lanes])
        if index in STRAIGHT_ROUTES:  # seed 003's lane following: straight through two junctions
            assert np.all(curvatures == 0) and len(route.lanes) == 5, route.name
            continue
        assert np.any(curvatures != 0), f"{route.name} has no turn"
        turn_signs |= set(np.sign(curvatures[curvatures != 0]))
    assert turn_signs == {-1.0, 1.0}, "the routes should include left and right turns"


def test_town_frenet_reads_offsets_and_heading_errors_along_every_route():
    town = make_town()
    for route in town.routes:
        s, xy, heading = route.waypoints(1.0)
        offset = np.where(np.arange(len(s)) % 2 == 0, 0.7, -0.4)
        poses = np.c_[route.path.frame_at(s, offset), heading + 0.25]
        state = town.frenet(route, poses, s_hint=s)
        np.testing.assert_allclose(state.s, s, atol=1e-9)
        np.testing.assert_allclose(state.d, offset, atol=1e-9)
        np.testing.assert_allclose(state.phi, 0.25, atol=1e-9)
        assert state.on_road.all(), f"{route.name}: a lane point is off the road"
        np.testing.assert_array_equal(state.lane_id, route.lane_at(s))


def test_town_lanes_are_right_hand_and_located_by_direction():
    town = make_town()
    config = TownConfig()
    # On the street y = 0 between nodes (0,0) and (1,0): eastbound at y = -1.75, westbound at +1.75.
    x = 0.5 * config.pitch
    lane_ids, s, d = town.locate(np.array([[x, -1.5, 0.0], [x, 1.5, np.pi], [x, -1.5, np.pi]]))
    assert town.lane(lane_ids[0]).name == "street (0, 0)->(1, 0)"
    assert town.lane(lane_ids[1]).name == "street (1, 0)->(0, 0)"
    assert lane_ids[2] == -1  # driving west in the eastbound lane: no lane goes that way there
    assert d[0] == pytest.approx(0.25) and d[1] == pytest.approx(0.25)


def test_on_road_matches_the_layout():
    town = make_town()
    c = TownConfig()
    pitch, h, r = c.pitch, c.lane_width, c.corner_radius
    corner_centre = pitch + h + r  # centre of the rounded curb of block (1, 1)'s corner
    diagonal = np.sqrt(0.5)
    points = np.array([
        [0.5 * pitch, 0.0],            # street centre line
        [0.5 * pitch, h + 0.5],        # on the sidewalk beside the street
        [0.5 * pitch, 0.5 * pitch],    # middle of a block
        [corner_centre - (r - 0.3) * diagonal] * 2,  # just inside the rounded curb
        [corner_centre - (r + 0.3) * diagonal] * 2,  # just outside it: the road's corner
    ])
    np.testing.assert_array_equal(town.layout.on_road(points), [True, False, False, False, True])


def test_highway_lanes_are_parallel_and_numbered_from_the_left():
    config = HighwayConfig(num_lanes=4)
    highway = make_highway(config)
    assert [lane_offset(config, i) for i in range(4)] == [6.0, 2.0, -2.0, -6.0]
    ref = highway.lanes[0].path
    for lane in highway.lanes[1:]:
        s, d, _ = ref.project(lane.path.sample(5.0)[1])
        np.testing.assert_allclose(d, -lane.id * config.lane_width, atol=1e-9)
    curvature = np.concatenate([lane.path.k for lane in highway.lanes])
    assert np.abs(curvature).max() == pytest.approx(1 / (config.curve_radius - 6.0))


def test_bad_configs_name_the_field_and_range():
    with pytest.raises(ValueError, match=r"TownConfig.blocks_x must be in \[3, 12\]"):
        make_town(TownConfig(blocks_x=1))
    with pytest.raises(ValueError, match=r"HighwayConfig.num_lanes must be in \[1, 8\]"):
        make_highway(HighwayConfig(num_lanes=0))
    with pytest.raises(ValueError, match=r"scene must be one of \['highway', 'town'\]"):
        make_network("moon")
    with pytest.raises(IndexError, match=r"route must be an integer in \[0, 6\]"):
        make_town().route(7)
