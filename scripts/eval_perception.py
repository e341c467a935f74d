"""Perception error: d_obs from the rendered depth + segmentation against ground truth.

The ego drives its route at 10 m/s towards a parked car placed 70 m ahead in
its lane (shifted up to 0.6 m sideways and turned up to 5 degrees), with
distractor cars in the neighbouring lane (highway: same direction; town: the
opposing lane, which perception must drop). Every control step while the
obstacle is between 3 and 60 m ahead and visible (at least
``PerceptionConfig.min_pixels`` of its pixels in the image), perception's
d_obs is compared with the ground truth from the poses. Episodes are seeded;
rerun with:

    python scripts/eval_perception.py [--episodes 6] [--seed 0]
"""

from __future__ import annotations

import argparse

import numpy as np
from tqdm import tqdm

import mjdrive  # noqa: F401  (EGL before MuJoCo)
from mjdrive.controllers import FollowerConfig, RouteFollower
from mjdrive.perception import STATISTICS, EgoState, PerceptionConfig, ground_truth_d_obs, perceive
from mjdrive.sensors import SensorRig
from mjdrive.world import World

BINS = ((3.0, 10.0), (10.0, 20.0), (20.0, 40.0), (40.0, 60.0))
SCENES = {"highway": 1, "town": 0}  # scene -> route
DISTRACTORS = 3


def place_cars(world: World, rng: np.random.Generator, start: float) -> None:
    """The obstacle in the ego's lane 70 m ahead; distractors one lane to the left."""
    route = world.route
    s = start + world.ego_front + 70.0 + world.footprint[:, 0].max()
    x, y, yaw = route.start_pose(s)
    shift, turn = rng.uniform(-0.6, 0.6), rng.uniform(-0.09, 0.09)
    poses = [[x - shift * np.sin(yaw), y + shift * np.cos(yaw), yaw + turn]]
    opposing = world.network.name == "town"
    lane = world.network.lane(int(route.lane_at(np.array([s]))[0])).width
    for ahead in rng.uniform(10.0, 60.0, DISTRACTORS):
        xd, yd, yawd = route.start_pose(start + ahead)
        poses.append([xd - lane * np.sin(yawd), yd + lane * np.cos(yawd), yawd + (np.pi if opposing else 0.0)])
    world.set_mocap_poses(poses)


def run_episode(world: World, rig: SensorRig, route: int, rng, configs) -> list[tuple[float, ...]]:
    """Drive towards the obstacle; returns (ground truth, d_obs per config...) per step."""
    world.reset(route, s=10.0, speed=10.0)
    rig.reset()
    place_cars(world, rng, 10.0)
    follower = RouteFollower(world.route, world.car.params, FollowerConfig(cruise_speed=10.0))
    obstacle = np.flatnonzero(world.model.geom_bodyid == world.model.body("traffic/0/chassis").id)
    rows = []
    while world.time < 15.0:
        state = world.frenet()
        ego = EgoState.of(world)
        truth = ground_truth_d_obs(world.network, ego, world.traffic_footprints()[:1])
        if truth < 3.0:
            break
        if truth <= 60.0:
            frame = rig.render()
            if np.isin(frame.geom_ids, obstacle).sum() >= configs[0].min_pixels:
                rows.append((truth, *[perceive(frame, world.network, ego, c).d_obs for c in configs]))
        world.step(follower(ego.pose, world.car.speed(world.data), state.s[0], world.control_period))
    return rows


def table(name: str, rows: np.ndarray, labels: list[str]) -> None:
    truth = rows[:, 0]
    print(f"\n{name}: |d_obs - truth| (m), median / 95th percentile, per distance bin")
    print(f"{'statistic':10s}" + "".join(f"{f'{lo:g}-{hi:g} m':>16s}" for lo, hi in BINS) + f"{'all':>16s}")
    for j, label in enumerate(labels, start=1):
        err = np.abs(rows[:, j] - truth)
        cells = []
        for lo, hi in (*BINS, (0.0, np.inf)):
            e = err[(truth >= lo) & (truth < hi)]
            cells.append(f"{np.median(e):7.2f} / {np.percentile(e, 95):5.2f}" if len(e) else f"{'-':>16s}")
        print(f"{label:10s}" + "".join(f"{c:>16s}" for c in cells))
    counts = [int(((truth >= lo) & (truth < hi)).sum()) for lo, hi in BINS]
    print(f"{'frames':10s}" + "".join(f"{c:>16d}" for c in counts) + f"{len(truth):>16d}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=6, help="episodes per scene")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    labels = list(STATISTICS)
    configs = [PerceptionConfig(statistic=s) for s in labels]
    rng = np.random.default_rng(args.seed)
    results = {}
    for scene, route in SCENES.items():
        world = World(scene, mocap_cars=1 + DISTRACTORS)
        rig = SensorRig(world)
        rows = []
        for _ in tqdm(range(args.episodes), desc=scene, unit="episode"):
            rows += run_episode(world, rig, route, rng, configs)
        results[scene] = np.array(rows)
        rig.close()
    print("target: median <= 0.5 m and 95th percentile <= 2 m while the obstacle is visible")
    print(f"camera 128 x 128, 90 deg; default statistic {PerceptionConfig().statistic!r}, seed 000's 'mean'")
    for scene, rows in results.items():
        table(scene, rows, labels)
    print(f"\nrerun: python scripts/eval_perception.py --episodes {args.episodes} --seed {args.seed}")


if __name__ == "__main__":
    main()
