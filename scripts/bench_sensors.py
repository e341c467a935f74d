"""Sensor speed: paired depth + segmentation frames per second, and perception time.

Town scene with the ego on route 0 and 20 cars placed along the street ahead
(in its lane and the opposing one), one core. For each image size:

  mjdrive          DepthSegmentationCamera: one pass gives both images
  mujoco.Renderer  the baseline, measured in the same run: a depth pass and a
                   segmentation pass with MuJoCo's stock renderer

and the time of seed 000's perception (opposing-lane removal, masks, d_obs)
on the frames. Rerun with:

    python scripts/bench_sensors.py [--frames 300]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

import mjdrive  # noqa: F401  (EGL before MuJoCo)
from mjdrive.camera import DepthSegmentationCamera
from mjdrive.perception import EgoState, perceive
from mjdrive.scene import FRONT_CAMERA
from mjdrive.world import World

SIZES = (84, 128)
CARS = 20


def town_with_traffic() -> World:
    world = World("town", mocap_cars=CARS)
    world.reset(route=0, s=10.0)
    poses = []
    for i in range(CARS):
        x, y, yaw = world.route.start_pose(20.0 + 6.0 * i)
        side = 3.5 * (i % 2)  # alternate: ego lane, opposing lane
        poses.append([x - side * np.sin(yaw), y + side * np.cos(yaw), yaw + np.pi * (i % 2)])
    world.set_mocap_poses(poses)
    mujoco.mj_forward(world.model, world.data)
    world.frenet()
    return world


def rate(function, frames: int) -> float:
    """Calls per second of ``function`` over ``frames`` calls (after one warm-up)."""
    function()
    start = time.perf_counter()
    for _ in range(frames):
        function()
    return frames / (time.perf_counter() - start)


def stock_pair(renderer: mujoco.Renderer, data: mujoco.MjData):
    def render() -> None:
        renderer.update_scene(data, camera=FRONT_CAMERA)
        renderer.enable_depth_rendering()
        renderer.render()
        renderer.disable_depth_rendering()
        renderer.enable_segmentation_rendering()
        renderer.render()
        renderer.disable_segmentation_rendering()
    return render


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    args = parser.parse_args()
    world = town_with_traffic()
    ego = EgoState.of(world)
    print(f"town, {CARS} cars in view, {args.frames} frames per case, one thread")
    print(f"{'size':>9s} {'mjdrive pairs/s':>16s} {'stock pairs/s':>14s} {'speed-up':>9s} "
          f"{'perception ms':>14s} {'vehicle px':>11s}")
    for size in SIZES:
        camera = DepthSegmentationCamera(world.model, FRONT_CAMERA, size, size)
        ours = rate(lambda: camera.render(world.data), args.frames)
        frame = camera.render(world.data)
        per_frame = 1e3 / rate(lambda: perceive(frame, world.network, ego), args.frames)
        camera.close()
        stock = mujoco.Renderer(world.model, size, size)
        baseline = rate(stock_pair(stock, world.data), args.frames)
        stock.close()
        vehicles = int((frame.classes == 7).sum())
        print(f"{size:>4d}x{size:<4d} {ours:16.0f} {baseline:14.0f} {ours / baseline:9.2f} "
              f"{per_frame:14.2f} {vehicles:11d}")
    print("target: at least 150 paired frames/s at 128 x 128 on one core")
    print(f"rerun: python scripts/bench_sensors.py --frames {args.frames}")


if __name__ == "__main__":
    main()
