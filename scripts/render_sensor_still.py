"""A still frame of the tiled sensor view, for docs/images/sensor_tile_town.png.

The ego drives town route 0; a car waits in its lane ahead and two cars come
the other way in the opposing lane, which perception drops (grey in the masks
panel). Rerun with:

    python scripts/render_sensor_still.py [--out docs/images/sensor_tile_town.png]
"""

from __future__ import annotations

import argparse

import mujoco
import numpy as np

import mjdrive  # noqa: F401  (EGL before MuJoCo)
from mjdrive.files import write_png
from mjdrive.perception import EgoState, PerceptionConfig, ground_truth_d_obs, perceive
from mjdrive.render import CameraView
from mjdrive.scene import CHASE_CAMERA
from mjdrive.sensors import SensorRig
from mjdrive.visualize import label, sensor_tile
from mjdrive.world import World


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/images/sensor_tile_town.png")
    args = parser.parse_args()
    world = World("town", mocap_cars=3)
    world.reset(route=0, s=20.0)
    route = world.route
    cars = []
    for s, side, turn in ((45.0, 0.0, 0.0), (32.0, 3.5, np.pi), (60.0, 3.5, np.pi)):
        x, y, yaw = route.start_pose(s)
        cars.append([x - side * np.sin(yaw), y + side * np.cos(yaw), yaw + turn])
    world.set_mocap_poses(cars)
    mujoco.mj_forward(world.model, world.data)
    world.frenet()
    rig = SensorRig(world)
    frame = rig.render()
    ego = EgoState(world.car.pose(world.data), world.ego_front, route, world.progress)
    config = PerceptionConfig()
    percept = perceive(frame, world.network, ego, config)
    truth = ground_truth_d_obs(world.network, ego, world.traffic_footprints(), config)
    with CameraView(world.model, 640, 360, CHASE_CAMERA) as camera:
        chase = label(camera.render(world.data), f"town route 0; ground truth d_obs {truth:.2f} m")
    write_png(args.out, sensor_tile(chase, frame.classes, percept, config.max_range))
    print(f"{'d_obs perceived':18s} {percept.d_obs:6.2f} m")
    print(f"{'d_obs truth':18s} {truth:6.2f} m")
    print(f"{'opposing pixels':18s} {int(percept.opposing.sum()):6d}")
    print(f"wrote {args.out}")
    print("rerun: python scripts/render_sensor_still.py")


if __name__ == "__main__":
    main()
