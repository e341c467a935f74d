"""The car: driver controls, its physical parameters, and a binding to a compiled model.

The MJCF lives in ``assets/vehicles/car.xml`` (``mjdrive.paths.CAR_XML``); it has no
free joint, so whoever places a car adds one, on ``chassis`` or on a wrapper body.
Frames: x forward, y left, z up; positive yaw turns left. All units are SI.

The asset is driven from ``data.ctrl`` alone (see its header comment): ``steer``, the
bicycle-model angle in radians with POSITIVE = LEFT (the knuckles follow at Ackermann
angles through joint equalities), ``throttle`` in [0, 1], and one damper brake per
wheel, ``brake_front_left`` ... ``brake_rear_right``, in [0, 1].

Controls follow CARLA: ``steer`` in [-1, 1] with NEGATIVE = LEFT, ``throttle`` and
``brake`` in [0, 1]. :class:`Car` writes the steering and throttle controls, and
brakes as before with Coulomb friction on the wheel joints
(``model.dof_frictionloss``), proportional to the pedal and holding the car still
once stopped; it leaves the damper brakes at 0 (see :meth:`Car.apply`). Writing model
fields is fine because mjdrive compiles one ``MjModel`` per world.

Call :meth:`Car.apply` every control step, not once: the anti-lock limit on the
brakes uses the tyre loads of the moment.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

# MjSpec.attach does not copy <option>, so a scene builder sets these itself
# (set_physics_options does it). They match car.xml's <option>.
PHYSICS_TIMESTEP = 0.005  # s
INTEGRATOR = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
# Elliptic friction cones: with pyramidal ones grip depends on the heading
# relative to the world axes (100-0 km/h took 43.6 m at yaw 0, 64.6 m at yaw 45 deg).
CONE = mujoco.mjtCone.mjCONE_ELLIPTIC
# PGS: the same calibration results as Newton (turning radius and stopping
# distance equal to 1 mm) at about twice the steps/s for the car alone.
SOLVER = mujoco.mjtSolver.mjSOL_PGS

# Brake torque at brake=1 (N m): front wheels MAX_BRAKE_TORQUE, rear wheels
# REAR_BRAKE_RATIO of it: near each axle's lock limit when braking at 0.95 g on
# a friction-1.0 road (the front carries 70 % of the weight then). car.xml's
# damper brakes have these as their forcerange (tests/test_vehicle.py checks).
MAX_BRAKE_TORQUE = 1650.0
REAR_BRAKE_RATIO = 0.36
# Anti-lock: no wheel gets more brake torque than ABS_MARGIN * mu * load * radius,
# with the load of the moment. It bites at brake onset, before the weight has
# moved forward, and on the inner wheels in a turn. Why: a tyre sliding at speed
# makes MuJoCo's soft contact push it off the road (the push grows with friction
# x sliding speed), so locked wheels hop and chatter instead of skidding.
ABS_MARGIN = 0.95

# Static tyre penetration of the soft contact under the car's weight (m):
# place() starts the car there so it does not drop and bounce.
STATIC_SINK = 9e-4

WHEELS = ("front_left", "front_right", "rear_left", "rear_right")

_RANGES = {"throttle": (0.0, 1.0), "steer": (-1.0, 1.0), "brake": (0.0, 1.0)}


def set_physics_options(option) -> None:
    """Set the timestep, integrator, friction cone and solver the car is tuned for.

    ``option`` is an ``MjSpec.option`` (set it before attaching cars, which also
    avoids MuJoCo's attach-conflict warning) or a compiled ``MjModel.opt``.
    """
    option.timestep = PHYSICS_TIMESTEP
    option.integrator = INTEGRATOR
    option.cone = CONE
    option.solver = SOLVER


# -- controls -------------------------------------------------------------------


def _range_error(field: str, value, where: str = "") -> ValueError:
    low, high = _RANGES[field]
    return ValueError(
        f"Controls.{field} must be a finite number in [{low:g}, {high:g}], got {value!r}{where}"
    )


@dataclasses.dataclass(frozen=True)
class Controls:
    """One driver command.

    Attributes:
        throttle: accelerator pedal in [0, 1].
        steer: steering wheel in [-1, 1]; NEGATIVE = LEFT (CARLA convention).
        brake: brake pedal in [0, 1].
    """

    throttle: float = 0.0
    steer: float = 0.0
    brake: float = 0.0

    def __post_init__(self) -> None:
        for field, (low, high) in _RANGES.items():
            value = getattr(self, field)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise _range_error(field, value)
            if not (math.isfinite(value) and low <= value <= high):
                raise _range_error(field, value)
            object.__setattr__(self, field, float(value))


def validate_controls(throttle, steer, brake) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Check a batch of controls given as arrays (any shapes that agree).

    Returns the three arrays as float64. Raises ``ValueError`` naming the field, the
    allowed range and the first bad value if any entry is NaN, infinite or out of range.
    """
    arrays = []
    for field, values in (("throttle", throttle), ("steer", steer), ("brake", brake)):
        array = np.asarray(values, dtype=np.float64)
        low, high = _RANGES[field]
        bad = ~(np.isfinite(array) & (array >= low) & (array <= high))
        if bad.any():
            index = tuple(int(i) for i in np.argwhere(bad)[0])
            raise _range_error(field, float(array[index]), f" at index {index}")
        arrays.append(array)
    return arrays[0], arrays[1], arrays[2]


# -- parameters -----------------------------------------------------------------


def _id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    index = mujoco.mj_name2id(model, kind, name)
    if index < 0:
        raise KeyError(f"no {kind.name[6:].lower()} named {name!r} in the model")
    return index


def _body_in_chassis(model: mujoco.MjModel, prefix: str, name: str) -> np.ndarray:
    """Rest position (m) of body ``prefix + name`` in the chassis frame, shape (3,)."""
    chassis = _id(model, mujoco.mjtObj.mjOBJ_BODY, prefix + "chassis")
    body = _id(model, mujoco.mjtObj.mjOBJ_BODY, prefix + name)
    pos = np.zeros(3)
    while body != chassis:  # car bodies sit in the chassis frame unrotated
        pos += model.body_pos[body]
        body = model.body_parentid[body]
    return pos


def ackermann(delta, wheelbase: float, track: float):
    """Left and right road-wheel angles (rad) for a bicycle angle ``delta`` (rad, + = left).

    Both wheels then point at one turning centre on the rear-axle line, at
    ``wheelbase / tan(delta)`` from the car's centre line; the inner wheel turns
    more than the outer. Works elementwise on arrays.
    """
    tan_delta = np.tan(delta)
    half_track = 0.5 * track
    left = np.arctan(wheelbase * tan_delta / (wheelbase - half_track * tan_delta))
    right = np.arctan(wheelbase * tan_delta / (wheelbase + half_track * tan_delta))
    return left, right


@dataclasses.dataclass(frozen=True)
class CarParams:
    """Physical numbers of one car, read from the compiled model.

    Attributes:
        wheelbase: front to rear axle distance (m).
        rear_axle: the rear axle's position along the chassis frame's x axis (m, + = forward).
        track: left to right wheel-centre distance (m).
        wheel_radius: tyre radius (m).
        max_steer: bicycle-model road-wheel angle at |steer| = 1 (rad): the upper
            end of the ``steer`` actuator's ctrlrange.
        max_brake_torque: brake torque of each front wheel at brake = 1 (N m).
        mass: total mass of the car (kg).
        rear_brake_ratio: rear wheel brake torque as a fraction of the front's.
    """

    wheelbase: float
    rear_axle: float
    track: float
    wheel_radius: float
    max_steer: float
    max_brake_torque: float
    mass: float
    rear_brake_ratio: float = REAR_BRAKE_RATIO

    @property
    def brake_torques(self) -> np.ndarray:
        """Brake torque per wheel at brake = 1 before anti-lock (N m), FL, FR, RL, RR, shape (4,)."""
        rear = self.rear_brake_ratio * self.max_brake_torque
        return np.array([self.max_brake_torque, self.max_brake_torque, rear, rear])

    @classmethod
    def from_model(cls, model: mujoco.MjModel, prefix: str = "") -> CarParams:
        """Read the parameters of the car named with ``prefix`` from ``model``."""
        front = np.array([_body_in_chassis(model, prefix, f"{w}_wheel") for w in WHEELS[:2]])
        rear = np.array([_body_in_chassis(model, prefix, f"{w}_wheel") for w in WHEELS[2:]])
        wheelbase = float(front[:, 0].mean() - rear[:, 0].mean())
        track = float(front[0, 1] - front[1, 1])
        steer = _id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, prefix + "steer")
        max_steer = float(model.actuator_ctrlrange[steer, 1])
        tyre = _id(model, mujoco.mjtObj.mjOBJ_GEOM, prefix + "rear_left_tyre")
        chassis = _id(model, mujoco.mjtObj.mjOBJ_BODY, prefix + "chassis")
        return cls(
            wheelbase=wheelbase,
            rear_axle=float(rear[:, 0].mean()),
            track=track,
            wheel_radius=float(model.geom_size[tyre, 0]),
            max_steer=max_steer,
            max_brake_torque=MAX_BRAKE_TORQUE,
            mass=float(model.body_subtreemass[chassis]),
        )


# -- model helpers --------------------------------------------------------------


def _free_body(model: mujoco.MjModel, body: int) -> tuple[int, int]:
    """The body carrying the free joint that moves ``body``, and that joint's id."""
    while body > 0:
        start = model.body_jntadr[body]
        for joint in range(start, start + model.body_jntnum[body]):
            if model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_FREE:
                return body, joint
        if model.body_jntnum[body]:
            break
        body = model.body_parentid[body]
    raise ValueError("the chassis is not moved by a free joint on itself or a welded parent")


def _subtree_joints(model: mujoco.MjModel, root: int) -> np.ndarray:
    """Ids of the joints of every body below ``root`` (``root``'s own excluded), shape (n,)."""
    inside = np.zeros(model.nbody, dtype=bool)
    for body in range(root + 1, model.nbody):  # parents come before children
        parent = model.body_parentid[body]
        inside[body] = parent == root or inside[parent]
    return np.flatnonzero(inside[model.jnt_bodyid])


def _chain_offset(model: mujoco.MjModel, body: int, ancestor: int) -> tuple[np.ndarray, np.ndarray]:
    """Rest pose of ``body`` in the frame of ``ancestor``: position (3,) m, quaternion (4,)."""
    pos, quat = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
    while body != ancestor:
        rotated, composed = np.empty(3), np.empty(4)
        mujoco.mju_rotVecQuat(rotated, pos, model.body_quat[body])
        mujoco.mju_mulQuat(composed, model.body_quat[body], quat)
        pos, quat = model.body_pos[body] + rotated, composed
        body = model.body_parentid[body]
    return pos, quat


def _quat_mat(quat: np.ndarray) -> np.ndarray:
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, quat)
    return mat.reshape(3, 3)


# -- the car --------------------------------------------------------------------


class Car:
    """A car inside a compiled model, found by its name prefix (e.g. ``"ego/"``).

    All ids are looked up once here; the methods only index arrays. The free
    joint may be on ``chassis`` itself or on a parent body it is welded to (an
    MJCF wrapper body, a PyMJCF attachment frame). State getters read
    ``qpos``/``qvel``, so they are current right after ``mj_step``.

    Args:
        model: the compiled model holding the car.
        prefix: name prefix of the car's elements, e.g. ``"ego/"`` or ``""``.
        params: override the parameters read from the model.
        anti_lock: cap each wheel's brake torque below its lock limit (see ABS_MARGIN).

    Attributes:
        params: the car's :class:`CarParams`.
        chassis_id: body id of ``chassis``.
        free_body_id: body id carrying the free joint (``chassis`` or a parent).
        wheel_dofs: dof addresses of the wheel spin joints, FL, FR, RL, RR, shape (4,).
    """

    def __init__(self, model: mujoco.MjModel, prefix: str = "", params: CarParams | None = None,
                 anti_lock: bool = True):
        self.model = model
        self.prefix = prefix
        self.params = params or CarParams.from_model(model, prefix)
        self.anti_lock = anti_lock

        def find(kind: mujoco.mjtObj, name: str) -> int:
            return _id(model, kind, prefix + name)

        self.chassis_id = find(mujoco.mjtObj.mjOBJ_BODY, "chassis")
        self._steer_act = find(mujoco.mjtObj.mjOBJ_ACTUATOR, "steer")
        self._drive_act = find(mujoco.mjtObj.mjOBJ_ACTUATOR, "throttle")
        self._brake_act = np.array([find(mujoco.mjtObj.mjOBJ_ACTUATOR, f"brake_{w}") for w in WHEELS])
        self._act_adr = model.actuator_actadr[[self._steer_act]]
        self._act_adr = self._act_adr[self._act_adr >= 0]
        steer_joints = [find(mujoco.mjtObj.mjOBJ_JOINT, f"{w}_steer") for w in WHEELS[:2]]
        spin_joints = [find(mujoco.mjtObj.mjOBJ_JOINT, f"{w}_spin") for w in WHEELS]
        self._steer_qpos = model.jnt_qposadr[steer_joints]
        self.wheel_dofs = model.jnt_dofadr[spin_joints]
        tyres = [find(mujoco.mjtObj.mjOBJ_GEOM, f"{w}_tyre") for w in WHEELS]
        self._wheel_of_geom = np.full(model.ngeom, -1)
        self._wheel_of_geom[tyres] = np.arange(4)
        self._brake_torques = self.params.brake_torques

        self.free_body_id, free_joint = _free_body(model, self.chassis_id)
        self._qpos = int(model.jnt_qposadr[free_joint])
        self._dof = int(model.jnt_dofadr[free_joint])
        self._offset_pos, self._offset_quat = _chain_offset(model, self.chassis_id, self.free_body_id)
        self._offset_forward = _quat_mat(self._offset_quat)[:, 0]
        # The usual case, the free joint on the chassis itself: pose() and speed() then read
        # the free body's state directly (the same numbers, without the offset's matrix products).
        self._on_free_joint = not self._offset_pos.any() and self._offset_forward.tolist() == [1.0, 0.0, 0.0]
        self._rot = np.empty(9)  # the free body's rotation matrix, row-major, for pose() and speed()
        # Every joint below the chassis (suspension, steering, wheels), for place().
        joints = _subtree_joints(model, self.chassis_id)
        self._joint_qpos = model.jnt_qposadr[joints]
        self._car_dofs = np.concatenate([np.arange(self._dof, self._dof + 6), model.jnt_dofadr[joints]])

    # -- commands ---------------------------------------------------------------

    def apply(self, data: mujoco.MjData, controls: Controls) -> None:
        """Write ``controls`` into ``data.ctrl`` and the brake into the model.

        steer -> ``steer`` ctrl, the bicycle angle ``-steer * max_steer`` (rad, + = left),
        which the asset's joint equalities split into Ackermann knuckle angles;
        throttle -> ``throttle`` ctrl; brake -> ``model.dof_frictionloss`` of the four
        wheel dofs, ``brake * params.brake_torques`` (N m) capped by
        :meth:`brake_limits`: Coulomb friction, a constraint that holds a stopped
        car. The asset's ``brake_*`` damper actuators (for plain MuJoCo users) stay
        at ctrl 0: a clamped damper is explicit, and a wheel reaching zero speed
        under its full torque chattered between the clamps and let the car roll
        back after a stop. The brake writes the MjModel, which is safe because each
        world has its own model.
        """
        data.ctrl[self._steer_act] = -controls.steer * self.params.max_steer
        data.ctrl[self._drive_act] = controls.throttle
        data.ctrl[self._brake_act] = 0.0  # the asset's damper brakes: for plain MuJoCo users
        torques = controls.brake * self._brake_torques
        if self.anti_lock and controls.brake > 0.0:
            torques = np.minimum(torques, self.brake_limits(data))
        self.model.dof_frictionloss[self.wheel_dofs] = torques

    def tyre_loads(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Normal force (N) and friction coefficient of each tyre contact, FL, FR, RL, RR.

        Both shape (4,); a wheel off the ground has load 0 and friction 0. Read from
        the contact forces of the last ``mj_step`` / ``mj_forward``.
        """
        loads, friction = np.zeros(4), np.zeros(4)
        if data.ncon == 0:
            return loads, friction
        wheel = self._wheel_of_geom[data.contact.geom].max(axis=1)  # tyres never touch tyres
        force = np.empty(6)
        for index in np.flatnonzero(wheel >= 0):
            mujoco.mj_contactForce(self.model, data, int(index), force)
            loads[wheel[index]] += force[0]
            friction[wheel[index]] = data.contact.friction[index, 0]
        return loads, friction

    def brake_limits(self, data: mujoco.MjData) -> np.ndarray:
        """Anti-lock cap on each wheel's brake torque (N m), shape (4,).

        ``ABS_MARGIN * mu * load * wheel_radius``; a wheel in the air gets 0. When
        no tyre touches anything (airborne, or contacts not computed yet) there is
        no cap (inf).
        """
        loads, friction = self.tyre_loads(data)
        if not loads.any():
            return np.full(4, np.inf)
        return ABS_MARGIN * friction * loads * self.params.wheel_radius

    def place(self, data: mujoco.MjData, x: float, y: float, yaw: float, speed: float = 0.0,
              *, z: float = 0.0, forward: bool = True) -> None:
        """Put the chassis origin at (x, y, z) m with heading ``yaw`` rad, driving straight.

        The car gets forward speed ``speed`` (m/s), wheels spinning at
        ``speed / wheel_radius`` rad/s, steering centred (rack, knuckles, the steering
        servo's filter state and ctrl zeroed), suspension at its rest position and no
        angular velocity. ``z`` is the ground height under the car; the tyres start
        ``STATIC_SINK`` into it, where they settle, so the car does not drop onto
        them. Runs ``mj_forward`` unless ``forward`` is False.
        """
        target_quat = np.array([math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)])
        inv_offset, free_quat, offset_world = np.empty(4), np.empty(4), np.empty(3)
        mujoco.mju_negQuat(inv_offset, self._offset_quat)
        mujoco.mju_mulQuat(free_quat, target_quat, inv_offset)
        mujoco.mju_rotVecQuat(offset_world, self._offset_pos, free_quat)
        data.qpos[self._qpos:self._qpos + 3] = np.array([x, y, z - STATIC_SINK]) - offset_world
        data.qpos[self._qpos + 3:self._qpos + 7] = free_quat
        data.qpos[self._joint_qpos] = self.model.qpos0[self._joint_qpos]
        data.qvel[self._car_dofs] = 0.0
        data.qvel[self._dof:self._dof + 2] = speed * math.cos(yaw), speed * math.sin(yaw)
        data.qvel[self.wheel_dofs] = speed / self.params.wheel_radius
        data.act[self._act_adr] = 0.0
        data.ctrl[self._steer_act] = 0.0
        if forward:
            mujoco.mj_forward(self.model, data)

    # -- state ------------------------------------------------------------------

    def _rotation(self, data: mujoco.MjData) -> np.ndarray:
        """Free body rotation matrix, shape (3, 3)."""
        return _quat_mat(data.qpos[self._qpos + 3:self._qpos + 7])

    def _omega(self, data: mujoco.MjData, rot: np.ndarray) -> np.ndarray:
        # free-joint angular velocity is in the free body's local frame
        return rot @ data.qvel[self._dof + 3:self._dof + 6]

    def position(self, data: mujoco.MjData) -> np.ndarray:
        """World position of the chassis origin (m), shape (3,)."""
        return data.qpos[self._qpos:self._qpos + 3] + self._rotation(data) @ self._offset_pos

    def heading(self, data: mujoco.MjData) -> np.ndarray:
        """Unit forward (chassis +x) direction in world axes, shape (3,)."""
        return self._rotation(data) @ self._offset_forward

    def pose(self, data: mujoco.MjData) -> np.ndarray:
        """Planar pose [x (m), y (m), yaw (rad, + = left, in [-pi, pi])], shape (3,)."""
        if self._on_free_joint:
            q = self._qpos
            mujoco.mju_quat2Mat(self._rot, data.qpos[q + 3:q + 7])
            return np.array([data.qpos[q], data.qpos[q + 1], math.atan2(self._rot[3], self._rot[0])])
        pos, forward = self.position(data), self.heading(data)
        return np.array([pos[0], pos[1], math.atan2(forward[1], forward[0])])

    def velocity3(self, data: mujoco.MjData) -> np.ndarray:
        """World linear velocity of the chassis origin (m/s), shape (3,)."""
        rot = self._rotation(data)
        linear = data.qvel[self._dof:self._dof + 3]
        if not self._offset_pos.any():  # the free joint is on the chassis itself
            return linear.copy()
        return linear + np.cross(self._omega(data, rot), rot @ self._offset_pos)

    def velocity(self, data: mujoco.MjData) -> np.ndarray:
        """World planar velocity (vx, vy) of the chassis origin (m/s), shape (2,)."""
        return self.velocity3(data)[:2]

    def speed(self, data: mujoco.MjData) -> float:
        """Signed forward speed (m/s): velocity along the heading, negative when reversing."""
        if self._on_free_joint:  # the chassis' forward axis is the rotation's first column
            mujoco.mju_quat2Mat(self._rot, data.qpos[self._qpos + 3:self._qpos + 7])
            return float(data.qvel[self._dof:self._dof + 3] @ self._rot[0::3])
        return float(self.velocity3(data) @ self.heading(data))

    def yaw_rate(self, data: mujoco.MjData) -> float:
        """Yaw rate about world z (rad/s), positive turning left."""
        return float(self._omega(data, self._rotation(data))[2])

    def acceleration(self, data: mujoco.MjData) -> np.ndarray:
        """World linear acceleration of the chassis origin (m/s^2), shape (3,).

        From ``data.qacc``: the acceleration the last ``mj_step`` / ``mj_forward``
        computed, i.e. at the state before that step. Includes the suspension's
        pitch and heave, so it is noisier than the car's centre-of-mass acceleration.
        """
        rot = self._rotation(data)
        offset = rot @ self._offset_pos
        omega = self._omega(data, rot)
        alpha = rot @ data.qacc[self._dof + 3:self._dof + 6]
        linear = data.qacc[self._dof:self._dof + 3]
        return linear + np.cross(alpha, offset) + np.cross(omega, np.cross(omega, offset))

    def steering_angles(self, data: mujoco.MjData) -> np.ndarray:
        """Current left and right knuckle angles (rad, + = left), shape (2,)."""
        return data.qpos[self._steer_qpos].copy()

    def wheel_speeds(self, data: mujoco.MjData) -> np.ndarray:
        """Wheel spin rates (rad/s, + = rolling forward), FL, FR, RL, RR, shape (4,)."""
        return data.qvel[self.wheel_dofs].copy()
