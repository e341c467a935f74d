"""The MuJoCo side of the other road users: kinematic car and walker bodies, signal lamps.

The traffic models (:mod:`mjdrive.traffic`) compute poses; this writes them
into ``data.mocap_pos``/``mocap_quat`` and the lamps' ``geom_rgba``. Cars that
are not active wait at ``PARKED`` under the ground. Cars near the ego glide
to their new poses across a control period (:meth:`RoadUsers.glide`), so a
contact with one never sees it jump; cars too far to touch the ego within a
period are left out of collision detection (:meth:`RoadUsers.limit_contacts`),
which takes 40 % off the physics step with 80 cars (39 to 24 us measured).
"""

from __future__ import annotations

import mujoco
import numpy as np

from mjdrive.roads import wrap_angle
from mjdrive.scene import PARKED, SIGNAL_RGBA, signal_geom

# Cars that could touch the ego within a control period: those within this
# reach (m) plus the distance they close at up to CLOSING_SPEED (m/s) in it.
# Only they glide, and only they are handed to MuJoCo's collision detection.
REACH = 10.0
CLOSING_SPEED = 40.0


def _yaw_quats(yaw: np.ndarray) -> np.ndarray:
    half = 0.5 * np.asarray(yaw)
    zero = np.zeros_like(half)
    return np.stack([np.cos(half), zero, zero, np.sin(half)], axis=-1)


class RoadUsers:
    """Bodies of ``cars`` kinematic cars (``traffic/{i}/chassis``), ``walkers`` pedestrians
    (``pedestrian/{i}/body``) and the signal lamps of a compiled model."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, cars: int, walkers: int,
                 approaches: int = 0):
        self.model, self.data = model, data
        self.car_rows = np.array([model.body(f"traffic/{i}/chassis").mocapid[0] for i in range(cars)], dtype=int)
        self.walker_rows = np.array([model.body(f"pedestrian/{i}/body").mocapid[0] for i in range(walkers)],
                                    dtype=int)
        # A slice writes MjData's arrays in place faster than fancy indexing.
        contiguous = cars and np.all(np.diff(self.car_rows) == 1)
        self._car_slice = slice(self.car_rows[0], self.car_rows[-1] + 1) if contiguous else self.car_rows
        self._near = None  # the cars limit_contacts last handed to collision detection, (cars,) bool
        bodies = np.array([model.body(f"traffic/{i}/chassis").id for i in range(cars)], dtype=int)
        self._car_bodies = bodies
        self._contype = model.body_contype[bodies].copy()
        self._conaffinity = model.body_conaffinity[bodies].copy()
        # MuJoCo's broad phase filters geoms by their own flags, so the cars' geoms are switched too.
        self._car_geoms = np.flatnonzero(np.isin(model.geom_bodyid, bodies))
        car_of_body = np.full(model.nbody, -1)
        car_of_body[bodies] = np.arange(cars)
        self._geom_owner = car_of_body[model.geom_bodyid[self._car_geoms]]
        self._geom_contype = model.geom_contype[self._car_geoms].copy()
        self._geom_conaffinity = model.geom_conaffinity[self._car_geoms].copy()
        lamps = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, signal_geom(k))
                          for k in range(approaches)], dtype=int)
        self._lamp_approaches = np.flatnonzero(lamps >= 0)
        self._lamp_geoms = lamps[lamps >= 0]

    @property
    def cars(self) -> int:
        return len(self.car_rows)

    def place_cars(self, poses: np.ndarray, active: np.ndarray | None = None) -> None:
        """Cars to poses [x, y, yaw] ((cars, 3)); those not ``active`` wait under the ground."""
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        if len(poses) != self.cars:
            raise ValueError(f"poses must have shape ({self.cars}, 3), got {poses.shape}")
        active = np.ones(self.cars, dtype=bool) if active is None else active
        if isinstance(self._car_slice, slice):  # write MjData's arrays through views
            position, quat = self.data.mocap_pos[self._car_slice], self.data.mocap_quat[self._car_slice]
        else:
            position, quat = np.empty((self.cars, 3)), np.empty((self.cars, 4))
        position[:, :2] = poses[:, :2]
        position[:, 2] = 0.0
        position[~active] = PARKED
        half = 0.5 * poses[:, 2]
        quat[:, 0], quat[:, 1:3], quat[:, 3] = np.cos(half), 0.0, np.sin(half)  # _yaw_quats in place
        if not isinstance(self._car_slice, slice):
            self.data.mocap_pos[self._car_slice], self.data.mocap_quat[self._car_slice] = position, quat

    def car_poses(self) -> np.ndarray:
        """Poses [x, y, yaw] of the cars as the model has them, (cars, 3)."""
        pos = self.data.mocap_pos[self.car_rows]
        quat = self.data.mocap_quat[self.car_rows]
        return np.column_stack([pos[:, :2], 2.0 * np.arctan2(quat[:, 3], quat[:, 0])])

    @staticmethod
    def reach(period: float) -> float:
        """Distance (m) within which a car could touch the ego in a control ``period`` (s)."""
        return REACH + CLOSING_SPEED * period

    def limit_contacts(self, poses: np.ndarray, ego_xy: np.ndarray, period: float) -> None:
        """Hand only the cars within :meth:`reach` of the ego to collision detection.

        The cars' bodies and geoms get zero ``contype`` and ``conaffinity``, which
        MuJoCo's broad phase skips; the per-world model makes that safe to write.
        """
        near = np.hypot(poses[:, 0] - ego_xy[0], poses[:, 1] - ego_xy[1]) < self.reach(period)
        if self._near is not None and np.array_equal(near, self._near):
            return  # the model already has these flags
        self._near = near
        self.model.body_contype[self._car_bodies] = np.where(near, self._contype, 0)
        self.model.body_conaffinity[self._car_bodies] = np.where(near, self._conaffinity, 0)
        geom_near = near[self._geom_owner]
        self.model.geom_contype[self._car_geoms] = np.where(geom_near, self._geom_contype, 0)
        self.model.geom_conaffinity[self._car_geoms] = np.where(geom_near, self._geom_conaffinity, 0)

    def glide_plan(self, start: np.ndarray, end: np.ndarray, moving: np.ndarray, ego_xy: np.ndarray,
                   period: float, fractions: np.ndarray):
        """The glide of the cars from ``start`` to ``end`` poses (cars, 3) this period: of
        those ``moving`` ((cars,) bool) within :meth:`reach` of the ego, in steps to the
        ``fractions`` (0..1, (F,)) of the way. None if nobody; else :meth:`glide` takes
        it with a step's index."""
        near = np.flatnonzero(moving & (np.hypot(start[:, 0] - ego_xy[0], start[:, 1] - ego_xy[1])
                                        < self.reach(period)))
        if len(near) == 0:
            return None
        start = start[near]
        delta = end[near] - start
        delta[:, 2] = wrap_angle(delta[:, 2])
        poses = start + fractions[:, None, None] * delta  # (F, K, 3)
        # On straight road the end pose's heading is already written.
        quats = _yaw_quats(poses[:, :, 2]) if np.any(np.abs(delta[:, 2]) > 1e-6) else None
        return self.car_rows[near], poses[:, :, :2], quats

    def glide(self, plan, step: int) -> None:
        """Put the planned cars at step ``step`` of their glide (see :meth:`glide_plan`)."""
        rows, xy, quats = plan
        self.data.mocap_pos[rows, :2] = xy[step]
        if quats is not None:
            self.data.mocap_quat[rows] = quats[step]

    def place_walkers(self, poses: np.ndarray, heights: np.ndarray) -> None:
        """Walkers to poses [x, y, yaw] ((walkers, 3)) standing at ``heights`` (m)."""
        self.data.mocap_pos[self.walker_rows, :2] = poses[:, :2]
        self.data.mocap_pos[self.walker_rows, 2] = heights
        self.data.mocap_quat[self.walker_rows] = _yaw_quats(poses[:, 2])

    def show_lights(self, lights: np.ndarray) -> None:
        """Lamp colours for the approaches' lights (RED/YELLOW/GREEN per approach)."""
        if len(self._lamp_geoms):
            self.model.geom_rgba[self._lamp_geoms] = np.array(SIGNAL_RGBA)[lights[self._lamp_approaches]]
