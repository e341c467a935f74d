"""One simulated world: a compiled scene, its data, the ego car and its route.

A world is built once (scene composition and compilation) and then reset by
writing state, never recompiled. It steps the physics at the car's timestep
and takes one :class:`~mjdrive.vehicle.Controls` per control period.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from mjdrive.road_users import RoadUsers
from mjdrive.roads import Frenet, RoadNetwork, Route, make_network
from mjdrive.scene import EGO_PREFIX, PARKED, SceneConfig, add_cone, add_mocap_car, add_pedestrian, build_scene
from mjdrive.semantics import SemanticClass, geom_classes
from mjdrive.traffic import make_traffic, traffic_capacity
from mjdrive.vehicle import Car, Controls

DEFAULT_CONTROL_PERIOD = 0.05  # s: 20 Hz, CARLA's usual fixed_delta_seconds
# Physics steps between checks of the ego's contacts: 0.015 s, well inside the
# ~0.04 s a MuJoCo impact lasts (contact time constant 0.02 s).
CONTACT_CHECK_STEPS = 3

# Contacts with these classes are driving, not collisions.
_NOT_OBSTACLES = (SemanticClass.TERRAIN, SemanticClass.ROAD, SemanticClass.LANE_MARKING)


class World:
    """A scene with the ego car, stepped at a fixed control period.

    Args:
        scene: 'town' or 'highway', or a prebuilt :class:`RoadNetwork`.
        control_period: seconds of simulated time per :meth:`step` (a whole
            number of physics steps).
        mocap_cars: number of kinematic cars to add (moved by writing
            ``data.mocap_pos``/``mocap_quat``, see :meth:`set_mocap_poses`).
        cones: number of traffic cones to add (``assets/props/cone.xml``, placed
            by :meth:`set_cone_positions`).
        scene_config: scenery choices (seeded buildings and trees).
        traffic: a traffic configuration (``mjdrive.traffic``); the world then
            adds as many kinematic cars as it needs and moves them every step.
    """

    def __init__(self, scene: str | RoadNetwork = "town", *,
                 control_period: float = DEFAULT_CONTROL_PERIOD, mocap_cars: int = 0, cones: int = 0,
                 scene_config: SceneConfig | None = None, traffic=None):
        self.network = make_network(scene) if isinstance(scene, str) else scene
        walkers = 0
        if traffic is not None:
            mocap_cars = max(mocap_cars, traffic_capacity(traffic))
            walkers = getattr(getattr(traffic, "pedestrians", None), "count", 0)
        spec = build_scene(self.network, scene_config)
        for i in range(mocap_cars):
            add_mocap_car(spec, f"traffic/{i}", paint=i)
        for i in range(walkers):
            add_pedestrian(spec, f"pedestrian/{i}")
        for i in range(cones):
            add_cone(spec, f"cone/{i}")
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.car = Car(self.model, EGO_PREFIX)
        self.n_substeps = _substeps(control_period, self.model.opt.timestep)
        self.control_period = self.n_substeps * self.model.opt.timestep
        self._chunks = [min(CONTACT_CHECK_STEPS, self.n_substeps - k)
                        for k in range(0, self.n_substeps, CONTACT_CHECK_STEPS)]
        # How far through the period each chunk ends: where the gliding cars stand then.
        self._chunk_ends = np.cumsum(self._chunks) / self.n_substeps
        self.geom_class = geom_classes(self.model)
        self._ego_solid = np.zeros(self.model.ngeom, dtype=bool)
        self._ego_solid[self._solid_geoms_of(self.car.chassis_id)] = True
        self._obstacle = ~np.isin(self.geom_class, _NOT_OBSTACLES)
        self.contacts = ContactRecord()
        self._force = np.zeros(6)
        touch = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SENSOR, EGO_PREFIX + "collision_touch")
        self._touch = int(self.model.sensor_adr[touch]) if touch >= 0 else None
        self.route: Route = self.network.route(0)
        self.route_index = 0  # the index of self.route in self.network
        self._progress = 0.0
        self.footprint = footprint(self.model, self.car.chassis_id)
        """The ego's (and every traffic car's) footprint corners in the car frame (m), (4, 2)."""
        self.ego_front = float(self.footprint[:, 0].max())
        """Distance (m) from the car's origin forward to its front bumper."""
        self.traffic = None if traffic is None else make_traffic(
            self.network, traffic, mocap_cars, self.footprint)
        signals = getattr(self.traffic, "signals", None)
        self._cone_rows = np.array([self.model.body(f"cone/{i}/body").mocapid[0] for i in range(cones)], dtype=int)
        self.road_users = RoadUsers(self.model, self.data, mocap_cars, walkers,
                                    0 if signals is None else len(signals.approach_junction))

    def _solid_geoms_of(self, root_body: int) -> np.ndarray:
        """Ids of the collision geoms (contype bit 2) in the subtree of ``root_body``."""
        in_subtree = np.zeros(self.model.nbody, dtype=bool)
        for body in range(self.model.nbody):
            b = body
            while b > 0 and b != root_body:
                b = self.model.body_parentid[b]
            in_subtree[body] = b == root_body
        solid = (self.model.geom_contype & 2) != 0
        return np.flatnonzero(in_subtree[self.model.geom_bodyid] & solid)

    # --- episode control ---------------------------------------------------------------

    @property
    def time(self) -> float:
        """Simulated time since the last reset (s)."""
        return float(self.data.time)

    def reset(self, route: int = 0, s: float = 0.0, speed: float = 0.0, seed: int | None = None) -> None:
        """Put the ego on ``route`` (index) at arc length ``s`` (m) with ``speed`` (m/s);
        traffic, if any, respawns around it, deterministic in ``seed``."""
        self.route = self.network.route(route)
        self.route_index = route
        if not (np.isfinite(s) and 0.0 <= s < self.route.length):
            raise ValueError(f"s must be in [0, {self.route.length:.1f}) m on route {route}, got {s}")
        mujoco.mj_resetData(self.model, self.data)
        self.contacts = ContactRecord()
        x, y, yaw = self.route.start_pose(s)
        self.car.apply(self.data, Controls())
        self.car.place(self.data, x, y, yaw, speed)
        self._progress = s
        if self.traffic is not None:
            self.traffic.reset(np.array([x, y, yaw]), speed, seed)
            self._traffic_poses = self.traffic.poses()
            self._show_traffic()
            self.road_users.limit_contacts(self._traffic_poses, np.array([x, y]), self.control_period)
            mujoco.mj_forward(self.model, self.data)

    def step(self, controls: Controls) -> None:
        """Apply ``controls`` and advance one control period.

        Physics runs in chunks of ``CONTACT_CHECK_STEPS`` steps; the ego's
        contacts are checked after each, so an impact inside the period is not
        missed (MuJoCo's contacts last several steps: see :attr:`contacts`).
        Traffic, if any, moves once per period: cars near the ego glide to their
        new poses chunk by chunk, so a contact never sees one jump; the rest jump.
        """
        self.car.apply(self.data, controls)
        self.contacts = ContactRecord()
        glide = self._move_traffic() if self.traffic is not None else None
        for chunk, steps in enumerate(self._chunks):
            if glide is not None:
                self.road_users.glide(glide, chunk)
            mujoco.mj_step(self.model, self.data, nstep=steps)
            self._record_contacts(steps * self.model.opt.timestep)

    def _move_traffic(self):
        """Advance traffic one period and show its end state; returns the glide plan of
        the cars near the ego (see :class:`RoadUsers`), or None."""
        was_active, start = self.traffic.active.copy(), self._traffic_poses
        ego = self.car.pose(self.data)
        self.traffic.advance(self.control_period, ego, self.car.speed(self.data))
        self._traffic_poses = self.traffic.poses()
        self._show_traffic()
        self.road_users.limit_contacts(self._traffic_poses, ego[:2], self.control_period)
        return self.road_users.glide_plan(start, self._traffic_poses, was_active & self.traffic.active,
                                          ego[:2], self.control_period, self._chunk_ends)

    def _show_traffic(self) -> None:
        """Write the traffic's cars, walkers and lights into the model."""
        users, traffic = self.road_users, self.traffic
        users.place_cars(self._traffic_poses, traffic.active)
        signals = getattr(traffic, "signals", None)
        if signals is not None:
            users.show_lights(signals.lights(traffic.time))
            walkers = traffic.pedestrians.poses()
            layout = self.network.layout
            users.place_walkers(walkers, layout.curb_height * ~layout.on_road(walkers[:, :2]))

    def _record_contacts(self, duration: float) -> None:
        """Add the ego's current obstacle contacts, held for ``duration`` s, to :attr:`contacts`."""
        # Fast path: the car's touch sensor over its body reads zero unless
        # something touches the body (tyres are bodies of their own).
        if self._touch is not None and self.data.sensordata[self._touch] == 0.0:
            return
        if self.data.ncon == 0:
            return
        geom = self.data.contact.geom
        mine = self._ego_solid[geom]
        hits = np.flatnonzero(mine.any(axis=1) & self._obstacle[np.where(mine[:, 0], geom[:, 1], geom[:, 0])])
        for i in hits:  # rarely more than a few
            other = geom[i, 1] if mine[i, 0] else geom[i, 0]
            mujoco.mj_contactForce(self.model, self.data, int(i), self._force)
            self.contacts.add(int(other), int(self.geom_class[other]), abs(self._force[0]) * duration)

    # --- state -----------------------------------------------------------------------------

    @property
    def progress(self) -> float:
        """The ego's last known progress s along its route (m), from :meth:`frenet`."""
        return self._progress

    def frenet(self) -> Frenet:
        """The ego's route-relative state (arrays of shape (1,)), tracking progress."""
        state = self.network.frenet(self.route, self.car.pose(self.data)[None], s_hint=self._progress)
        self._progress = float(state.s[0])
        return state

    def collisions(self) -> np.ndarray:
        """Semantic classes of everything the ego's body hit during the last step (K,), int.

        Tyre contacts with ground and curbs are driving, not collisions.
        """
        return np.array(sorted(self.contacts.classes), dtype=int)

    def mocap_poses(self) -> np.ndarray:
        """Poses [x, y, yaw] of the kinematic cars, shape (mocap_cars, 3)."""
        return self.road_users.car_poses()

    def traffic_footprints(self) -> np.ndarray:
        """Footprint corners of the kinematic cars on the road (m), shape (K, 4, 2); cars
        waiting under the ground are left out."""
        placed = self.data.mocap_pos[self.road_users.car_rows, 2] > -1.0
        poses = self.mocap_poses()[placed]
        c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        rotation = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], axis=1)  # (K, 2, 2)
        return poses[:, None, :2] + np.einsum("cj,kji->kci", self.footprint, rotation)

    def set_mocap_poses(self, poses: np.ndarray, active: np.ndarray | None = None) -> None:
        """Move the kinematic cars to poses [x, y, yaw] (shape (mocap_cars, 3)); cars
        not ``active`` ((mocap_cars,) bool) wait under the ground."""
        self.road_users.place_cars(poses, active)

    def set_cone_positions(self, xy: np.ndarray, active: np.ndarray | None = None) -> None:
        """Stand the cones at ground points ``xy`` (shape (cones, 2), m); cones not
        ``active`` ((cones,) bool) wait under the ground."""
        xy = np.asarray(xy, dtype=float)
        if xy.shape != (len(self._cone_rows), 2):
            raise ValueError(f"cone positions must have shape ({len(self._cone_rows)}, 2), got {xy.shape}")
        active = np.ones(len(xy), dtype=bool) if active is None else np.asarray(active, dtype=bool)
        positions = np.column_stack([xy, np.zeros(len(xy))])
        positions[~active] = PARKED
        self.data.mocap_pos[self._cone_rows] = positions

    def cone_positions(self) -> np.ndarray:
        """Ground points (m) of the cones standing in the scene, shape (K, 2)."""
        positions = self.data.mocap_pos[self._cone_rows]
        return positions[positions[:, 2] > -1.0, :2].copy()


def footprint(model: mujoco.MjModel, body: int) -> np.ndarray:
    """Corners of the footprint of ``body``'s solid boxes in its own frame (m), shape (4, 2).

    Order: front-left, front-right, rear-right, rear-left.
    """
    geoms = np.flatnonzero((model.geom_bodyid == body) & ((model.geom_contype & 2) != 0))
    pos, size = model.geom_pos[geoms], model.geom_size[geoms]
    front, rear = np.max(pos[:, 0] + size[:, 0]), np.min(pos[:, 0] - size[:, 0])
    left, right = np.max(pos[:, 1] + size[:, 1]), np.min(pos[:, 1] - size[:, 1])
    return np.array([[front, left], [front, right], [rear, right], [rear, left]])


@dataclass
class ContactRecord:
    """What the ego's body touched during one control period.

    Attributes:
        impulse: total normal impulse of those contacts (N s).
        classes: semantic classes of the things touched.
        strongest_class: class of the thing with the largest impulse (0 if none).
    """

    impulse: float = 0.0
    classes: set[int] = field(default_factory=set)
    strongest_class: int = 0
    _by_geom: dict[int, float] = field(default_factory=dict, repr=False)

    def add(self, geom: int, cls: int, impulse: float) -> None:
        self.impulse += impulse
        self.classes.add(cls)
        self._by_geom[geom] = self._by_geom.get(geom, 0.0) + impulse
        if self._by_geom[geom] >= max(self._by_geom.values()):
            self.strongest_class = cls

    @property
    def collided(self) -> bool:
        return bool(self.classes)


def _substeps(control_period: float, timestep: float) -> int:
    n = int(round(control_period / timestep))
    if not (np.isfinite(control_period) and n >= 1 and abs(n * timestep - control_period) < 1e-9):
        raise ValueError(
            f"control_period must be a positive multiple of the physics timestep {timestep} s, "
            f"got {control_period}"
        )
    return n
