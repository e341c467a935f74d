"""Physics speed: steps per second and real-time factor of the ego car, one core.

Cases, all at the car's timestep (0.005 s) with the ego driving (30 % throttle,
slight steer) and controls written once per 0.05 s control period:

  ego alone      the car on a bare ground plane (the baseline)
  ego in town    the full town scene (1000+ static geoms)
  ego + 50 mocap the highway with 50 kinematic cars moved every control period

Ratios are against the baseline measured in the same run. Rerun with:

    python scripts/bench_physics.py [--seconds 20]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

import mjdrive  # noqa: F401
from mjdrive.roads import make_network
from mjdrive.scene import EGO_PREFIX, add_ego, add_mocap_car, build_scene
from mjdrive.vehicle import Car, Controls, set_physics_options

CONTROL_STEPS = 10  # physics steps per control period (0.05 s)


def bare_plane() -> mujoco.MjModel:
    spec = mujoco.MjSpec()
    set_physics_options(spec.option)
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[500, 500, 10], contype=1, conaffinity=0)
    add_ego(spec)
    return spec.compile()


def town() -> mujoco.MjModel:
    return build_scene(make_network("town")).compile()


def highway_with_cars(count: int = 50) -> tuple[mujoco.MjModel, np.ndarray]:
    network = make_network("highway")
    spec = build_scene(network)
    for i in range(count):
        add_mocap_car(spec, f"traffic/{i}")
    model = spec.compile()
    return model, np.array([model.body(f"traffic/{i}/chassis").mocapid[0] for i in range(count)])


def measure(model: mujoco.MjModel, sim_seconds: float, mocap_ids: np.ndarray | None = None,
            start=(0.0, -4.0, 0.0)) -> float:
    """Physics steps per wall-clock second while the ego drives for ``sim_seconds``."""
    data = mujoco.MjData(model)
    car = Car(model, EGO_PREFIX)
    car.place(data, *start, speed=15.0)
    controls = Controls(throttle=0.3, steer=0.02)
    periods = int(sim_seconds / (CONTROL_STEPS * model.opt.timestep))
    lanes = np.array([4.0, 0.0, -4.0])
    begin = time.perf_counter()
    for k in range(periods):
        car.apply(data, controls)
        if mocap_ids is not None:  # a stand-in traffic update: all cars advance in their lanes
            n = len(mocap_ids)
            x = 20.0 + 12.0 * (np.arange(n) // 3) + 0.75 * k
            data.mocap_pos[mocap_ids, 0] = x
            data.mocap_pos[mocap_ids, 1] = lanes[np.arange(n) % 3]
        mujoco.mj_step(model, data, nstep=CONTROL_STEPS)
    elapsed = time.perf_counter() - begin
    return periods * CONTROL_STEPS / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per case")
    args = parser.parse_args()
    cars_model, cars_ids = highway_with_cars(50)
    cases = [
        ("ego alone", bare_plane(), None, (0.0, 0.0, 0.0)),
        ("ego in town", town(), None, tuple(make_network("town").route(0).start_pose())),
        ("ego + 50 mocap cars", cars_model, cars_ids, tuple(make_network("highway").route(1).start_pose())),
    ]
    timestep = cases[0][1].opt.timestep
    print(f"physics timestep {timestep} s, {args.seconds:g} simulated s per case, one thread")
    print(f"{'case':22s} {'steps/s':>10s} {'x real time':>12s} {'vs ego alone':>13s}")
    baseline = None
    for name, model, ids, start in cases:
        steps = measure(model, args.seconds, ids, start)
        baseline = baseline or steps
        print(f"{name:22s} {steps:10.0f} {steps * timestep:12.0f} {steps / baseline:13.2f}")
    print("target: ego alone >= 200 x real time on one core")
    print("rerun: python scripts/bench_physics.py --seconds", f"{args.seconds:g}")


if __name__ == "__main__":
    main()
