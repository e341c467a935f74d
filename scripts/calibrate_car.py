"""Measure the car on the test pad and print its calibration table (markdown).

Run from the repository root:

    python scripts/calibrate_car.py

Physics only (no rendering); takes a few seconds. The driver calls Car.apply every
0.05 s, as mjdrive's World does. The output is what docs/calibration.md shows.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mjdrive.paths import SCENES_DIR  # noqa: E402
from mjdrive.vehicle import Car, Controls  # noqa: E402

COMMAND = "python scripts/calibrate_car.py"
TESTPAD_XML = SCENES_DIR / "testpad.xml"
KMH = 1 / 3.6  # m/s per km/h
G = 9.81  # m/s^2
CONTROL_STEPS = 10  # physics steps per Car.apply call: a 20 Hz driver
TURN_SPEED = 3.0  # m/s (10.8 km/h) for the turning circles
STEER_VALUES = (0.05, 0.1, 0.2, 0.4, 0.8, 1.0)

# Hard manoeuvres that make tyres slide: (name, start km/h, controls(t), seconds).
STRESS = (
    ("full left lock at 100 km/h", 100, lambda t: Controls(steer=-1.0), 4.0),
    ("full right lock + full throttle from 50 km/h", 50, lambda t: Controls(steer=1.0, throttle=1.0), 6.0),
    ("full brake + steer 0.5 at 100 km/h", 100, lambda t: Controls(brake=1.0, steer=0.5), 5.0),
    ("half brake + steer 0.1 at 120 km/h", 120, lambda t: Controls(brake=0.5, steer=0.1), 6.0),
    ("slalom, full lock each second, 80 km/h", 80,
     lambda t: Controls(throttle=0.5, steer=1.0 if int(t) % 2 else -1.0), 8.0),
    ("full throttle + full lock from rest", 0, lambda t: Controls(throttle=1.0, steer=-1.0), 10.0),
)


def make_car() -> tuple[mujoco.MjModel, mujoco.MjData, Car]:
    """A fresh test pad model, data and car binding."""
    model = mujoco.MjModel.from_xml_path(str(TESTPAD_XML))
    data = mujoco.MjData(model)
    return model, data, Car(model, prefix="car/")


def control_period(model: mujoco.MjModel, data: mujoco.MjData, car: Car, controls: Controls) -> None:
    """Apply ``controls`` and step one control period."""
    car.apply(data, controls)
    mujoco.mj_step(model, data, nstep=CONTROL_STEPS)


def top_speed(max_time: float = 300.0) -> float:
    """Steady full-throttle speed (m/s): run until it changes < 1 mm/s over 1 s."""
    model, data, car = make_car()
    car.place(data, 0.0, 0.0, 0.0)
    previous = -1.0
    while data.time < max_time:
        for _ in range(20):
            control_period(model, data, car, Controls(throttle=1.0))
        speed = car.speed(data)
        if abs(speed - previous) < 1e-3:
            break
        previous = speed
    return speed


def time_to_speed(target: float, max_time: float = 60.0) -> float:
    """Time (s) from rest to ``target`` m/s at full throttle, interpolated within a step."""
    model, data, car = make_car()
    car.place(data, 0.0, 0.0, 0.0)
    car.apply(data, Controls(throttle=1.0))  # no brake, so nothing state-dependent to refresh
    speed = 0.0
    while data.time < max_time:
        before = speed
        mujoco.mj_step(model, data)
        speed = car.speed(data)
        if speed >= target:
            return data.time - model.opt.timestep * (speed - target) / (speed - before)
    return math.inf


def braking(v0: float, brake: float = 1.0) -> tuple[float, float]:
    """Brake ``brake`` from ``v0`` m/s: stopping distance (m) and peak deceleration (m/s^2).

    The deceleration is that of the car's centre of mass, averaged over each
    control period (50 ms), so suspension pitch and one-step noise do not count.
    """
    model, data, car = make_car()
    car.place(data, 0.0, 0.0, 0.0, speed=v0)
    start = car.position(data)[:2].copy()
    speeds = [v0]
    while car.speed(data) > 0.0 and data.time < 30.0:
        control_period(model, data, car, Controls(brake=brake))
        mujoco.mj_subtreeVel(model, data)
        speeds.append(float(data.subtree_linvel[car.chassis_id] @ car.heading(data)))
    decel = -np.diff(speeds) / (CONTROL_STEPS * model.opt.timestep)
    return float(np.linalg.norm(car.position(data)[:2] - start)), float(decel.max())


def turning_radius(steer: float, settle: float = 6.0, measure: float = 4.0) -> tuple[float, float]:
    """Radius (m) of the rear-axle midpoint's circle at ``TURN_SPEED``, and the yaw rate (rad/s).

    Radius = |v_rear| / |yaw rate|, averaged over ``measure`` s after ``settle`` s;
    a proportional controller on the throttle holds the speed.
    """
    model, data, car = make_car()
    car.place(data, 0.0, 0.0, 0.0, speed=TURN_SPEED)
    half_wheelbase = 0.5 * car.params.wheelbase
    speeds, yaw_rates = [], []
    while data.time < settle + measure:
        throttle = float(np.clip(0.3 * (TURN_SPEED - car.speed(data)) + 0.02, 0.0, 1.0))
        control_period(model, data, car, Controls(throttle=throttle, steer=steer))
        if data.time >= settle:
            yaw_rate = car.yaw_rate(data)
            rear = car.velocity3(data) - np.cross([0.0, 0.0, yaw_rate], half_wheelbase * car.heading(data))
            speeds.append(np.linalg.norm(rear[:2]))
            yaw_rates.append(yaw_rate)
    return float(np.mean(speeds) / abs(np.mean(yaw_rates))), float(np.mean(yaw_rates))


def brake_hold(throttle: float = 0.3, duration: float = 5.0) -> float:
    """Distance (m) the car creeps in ``duration`` s with full brake against ``throttle``."""
    model, data, car = make_car()
    car.place(data, 0.0, 0.0, 0.0)
    mujoco.mj_step(model, data, nstep=100)  # settle on the tyres first
    start = car.position(data)[:2].copy()
    for _ in range(round(duration / (CONTROL_STEPS * model.opt.timestep))):
        control_period(model, data, car, Controls(throttle=throttle, brake=1.0))
    return float(np.linalg.norm(car.position(data)[:2] - start))


def slope_hold(degrees: float = 10.0, settle: float = 1.0, duration: float = 5.0) -> float:
    """Distance (m) the car creeps in ``duration`` s with full brake, facing up a
    ``degrees`` slope (gravity tilted: the same physics as a tilted floor), after
    ``settle`` s to settle onto it."""
    spec = mujoco.MjSpec.from_file(str(TESTPAD_XML))
    pitch = math.radians(degrees)
    spec.option.gravity = [-G * math.sin(pitch), 0.0, -G * math.cos(pitch)]
    model = spec.compile()
    data = mujoco.MjData(model)
    car = Car(model, prefix="car/")
    car.place(data, 0.0, 0.0, 0.0)
    for _ in range(round(settle / (CONTROL_STEPS * model.opt.timestep))):
        control_period(model, data, car, Controls(brake=1.0))
    start = car.position(data)[:2].copy()
    for _ in range(round(duration / (CONTROL_STEPS * model.opt.timestep))):
        control_period(model, data, car, Controls(brake=1.0))
    return float(np.linalg.norm(car.position(data)[:2] - start))


def stress(kmh: float, controls, seconds: float) -> tuple[float, float]:
    """Highest rise of the chassis origin (m) and largest body tilt (deg) in a manoeuvre."""
    model, data, car = make_car()
    car.place(data, 0.0, 0.0, 0.0, speed=kmh * KMH)
    rise = tilt = 0.0
    while data.time < seconds:
        car.apply(data, controls(data.time))
        for _ in range(CONTROL_STEPS):
            mujoco.mj_step(model, data)
            rise = max(rise, car.position(data)[2])
            up_z = data.xmat[car.chassis_id][8]  # world z of the chassis z axis
            tilt = max(tilt, math.degrees(math.acos(min(1.0, up_z))))
    return rise, tilt


def steps_per_second(steps: int = 40000) -> float:
    """Physics steps per second of the car alone on the test pad, driving a curve."""
    model, data, car = make_car()
    car.place(data, 0.0, 0.0, 0.0, speed=10.0)
    car.apply(data, Controls(throttle=0.4, steer=0.2))
    mujoco.mj_step(model, data, nstep=200)
    start = time.perf_counter()
    mujoco.mj_step(model, data, nstep=steps)
    return steps / (time.perf_counter() - start)


def verdict(ok: bool) -> str:
    return "ok" if ok else "MISS"


def print_performance(dt: float) -> None:
    vmax = top_speed()
    t100 = time_to_speed(100 * KMH)
    print("| measure | value | target | |")
    print("|---|---|---|---|")
    print(f"| top speed | {vmax / KMH:.1f} km/h ({vmax:.1f} m/s) | - | |")
    print(f"| 0-100 km/h | {t100:.2f} s | 7-12 s | {verdict(7 <= t100 <= 12)} |")
    for kmh in (50, 100):
        distance, peak = braking(kmh * KMH)
        target, ok = ("35-45 m", verdict(35 <= distance <= 45)) if kmh == 100 else ("-", "")
        print(f"| {kmh}-0 km/h, full brake | {distance:.1f} m, peak {peak:.2f} m/s^2 "
              f"({peak / G:.2f} g) | {target} | {ok} |")
    distance, peak = braking(50 * KMH, brake=0.3)
    print(f"| 50-0 km/h, 30 % brake | {distance:.1f} m, peak {peak:.2f} m/s^2 ({peak / G:.2f} g) | - | |")
    drift = brake_hold()
    print(f"| full brake vs 30 % throttle, 5 s | drift {drift * 1000:.2f} mm | holds (< 10 mm) "
          f"| {verdict(drift < 0.01)} |")
    creep = slope_hold()
    print(f"| full brake on a 10 deg slope, 5 s | creep {creep * 1000:.1f} mm | holds (< 50 mm) "
          f"| {verdict(creep < 0.05)} |")
    rate = steps_per_second()
    print(f"| physics steps/s, car alone, one core | {rate:,.0f} ({rate * dt:.0f}x real time) "
          f"| >= 40,000 | {verdict(rate >= 40000)} |")


def print_turning(car: Car) -> None:
    p = car.params
    print(f"\nTurning radius of the rear-axle midpoint at {TURN_SPEED:.0f} m/s "
          f"({TURN_SPEED / KMH:.1f} km/h) vs kinematic bicycle R = L / tan(steer * max_steer):\n")
    print("| steer | bicycle angle (deg) | bicycle R (m) | left R (m) | error | right R (m) | error |")
    print("|---|---|---|---|---|---|---|")
    for steer in STEER_VALUES:
        delta = steer * p.max_steer
        expected = p.wheelbase / math.tan(delta)
        left, left_rate = turning_radius(-steer)
        right, right_rate = turning_radius(steer)
        assert left_rate > 0 > right_rate, "negative steer must turn left"
        errors = [100 * (r - expected) / expected for r in (left, right)]
        print(f"| {steer:.2f} | {math.degrees(delta):.2f} | {expected:.2f} | {left:.2f} | "
              f"{errors[0]:+.1f} % | {right:.2f} | {errors[1]:+.1f} % |")


def print_stress() -> None:
    print("\nHard manoeuvres (tyres at or past the grip limit): the body must stay on the road.\n")
    print("| manoeuvre | highest rise of the chassis origin | largest body tilt |")
    print("|---|---|---|")
    for name, kmh, controls, seconds in STRESS:
        rise, tilt = stress(kmh, controls, seconds)
        print(f"| {name} | {rise * 1000:.0f} mm | {tilt:.1f} deg |")


def main() -> None:
    print(f"# mjdrive car calibration (`{COMMAND}`)\n")
    model, _, car = make_car()
    p = car.params
    print(f"mass {p.mass:.0f} kg, wheelbase {p.wheelbase:.2f} m, track {p.track:.2f} m, "
          f"wheel radius {p.wheel_radius:.2f} m, max steer {math.degrees(p.max_steer):.1f} deg, "
          f"brake torque {p.brake_torques[0]:.0f} / {p.brake_torques[2]:.0f} N m per front / rear wheel, "
          f"timestep {model.opt.timestep} s\n")
    print_performance(model.opt.timestep)
    print_turning(car)
    print_stress()
    print(f"\nRerun: `{COMMAND}`")


if __name__ == "__main__":
    main()
