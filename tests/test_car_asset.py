"""The car asset from plain MuJoCo: driven, braked and steered through ``data.ctrl`` alone.

No mjdrive import: this is what a MuJoCo user who loads ``assets/vehicles/car.xml``
(here through the test pad scene, which adds the floor and the free joint) gets.
The controls are the ones car.xml's header documents: ``steer`` (bicycle angle, rad,
positive left), ``throttle`` in [0, 1] and ``brake_<wheel>`` in [0, 1].
"""

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

SCENES = Path(__file__).resolve().parent.parent / "assets" / "scenes"
TESTPAD = SCENES / "testpad.xml"
WHEELS = ("front_left", "front_right", "rear_left", "rear_right")
KMH = 1 / 3.6  # m/s per km/h


def load(gravity_pitch_deg: float = 0.0):
    """The test pad at its ``home`` keyframe; gravity tilted by ``gravity_pitch_deg``
    about y makes the floor a slope rising along +x, the way the car faces."""
    spec = mujoco.MjSpec.from_file(str(TESTPAD))
    pitch = math.radians(gravity_pitch_deg)
    spec.option.gravity = [-9.81 * math.sin(pitch), 0.0, -9.81 * math.cos(pitch)]
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    return model, data


def forward_speed(data) -> float:
    """Chassis velocity along its heading (m/s)."""
    heading = data.body("car/chassis").xmat.reshape(3, 3)[:, 0]
    return float(data.joint("root").qvel[:3] @ heading)


def position(data) -> np.ndarray:
    return data.body("car/chassis").xpos.copy()


def set_speed(model, data, speed: float) -> None:
    """Roll the car forward at ``speed`` m/s, wheels spinning with it."""
    data.joint("root").qvel[0] = speed
    radius = model.geom("car/rear_left_tyre").size[0]
    for wheel in WHEELS:
        data.joint(f"car/{wheel}_spin").qvel[0] = speed / radius


def brake(data, value: float) -> None:
    for wheel in WHEELS:
        data.actuator(f"car/brake_{wheel}").ctrl[0] = value


def test_controls_are_the_documented_actuators():
    model, data = load()
    names = [model.actuator(i).name for i in range(model.nu)]
    assert names == ["car/steer", "car/throttle"] + [f"car/brake_{w}" for w in WHEELS]
    assert model.actuator("car/throttle").ctrlrange.tolist() == [0.0, 1.0]
    for wheel in WHEELS:
        assert model.actuator(f"car/brake_{wheel}").ctrlrange.tolist() == [0.0, 1.0]
    assert model.actuator("car/steer").ctrlrange[1] == pytest.approx(math.radians(32.0), abs=0.005)
    assert not data.ctrl.any()  # the home keyframe: no throttle, no brake, wheels straight


def test_throttle_reaches_50_kmh():
    model, data = load()
    data.actuator("car/throttle").ctrl[0] = 1.0
    while forward_speed(data) < 50 * KMH and data.time < 8.0:
        mujoco.mj_step(model, data)
    assert forward_speed(data) >= 50 * KMH
    assert 3.0 < data.time < 6.0  # about 3 m/s^2 (0-100 km/h takes 9.2 s)
    assert abs(position(data)[1]) < 0.05  # straight ahead


def test_full_brake_stops_from_100_kmh_in_35_to_45_m():
    model, data = load()
    set_speed(model, data, 100 * KMH)
    brake(data, 1.0)
    start = position(data)
    while forward_speed(data) > 0.0 and data.time < 10.0:
        mujoco.mj_step(model, data)
    distance = np.linalg.norm((position(data) - start)[:2])
    assert 35.0 <= distance <= 45.0
    assert abs(forward_speed(data)) < 0.1 and data.time < 4.0


def test_brake_holds_on_a_10_degree_slope():
    model, data = load(gravity_pitch_deg=10.0)
    brake(data, 1.0)
    mujoco.mj_step(model, data, nstep=200)  # 1 s to settle onto the slope
    start = position(data)
    mujoco.mj_step(model, data, nstep=1000)  # 5 s
    # About 20 mm of creep in 5 s: the tyres' soft contacts, not the brakes (the wheels turn < 0.1 mm).
    assert np.linalg.norm((position(data) - start)[:2]) < 0.05
    assert abs(forward_speed(data)) < 0.01
    brake(data, 0.0)  # and without the brake the car rolls back down
    mujoco.mj_step(model, data, nstep=400)
    assert forward_speed(data) < -2.0


@pytest.mark.parametrize("angle", [0.2, -0.2])
def test_steer_is_the_bicycle_angle_positive_left(angle):
    """ctrl = +0.2 rad turns left (yaw rate > 0) on the bicycle model's circle,
    radius wheelbase / tan(0.2) of the rear-axle midpoint, within 1 %."""
    model, data = load()
    set_speed(model, data, 3.0)
    data.actuator("car/steer").ctrl[0] = angle
    front = model.body("car/front_left_knuckle").pos[0]
    rear = model.body("car/rear_left_wheel").pos[0]
    wheelbase = front - rear
    radii = []
    for _ in range(800):  # 4 s: 2 s to settle, 2 s measured
        speed = forward_speed(data)
        data.actuator("car/throttle").ctrl[0] = np.clip(0.3 * (3.0 - speed) + 0.02, 0.0, 1.0)
        mujoco.mj_step(model, data)
        if data.time > 2.0:
            omega = data.joint("root").qvel[3:6]  # body frame, z up in a level car
            heading = data.body("car/chassis").xmat.reshape(3, 3)[:, 0]
            rear_axle = data.joint("root").qvel[:3] - np.cross([0.0, 0.0, omega[2]], -rear * heading)
            radii.append(np.linalg.norm(rear_axle[:2]) / omega[2])
    yaw_rate_sign = np.sign(np.mean(radii))
    assert yaw_rate_sign == np.sign(angle)  # positive ctrl: yaw rate > 0, a left turn
    assert abs(np.mean(radii)) == pytest.approx(wheelbase / math.tan(abs(angle)), rel=0.01)


@pytest.mark.parametrize("scene", ["testpad", "town", "highway"])
def test_home_keyframe_puts_the_car_at_rest(scene):
    model = mujoco.MjModel.from_xml_path(str(SCENES / f"{scene}.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    assert not data.ctrl.any() and not data.qvel.any()
    root = next(model.joint(i) for i in range(model.njnt) if model.jnt_type[i] == mujoco.mjtJoint.mjJNT_FREE)
    start = data.qpos[model.jnt_qposadr[root.id]:][:3].copy()
    mujoco.mj_step(model, data, nstep=100)  # 0.5 s
    dof = model.jnt_dofadr[root.id]
    assert np.abs(data.qpos[model.jnt_qposadr[root.id]:][:3] - start).max() < 1e-3  # no drop, no bounce
    assert np.abs(data.qvel[dof:dof + 3]).max() < 0.01
