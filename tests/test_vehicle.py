"""The car asset and its binding: loading, driving, braking, steering, controls, attaching."""

import math

import mujoco
import numpy as np
import pytest

import mjdrive  # noqa: F401  (picks the GL backend before dm_control loads)
from mjdrive.paths import CAR_XML, SCENES_DIR
from mjdrive.semantics import SemanticClass
from mjdrive.vehicle import (
    MAX_BRAKE_TORQUE,
    REAR_BRAKE_RATIO,
    STATIC_SINK,
    WHEELS,
    Car,
    Controls,
    ackermann,
    set_physics_options,
    validate_controls,
)

TESTPAD = SCENES_DIR / "testpad.xml"
CONTROL_STEPS = 10  # physics steps per control period (20 Hz)


@pytest.fixture()
def pad():
    """A fresh test pad: (model, data, car)."""
    model = mujoco.MjModel.from_xml_path(str(TESTPAD))
    data = mujoco.MjData(model)
    return model, data, Car(model, prefix="car/")


def drive(model, data, car, controls: Controls, seconds: float) -> None:
    """Apply ``controls`` every control period for ``seconds`` of simulated time."""
    for _ in range(round(seconds / (CONTROL_STEPS * model.opt.timestep))):
        car.apply(data, controls)
        mujoco.mj_step(model, data, nstep=CONTROL_STEPS)


# -- the asset ------------------------------------------------------------------


def test_car_xml_loads_standalone_with_project_conventions():
    model = mujoco.MjModel.from_xml_path(str(CAR_XML))
    assert model.body(1).name == "chassis" and model.body_parentid[1] == 0
    assert mujoco.mjtJoint.mjJNT_FREE not in model.jnt_type  # the placer adds it
    assert (model.geom_user[:, 0] == SemanticClass.VEHICLE).all()
    assert model.opt.timestep == 0.005
    # Fixed tendons: the open differential averages the rear spins; each anti-roll bar is a
    # spring (N/m) on its axle's left-right suspension travel difference.
    couplings = {
        "differential": ([("rear_left_spin", 0.5), ("rear_right_spin", 0.5)], 0.0),
        "front_antiroll": ([("front_left_suspension", 1.0), ("front_right_suspension", -1.0)], 20000.0),
        "rear_antiroll": ([("rear_left_suspension", 1.0), ("rear_right_suspension", -1.0)], 20000.0),
    }
    for name, (joints, stiffness) in couplings.items():
        i = model.tendon(name).id
        wraps = range(model.tendon_adr[i], model.tendon_adr[i] + model.tendon_num[i])
        assert all(model.wrap_type[w] == mujoco.mjtWrap.mjWRAP_JOINT for w in wraps), name
        assert [(model.joint(model.wrap_objid[w]).name, float(model.wrap_prm[w])) for w in wraps] == joints
        assert model.tendon_stiffness[i] == pytest.approx(stiffness), name
    # Actuators, in ctrl order: the steering servo on the rack, the drive on the
    # differential, a brake on each wheel with the torques Car assumes.
    actuators = [
        ("steer", mujoco.mjtTrn.mjTRN_JOINT, model.joint("steering").id),
        ("throttle", mujoco.mjtTrn.mjTRN_TENDON, model.tendon("differential").id),
    ] + [(f"brake_{w}", mujoco.mjtTrn.mjTRN_JOINT, model.joint(f"{w}_spin").id) for w in WHEELS]
    assert [model.actuator(i).name for i in range(model.nu)] == [name for name, _, _ in actuators]
    for name, kind, target in actuators:
        assert model.actuator_trntype[model.actuator(name).id] == kind, name
        assert model.actuator_trnid[model.actuator(name).id, 0] == target, name
    brakes = [model.actuator(f"brake_{w}").id for w in WHEELS]
    rear = REAR_BRAKE_RATIO * MAX_BRAKE_TORQUE
    assert model.actuator_forcerange[brakes, 1] == pytest.approx([MAX_BRAKE_TORQUE] * 2 + [rear] * 2, abs=0.5)
    assert (model.actuator_ctrlrange[brakes] == [0.0, 1.0]).all()
    # The knuckles follow the rack through joint equalities (no knuckle actuators).
    for side in ("left", "right"):
        eq = model.equality(f"ackermann_{side}")
        assert eq.type == mujoco.mjtEq.mjEQ_JOINT
        assert (eq.obj1id, eq.obj2id) == (model.joint(f"front_{side}_steer").id, model.joint("steering").id)
    for name in ("camera_mount", "chase_target", "collision_zone"):
        assert model.site_bodyid[model.site(name).id] == model.body("chassis").id, name  # rides on the body
    touch = model.sensor("collision_touch")
    assert touch.type == mujoco.mjtSensor.mjSENS_TOUCH
    assert model.sensor_objtype[touch.id] == mujoco.mjtObj.mjOBJ_SITE
    assert model.sensor_objid[touch.id] == model.site("collision_zone").id
    for i in range(model.ngeom):
        bits = (int(model.geom_contype[i]), int(model.geom_conaffinity[i]))
        if model.geom(i).name.endswith("_tyre"):
            assert bits == (0, 1) and model.geom_type[i] == mujoco.mjtGeom.mjGEOM_SPHERE
        else:
            assert bits in {(2, 3), (0, 0)}, model.geom(i).name


def test_testpad_loads_and_car_rests(pad):
    model, data, car = pad
    car.place(data, 1.0, -2.0, 0.3)
    mujoco.mj_step(model, data, nstep=400)
    x, y, yaw = car.pose(data)
    assert (x, y, yaw) == pytest.approx((1.0, -2.0, 0.3), abs=1e-3)
    assert abs(car.position(data)[2]) < 2e-3  # settled on its tyres, not dropped or sunk
    assert data.ncon == 4 and abs(car.speed(data)) < 1e-3


def test_params_are_read_from_the_model(pad):
    _, _, car = pad
    p = car.params
    assert p.wheelbase == pytest.approx(2.7)
    assert p.track == pytest.approx(1.55)
    assert p.wheel_radius == pytest.approx(0.33)
    assert p.mass == pytest.approx(1500.0)
    assert 0.5 < p.max_steer < 0.6
    assert p.brake_torques.shape == (4,) and (p.brake_torques > 0).all()


def test_place_sets_pose_and_speed(pad):
    model, data, car = pad
    car.place(data, 3.0, 4.0, -2.5, speed=12.0)
    assert car.pose(data) == pytest.approx([3.0, 4.0, -2.5])
    assert car.speed(data) == pytest.approx(12.0)
    assert car.velocity(data) == pytest.approx(12.0 * np.array([math.cos(-2.5), math.sin(-2.5)]))
    assert car.wheel_speeds(data) == pytest.approx(np.full(4, 12.0 / 0.33))
    assert car.yaw_rate(data) == 0.0


# -- driving ----------------------------------------------------------------------


def test_throttle_accelerates_from_rest(pad):
    model, data, car = pad
    car.place(data, 0.0, 0.0, 0.0)
    drive(model, data, car, Controls(throttle=1.0), 2.0)
    assert car.speed(data) > 5.0  # about 3 m/s^2 at full throttle
    assert car.pose(data) == pytest.approx([car.pose(data)[0], 0.0, 0.0], abs=1e-3)
    assert car.acceleration(data)[0] > 2.0


def test_braked_car_stays_stopped(pad):
    model, data, car = pad
    car.place(data, 0.0, 0.0, 0.0, speed=6.5)
    drive(model, data, car, Controls(brake=1.0), 1.0)
    speeds = []
    for _ in range(40):  # 2 s after the stop: no roll back as the body rocks on its springs
        drive(model, data, car, Controls(brake=1.0), 0.05)
        speeds.append(car.speed(data))
    assert np.abs(speeds).max() < 0.01


def test_brake_decelerates_a_moving_car(pad):
    model, data, car = pad
    car.place(data, 0.0, 0.0, 0.0, speed=20.0)
    drive(model, data, car, Controls(brake=1.0), 1.0)
    assert car.speed(data) < 20.0 - 8.0  # at least 8 m/s^2
    drive(model, data, car, Controls(brake=1.0), 2.0)
    assert abs(car.speed(data)) < 0.05


def test_full_brake_holds_against_30_percent_throttle(pad):
    model, data, car = pad
    car.place(data, 0.0, 0.0, 0.0)
    start = car.position(data).copy()
    drive(model, data, car, Controls(throttle=0.3, brake=1.0), 5.0)
    assert np.linalg.norm(car.position(data)[:2] - start[:2]) < 0.005
    drive(model, data, car, Controls(throttle=0.3), 1.0)  # and the throttle alone does move it
    assert car.speed(data) > 0.5


def test_anti_lock_brakes_the_unloaded_inner_wheels_less(pad):
    model, data, car = pad
    car.place(data, 0.0, 0.0, 0.0, speed=8.0)
    drive(model, data, car, Controls(throttle=0.15, steer=-0.4), 3.0)  # steady left turn, about 0.6 g
    loads, friction = car.tyre_loads(data)
    assert loads[0] < loads[1] and loads[2] < loads[3]  # weight moved to the right (outer) side
    assert friction == pytest.approx(np.ones(4))
    car.apply(data, Controls(brake=1.0, steer=-0.4))
    torque = model.dof_frictionloss[car.wheel_dofs]
    assert torque[0] < torque[1] <= car.params.brake_torques[1]
    assert (torque <= 0.95 * loads * car.params.wheel_radius + 1e-9).all()


def test_sliding_tyres_do_not_launch_the_car(pad):
    model, data, car = pad
    car.place(data, 0.0, 0.0, 0.0, speed=100 / 3.6)
    rise = 0.0
    for _ in range(60):  # full lock at 100 km/h for 3 s: the front tyres plough
        car.apply(data, Controls(steer=-1.0))
        mujoco.mj_step(model, data, nstep=CONTROL_STEPS)
        rise = max(rise, car.position(data)[2])
    assert rise < 0.1
    assert data.xmat[car.chassis_id][8] > math.cos(math.radians(10))  # still upright
    assert car.yaw_rate(data) > 0.2  # and turning left


@pytest.mark.parametrize("steer, turn", [(-0.5, +1), (0.5, -1)])
def test_negative_steer_turns_left(pad, steer, turn):
    model, data, car = pad
    car.place(data, 0.0, 0.0, 0.0, speed=5.0)
    drive(model, data, car, Controls(throttle=0.1, steer=steer), 2.0)
    x, y, yaw = car.pose(data)
    assert turn * yaw > 0.3 and turn * y > 0.5 and x > 3.0
    assert turn * car.yaw_rate(data) > 0.1


def test_ackermann_inner_wheel_turns_more(pad):
    left, right = ackermann(0.3, 2.7, 1.55)  # left turn: left wheel is inner
    assert left > 0.3 > right > 0
    assert ackermann(-0.3, 2.7, 1.55) == pytest.approx((-right, -left))
    model, data, car = pad
    car.place(data, 0.0, 0.0, 0.0, speed=2.0)
    drive(model, data, car, Controls(steer=-1.0), 1.0)
    inner, outer = car.steering_angles(data)
    assert inner > outer > 0.3
    # Both wheels aim at one centre on the rear axle line.
    p = car.params
    assert p.wheelbase / math.tan(inner) + p.track / 2 == pytest.approx(
        p.wheelbase / math.tan(outer) - p.track / 2, rel=0.02)


def test_equality_polynomials_fit_ackermann_over_the_steering_range(pad):
    """The asset's quartic knuckle polynomials against the exact geometry: each wheel's
    turning centre within 0.15 % of the bicycle model's radius, both wheels."""
    model, _, car = pad
    p = car.params
    delta = np.linspace(-p.max_steer, p.max_steer, 401)
    delta = delta[np.abs(delta) > 1e-3]
    exact = ackermann(delta, p.wheelbase, p.track)
    for side, wheel, sign in (("left", exact[0], 1.0), ("right", exact[1], -1.0)):
        coef = model.equality(f"car/ackermann_{side}").data[:5]
        angle = np.polyval(coef[::-1], delta)
        assert np.abs(angle - wheel).max() < 1e-3  # rad
        radius = p.wheelbase / np.tan(angle) + sign * 0.5 * p.track
        assert np.abs(radius * np.tan(delta) / p.wheelbase - 1.0).max() < 1.5e-3


def test_home_keyframe_rests_on_the_tyres(pad):
    model, data, car = pad
    assert model.key("home").qpos[2] == pytest.approx(-STATIC_SINK)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    assert not data.ctrl.any()
    mujoco.mj_step(model, data, nstep=200)
    assert abs(car.position(data)[2]) < 2e-3 and abs(data.qvel[2]) < 1e-3 and data.ncon == 4
    assert np.linalg.norm(car.position(data)[:2]) < 1e-3


def test_steering_is_filtered_not_instant(pad):
    model, data, car = pad
    car.place(data, 0.0, 0.0, 0.0, speed=2.0)
    car.apply(data, Controls(steer=-1.0))
    mujoco.mj_step(model, data, nstep=4)  # 20 ms
    early = car.steering_angles(data)[0]
    mujoco.mj_step(model, data, nstep=116)
    target, _ = ackermann(car.params.max_steer, car.params.wheelbase, car.params.track)
    assert 0.0 < early < 0.4 * target
    assert car.steering_angles(data)[0] == pytest.approx(target, rel=0.05)


def test_turning_radius_matches_bicycle_model_at_low_speed(pad):
    model, data, car = pad
    steer = -0.2
    car.place(data, 0.0, 0.0, 0.0, speed=3.0)
    drive(model, data, car, Controls(throttle=0.02, steer=steer), 4.0)
    p = car.params
    omega = np.array([0.0, 0.0, car.yaw_rate(data)])
    rear_axle = car.velocity3(data) - np.cross(omega, 0.5 * p.wheelbase * car.heading(data))
    radius = np.linalg.norm(rear_axle[:2]) / car.yaw_rate(data)
    assert radius == pytest.approx(p.wheelbase / math.tan(-steer * p.max_steer), rel=0.1)


def test_collision_touch_sensor_fires_on_a_wall():
    spec = mujoco.MjSpec.from_file(str(TESTPAD))
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.5, 5, 1], pos=[6, 0, 1],
                            contype=2, conaffinity=2)
    model = spec.compile()
    data = mujoco.MjData(model)
    car = Car(model, prefix="car/")
    car.place(data, 0.0, 0.0, 0.0, speed=5.0)
    touch = data.sensor("car/collision_touch")
    hit = 0.0
    for _ in range(40):
        car.apply(data, Controls())
        mujoco.mj_step(model, data, nstep=CONTROL_STEPS)
        hit = max(hit, float(touch.data[0]))
    assert hit > 1000.0  # N, the bumper meeting the wall
    assert car.position(data)[0] < 6.0 - 0.5 - 2.3 + 0.1  # stopped by the wall


# -- controls -------------------------------------------------------------------


@pytest.mark.parametrize("field, bad", [
    ("throttle", math.nan), ("throttle", math.inf), ("throttle", -0.1), ("throttle", 1.5),
    ("steer", math.nan), ("steer", -math.inf), ("steer", -1.01), ("steer", 2.0),
    ("brake", math.nan), ("brake", math.inf), ("brake", -1.0), ("brake", 1.01),
    ("steer", "left"), ("brake", None),
])
def test_invalid_controls_raise_naming_field_and_range(field, bad):
    allowed = "[-1, 1]" if field == "steer" else "[0, 1]"
    with pytest.raises(ValueError, match=rf"Controls\.{field} .*\{allowed}"):
        Controls(**{field: bad})


def test_valid_controls_and_batches():
    c = Controls(throttle=1, steer=-1.0, brake=np.float32(0.5))
    assert (c.throttle, c.steer, c.brake) == (1.0, -1.0, 0.5)
    throttle, steer, brake = validate_controls([0, 1], [-1, 0.5], [0.0, 0.2])
    assert steer.dtype == np.float64 and steer.tolist() == [-1.0, 0.5]
    with pytest.raises(ValueError, match=r"Controls\.steer .*\[-1, 1\].*nan at index \(1,\)"):
        validate_controls([0, 1], [0.0, math.nan], [0, 0])
    with pytest.raises(ValueError, match=r"Controls\.brake"):
        validate_controls([0], [0], [2.0])


# -- attaching --------------------------------------------------------------------


def test_pymjcf_attached_car_drives_forward():
    from dm_control import mjcf

    arena = mjcf.RootElement()
    arena.worldbody.add("geom", type="plane", size=[50, 50, 0.1], contype=1, conaffinity=0)
    arena.attach(mjcf.from_path(str(CAR_XML))).add("freejoint")
    physics = mjcf.Physics.from_mjcf_model(arena)
    model, data = physics.model.ptr, physics.data.ptr
    car = Car(model, prefix="car/")
    assert car.free_body_id != car.chassis_id  # the joint is on PyMJCF's attachment frame
    car.place(data, 1.0, 2.0, 0.5)
    drive(model, data, car, Controls(throttle=1.0), 2.0)
    x, y, yaw = car.pose(data)
    assert car.speed(data) > 5.0 and yaw == pytest.approx(0.5, abs=1e-3)
    assert (x - 1.0, y - 2.0) == pytest.approx(
        np.hypot(x - 1.0, y - 2.0) * np.array([math.cos(0.5), math.sin(0.5)]), abs=1e-3)


def test_mjspec_attached_cars_with_freejoint_on_chassis():
    spec = mujoco.MjSpec()
    set_physics_options(spec.option)
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[50, 50, 0.1], contype=1, conaffinity=0)
    # Both attach forms: a body into a frame, and a whole spec at a frame.
    frame = spec.worldbody.add_frame(pos=[0.0, 0.0, 0.0])
    frame.attach_body(mujoco.MjSpec.from_file(str(CAR_XML)).body("chassis"), "ego/", "").add_freejoint()
    frame = spec.worldbody.add_frame(pos=[0.0, 5.0, 0.0])
    spec.attach(mujoco.MjSpec.from_file(str(CAR_XML)), frame=frame, prefix="npc/")
    spec.body("npc/chassis").add_freejoint()
    model = spec.compile()
    data = mujoco.MjData(model)
    ego, npc = Car(model, "ego/"), Car(model, "npc/")
    assert ego.free_body_id == ego.chassis_id
    ego.place(data, 0.0, 0.0, 0.0)
    npc.place(data, 0.0, 5.0, math.pi)
    for _ in range(40):
        ego.apply(data, Controls(throttle=1.0))
        npc.apply(data, Controls(throttle=0.5))
        mujoco.mj_step(model, data, nstep=CONTROL_STEPS)
    assert ego.speed(data) > 5.0 and ego.pose(data)[0] > 4.0
    assert npc.speed(data) > 2.0 and npc.pose(data)[0] < -1.0
    assert model.dof_frictionloss[ego.wheel_dofs].tolist() == [0.0] * len(WHEELS)
    ego_brakes = [model.actuator(f"ego/brake_{w}").id for w in WHEELS]
    assert data.ctrl[ego_brakes].tolist() == [0.0] * len(WHEELS)  # Car leaves the damper brakes off
