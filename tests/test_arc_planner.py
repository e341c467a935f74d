"""The ray task's planning guide and scan memory, as pure numpy: arcs, footprints, remembered hits.

Car frame: x forward, y to the left (m), origin at the chassis origin; the task's car is 4.5 m
long (2.3 m ahead of the origin, 2.2 m behind) and 1.8 m wide.
"""

import numpy as np
import pytest

from mjdrive.tasks.arc_planner import ArcModel, ArcPlanner
from mjdrive.tasks.scan_memory import ScanMemory, hit_points, polar_ranges, sector_centres

KEEP, RIGHT, LEFT = 0, 1, 2
MODEL = ArcModel(turns=(0.0, -np.radians(20.0), np.radians(20.0)), speed=3.0, decision_period=0.4, steer_gain=3.0,
                 max_heading_lead=np.radians(60.0), wheelbase=2.7, max_steer=0.558, rear_axle=-1.35,
                 front=2.3, rear=-2.2, half_width=0.9)


@pytest.fixture(scope="module")
def planner():
    return ArcPlanner(MODEL, horizon=4, margin=0.3)


def test_the_arcs_run_straight_when_kept_and_bend_the_way_the_turns_go(planner):
    poses = planner.poses(lead=0.0)
    assert poses.shape == (81, 16, 3)  # 3^4 sequences, four 0.1 s steps per 0.4 s decision
    straight = poses[0]  # KEEP x 4
    assert np.allclose(straight[:, 1:], 0.0) and straight[-1, 0] == pytest.approx(3.0 * 1.6)
    lefts = poses[np.flatnonzero((planner.sequences == LEFT).all(axis=1))[0]]
    rights = poses[np.flatnonzero((planner.sequences == RIGHT).all(axis=1))[0]]
    assert lefts[-1, 1] > 1.0 and lefts[-1, 2] > np.radians(45.0)  # turned left, heading up to the clamp
    assert rights[-1, 1] == pytest.approx(-lefts[-1, 1]) and rights[-1, 2] == pytest.approx(-lefts[-1, 2])
    assert np.all(np.hypot(*np.diff(straight[:, :2], axis=0).T) == pytest.approx(0.3))  # 3 m/s x 0.1 s


def test_a_point_on_the_path_blocks_it_and_one_beside_the_footprint_does_not(planner):
    poses = planner.poses(lead=0.0)  # sequence 0 keeps on: the bumper reaches 2.3 + 4.8 m
    assert planner.clear_steps(poses, np.array([[5.0, 0.5]]))[0] < 16  # inside the grown footprint's sweep
    assert planner.clear_steps(poses, np.array([[5.0, 1.3]]))[0] == 16  # 0.9 + 0.3 m beside: clear
    assert planner.clear_steps(poses, np.array([[5.0, 1.1]]))[0] < 16  # within the 0.3 m margin
    assert planner.clear_steps(poses, np.zeros((0, 2)))[0] == 16


def test_the_planner_keeps_on_to_a_goal_ahead_and_turns_towards_one_aside(planner):
    assert planner.plan(np.zeros((0, 2)), np.array([12.0, 0.0]), lead=0.0) == KEEP
    assert planner.plan(np.zeros((0, 2)), np.array([8.0, 6.0]), lead=0.0) == LEFT
    assert planner.plan(np.zeros((0, 2)), np.array([8.0, -6.0]), lead=0.0) == RIGHT


def test_the_planner_swerves_round_a_cone_on_its_line_and_not_into_one_beside_its_body(planner):
    cone = np.array([[5.0, -0.2]])  # 2.7 m ahead of the bumper, just right of the car's line
    clear = planner.clear_steps(planner.poses(lead=0.0), cone)
    assert not np.any(clear[planner.sequences[:, 0] == KEEP] == 16)  # too near to keep on for a decision
    assert planner.plan(cone, np.array([12.0, 0.0]), lead=0.0) == LEFT  # clear, and the nearer side of the goal
    beside = np.array([[x, -1.4] for x in np.arange(-2.0, 2.0, 0.1)])  # a row 0.5 m beside the right flank
    assert planner.plan(beside, np.array([6.0, -6.0]), lead=0.0) != RIGHT  # the goal is right, the flank is not free
    assert planner.plan(np.zeros((0, 2)), np.array([6.0, -6.0]), lead=0.0) == RIGHT


def test_each_actions_clearance_is_its_best_sequences_time_clear_of_the_hits(planner):
    cone = np.array([[5.0, -0.2]])  # as above: keeping on reaches it within the horizon
    poses = planner.poses(lead=0.0)
    for margin in (0.3, 0.6):
        clearance = planner.clearance(cone, lead=0.0, margin=margin)
        clear = planner.clear_steps(poses, cone, margin)
        for first in (KEEP, RIGHT, LEFT):  # 0.1 s per step checked
            assert clearance[first] == pytest.approx(0.1 * clear[planner.sequences[:, 0] == first].max())
    assert planner.horizon_time == pytest.approx(1.6)
    clearance = planner.clearance(cone, lead=0.0)  # the planner's own margin, 0.3 m
    assert clearance[KEEP] < 1.6 and clearance[LEFT] == pytest.approx(1.6)
    assert np.allclose(planner.clearance(np.zeros((0, 2)), lead=0.0), 1.6)
    side = np.array([[4.0, 1.5]])  # 0.6 m beside the left flank: clear at a 0.3 m margin, not at 0.7
    assert planner.clearance(side, lead=0.0)[KEEP] == pytest.approx(1.6)
    assert planner.clearance(side, lead=0.0, margin=0.7)[KEEP] < 1.6


def test_with_nothing_clear_the_planner_takes_the_path_that_stays_clear_longest(planner):
    across = np.arange(-3.0, 3.05, 0.1)
    wall = np.column_stack([4.5 + 0.5 * across, across])  # across the road, nearer on the right (3 m to 6 m ahead)
    sides = [[x, y] for x in np.arange(-2.0, 7.0, 0.1) for y in (-3.0, 3.0)]
    boxed = np.vstack([wall, sides])
    clear = planner.clear_steps(planner.poses(lead=0.0), boxed)
    assert clear.max() < 16  # boxed in
    longest = [clear[planner.sequences[:, 0] == action].max() for action in (KEEP, RIGHT, LEFT)]
    assert longest[2] > max(longest[0], longest[1])  # turning left, towards the wall's far end, lasts longest
    assert planner.plan(boxed, np.array([12.0, -5.0]), lead=0.0) == LEFT  # though the goal lies to the right


def test_the_scan_memory_keeps_a_hit_in_place_as_the_car_drives_past_it():
    memory = ScanMemory(scans=2)
    points = hit_points(np.array([5.0, 20.0]), np.array([-np.pi / 4, 0.0]), 20.0, origin_x=2.3)
    assert points.shape == (1, 2) and points[0] == pytest.approx([2.3 + 5.0 / np.sqrt(2), -5.0 / np.sqrt(2)])
    memory.add(points, np.array([10.0, 5.0, np.pi / 2]))  # heading north: the hit lies to the east
    world = np.array([10.0 + 5.0 / np.sqrt(2), 5.0 + 2.3 + 5.0 / np.sqrt(2)])
    later = np.array([10.0, 12.0, np.pi / 2])  # 7 m on
    assert memory.points(later)[0] == pytest.approx([world[1] - 12.0, -(world[0] - 10.0)])  # now behind the bumper
    memory.add(np.zeros((0, 2)), later)
    memory.add(np.zeros((0, 2)), later)
    assert len(memory.points(later)) == 0  # two scans on, it is forgotten


def test_the_ring_holds_the_nearest_hit_per_sector_round_the_car():
    centres = sector_centres(72)
    assert centres[0] == pytest.approx(-np.pi + np.radians(2.5)) and np.diff(centres) == pytest.approx(np.radians(5.0))
    points = np.array([[-3.0, -3.0], [-6.0, -6.0], [0.0, 2.0], [30.0, 0.1]])  # behind right twice, left, far ahead
    ring = polar_ranges(points, 72, max_range=20.0)
    behind_right = int(np.argmin(np.abs(centres - np.radians(-135.0 + 2.5))))
    assert ring[behind_right] == pytest.approx(np.hypot(3.0, 3.0))  # the nearer of the two
    assert ring[int(np.argmin(np.abs(centres - np.radians(92.5))))] == pytest.approx(2.0)
    assert np.count_nonzero(ring < 20.0) == 2  # the far point reads as nothing, as a beam would
