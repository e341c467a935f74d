"""Seed 000's driving task (IV.D.b): follow a town route among traffic.

The policy sees [coll, d, phi] (and v with ``observe_speed``), where d and phi
come from the route geometry (seed 000 eq. 3; phi at a waypoint ahead, see
``heading_preview``), and chooses one of Table I's
five driving actions. Reward, seed 000 eq. 5 (its "2" is a lost "and"):
    r(s, pi_sub(s)) - 20 [|d| > 2] - 200 [|d| > 3 and |phi| > 80 deg] - 400 [collision]
where pi_sub is the pure-pursuit controller's steering snapped to the nearest
driving action, and r(s, pi_sub(s)) gives ``guide_reward`` when the chosen
action is pi_sub's ("a reward ... if it follows a predetermined sub-optimal
policy"), else nothing. A reward graded by the steering difference was tried
first: its differences between neighbouring actions (0.06 per step) were too
small beside the returns for DQN to keep the car within 0.5 m of the centre.

The policy cannot see other road users, so during training a rule brakes for
them (``brake_for_traffic``: the gap to the car or red stop line ahead, from
the traffic model), standing in for the braking policy of the supervisor.
:class:`SupervisorTask` is the same drive with the front camera on: it also
emits the braking task's observation [d_obs, v, coll], d_obs from perception
(or from a red stop line ahead, whichever is closer), takes all six Table I
actions, and no rule brakes for it (``SupervisorConfig.brake_for_traffic`` is
off: the braking policy does).

Episodes end (terminated) on a collision, at the route's end, or off the road,
and are truncated at ``max_seconds``.

The town is ``town`` (a :class:`~mjdrive.roads.town.TownConfig`: blocks, pitch, lane
width, ...; ``task.town.lane_width=3.0``); the routes 0-2 exist in every layout it accepts.
The distances in the reward and the end (``lane_distance`` ...) are metres, not lane widths.

``action_mode="continuous"`` (the driving task, not the supervisor) takes CARLA's
controls directly, (throttle, steer, brake) in [0, 1] x [-1, 1] x [0, 1], for
continuous-control learners: no speed limiter, the training rule still brakes
for traffic when ``brake_for_traffic`` is on, and the guide reward is paid when
the steer's nearest driving action is pi_sub's, as in the discrete mode.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from mjdrive.checks import check_interval, check_range
from mjdrive.controllers import FollowerConfig, PurePursuit
from mjdrive.perception import EgoState, PerceptionConfig, perceive
from mjdrive.roads import TownConfig, make_town, wrap_angle
from mjdrive.scene import SceneConfig
from mjdrive.sensors import SensorConfig, SensorRig
from mjdrive.tasks.actions import (
    BRAKE,
    DRIVING_ACTIONS,
    TABLE_I,
    ActionConfig,
    action_steer,
    table_controls,
)
from mjdrive.tasks.base import (
    COLLISION,
    COMPLETED,
    CONTROL_SPEC,
    OFF_ROAD,
    RUNNING,
    ObservationSpec,
    TaskBase,
    check_action_mode,
    decisions_in,
    observation_vector,
    start_on_route,
    summed,
)
from mjdrive.tasks.braking import OBSERVATION_KEY as BRAKING_KEY
from mjdrive.tasks.braking import braking_observation_spec
from mjdrive.traffic import PedestrianConfig, TownTrafficConfig
from mjdrive.vehicle import Controls
from mjdrive.world import World

OBSERVATION_KEY = "driving_observation"


@dataclass(frozen=True)
class DrivingConfig:
    """The driving task (SI units); reward values from seed 000 eq. 5. ``town`` is the town's
    layout (:class:`~mjdrive.roads.town.TownConfig`, ``task.town.blocks_x=4``); the default is
    seed 000's 3 x 3 town."""

    guide_reward: float = 1.0            # r(s, pi_sub(s)) for agreeing with the guide
    lane_distance: float = 2.0           # m: -20 beyond this |d|
    lane_penalty: float = -20.0
    wrong_way_distance: float = 3.0      # m: -200 beyond this |d| ...
    wrong_way_angle: float = np.radians(80.0)  # rad: ... and this |phi|
    wrong_way_penalty: float = -200.0
    collision_penalty: float = -400.0
    routes: tuple[int, ...] = (0, 1, 2)  # the town's three routes (seed 000 Fig. 1)
    random_start: bool = True            # start anywhere along the first 70 % of the route
    max_seconds: float = 150.0           # s per episode
    lost_distance: float = 5.0           # m of |d| that ends the episode as off road
    traffic: int = 10                    # other cars in town
    pedestrians: int = 0                 # walkers on the sidewalks
    observe_speed: bool = False          # add v to [coll, d, phi]
    action_mode: str = "discrete"        # "discrete": Table I's actions; "continuous": CARLA's controls
    # Seed 000 takes phi as "the difference in yaw between waypoint and the
    # agent": the route's heading at a waypoint ahead (CARLA's waypoints lie a
    # few metres apart), not at the car's own projection, so a turn shows in
    # phi before the car is in it. Reward and evaluation use the exact phi.
    heading_preview: float = 3.0         # m ahead of the car's projection on the route
    brake_for_traffic: bool = True       # a rule brakes for the car or red light ahead (training)
    brake_headway: float = 6.0           # m: the rule's standstill gap, plus v^2 / (2 * 3 m/s^2)
    scenery_seed: int = 0
    town: TownConfig = field(default_factory=TownConfig)  # the town's layout (blocks, pitch, lane width, ...)
    actions: ActionConfig = field(default_factory=ActionConfig)
    guide: FollowerConfig = field(default_factory=FollowerConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)

    def validate(self) -> None:
        if not self.routes or any(r not in (0, 1, 2) for r in self.routes):
            raise ValueError(f"DrivingConfig.routes must be town route indices in [0, 2], got {self.routes!r}")
        check_range("DrivingConfig.max_seconds", self.max_seconds, 1.0, 3600.0, "s")
        check_range("DrivingConfig.traffic", self.traffic, 0, 200, integer=True)
        check_range("DrivingConfig.pedestrians", self.pedestrians, 0, 200, integer=True)
        check_range("DrivingConfig.lost_distance", self.lost_distance, 1.0, 20.0, "m")
        check_range("DrivingConfig.heading_preview", self.heading_preview, 0.0, 30.0, "m")
        check_action_mode("DrivingConfig", self.action_mode)
        check_interval("DrivingConfig.lane/wrong-way distances", (self.lane_distance, self.wrong_way_distance),
                       0.0, 20.0, "m")
        self.actions.validate()
        self.guide.validate()
        self.sensors.validate()
        self.perception.validate()
        self.town.validate()


class DrivingTask(TaskBase):
    """One world of the driving task; see the module docstring."""

    name = "driving"
    observation_key = OBSERVATION_KEY
    policy_keys = (OBSERVATION_KEY,)
    info_keys = ("reason", "speed", "d", "phi", "s", "x", "y", "guide_action", "braked")
    actions = DRIVING_ACTIONS            # the Table I rows the actions index
    senses_obstacles = False             # render the camera and emit the braking observation

    def __init__(self, config: DrivingConfig | None = None):
        self.config = cfg = config or self._default_config()
        cfg.validate()
        self.observation_specs = self.policy_specs(cfg)
        self.num_actions = len(self.actions)
        self.control_spec = CONTROL_SPEC if cfg.action_mode == "continuous" else None
        traffic = None
        if cfg.traffic or cfg.pedestrians:
            traffic = TownTrafficConfig(vehicles=cfg.traffic, pedestrians=PedestrianConfig(count=cfg.pedestrians))
        self.world = World(make_town(cfg.town), traffic=traffic, scene_config=SceneConfig(seed=cfg.scenery_seed))
        self.rig = SensorRig(self.world, cfg.sensors) if self.senses_obstacles else None
        self.max_decisions = decisions_in(cfg.max_seconds, self.world.control_period)
        self._driving_steers = np.array([action_steer(a, cfg.actions) for a in DRIVING_ACTIONS])
        self._guide: PurePursuit | None = None
        self._step: dict = {}
        self._collided = False
        self._state = None
        self._pose = None

    @staticmethod
    def _default_config() -> DrivingConfig:
        return DrivingConfig()

    @classmethod
    def policy_specs(cls, config: DrivingConfig) -> dict[str, ObservationSpec]:
        names = ("coll", "d", "phi") + (("v",) if config.observe_speed else ())
        n = len(names)
        return {OBSERVATION_KEY: ObservationSpec(names, (0.0, -10.0, -np.pi, 0.0)[:n], (1.0, 10.0, np.pi, 40.0)[:n])}

    @classmethod
    def action_count(cls, config) -> int:
        return len(cls.actions)

    # --- episodes ---------------------------------------------------------------------

    def begin_episode(self, rng: np.random.Generator, route: int | None) -> None:
        """On ``route`` (default: drawn from ``config.routes``)."""
        cfg, world = self.config, self.world
        start_on_route(world, rng, cfg.routes, cfg.random_start, cfg.actions.speed_limit, route)
        self._guide = PurePursuit(world.route, world.car.params, cfg.guide)
        self._collided = False
        self.measure()

    # --- one decision: a Table I action for one control period -------------------------

    def apply(self, action: int | Controls) -> None:
        cfg, world = self.config, self.world
        speed = world.car.speed(world.data)
        guide = self.guide_action()
        braked = cfg.brake_for_traffic and self._traffic_ahead(speed)
        if isinstance(action, Controls):  # continuous mode: the controls as given
            table_index = DRIVING_ACTIONS[self._nearest_action(action.steer)]
            controls = Controls(throttle=0.0, steer=action.steer, brake=1.0) if braked else action
        else:
            table_index = self.actions[action]
            controls = table_controls(BRAKE if braked else table_index, speed, cfg.actions)
        self._step = {"guide": guide, "table_index": table_index, "braked": braked, "controls": controls}

    def controls(self):
        return self._step["controls"]

    def after_control_step(self) -> bool:
        self._collided = self.world.contacts.collided
        return self._collided

    def measure(self) -> None:
        self._state = self.world.frenet()
        self._pose = self.world.car.pose(self.world.data)

    def end_reason(self) -> int:
        cfg, state = self.config, self._state
        if self._collided:
            return COLLISION
        if state.s[0] >= self.world.route.length - 2.0:
            return COMPLETED
        if abs(float(state.d[0])) > cfg.lost_distance or not bool(state.on_road[0]):
            return OFF_ROAD
        return RUNNING

    def reward(self, reason: int) -> tuple[float, dict[str, float]]:
        """Seed 000 eq. 5."""
        cfg = self.config
        d, phi = float(self._state.d[0]), float(self._state.phi[0])
        agreement = float(self._step["table_index"] == DRIVING_ACTIONS[self._step["guide"]])
        return summed({
            "guide": cfg.guide_reward * agreement,
            "lane": cfg.lane_penalty * float(abs(d) > cfg.lane_distance),
            "wrong_way": cfg.wrong_way_penalty * float(abs(d) > cfg.wrong_way_distance
                                                       and abs(phi) > cfg.wrong_way_angle),
            "collision": cfg.collision_penalty * float(self._collided),
        })

    def info(self) -> dict[str, float]:
        state, (x, y, _) = self._state, self._pose
        return {"speed": self.world.car.speed(self.world.data), "d": float(state.d[0]), "phi": float(state.phi[0]),
                "s": float(state.s[0]), "x": x, "y": y, "guide_action": self._step["guide"],
                "braked": float(self._step["braked"])}

    def guide_action(self) -> int:
        """pi_sub now: the driving action (index into DRIVING_ACTIONS) whose steer is nearest
        the pure-pursuit controller's."""
        world = self.world
        steer = self._guide.steer(world.car.pose(world.data), world.car.speed(world.data), world.progress)
        return self._nearest_action(steer)

    def _nearest_action(self, steer: float) -> int:
        """The driving action (index into DRIVING_ACTIONS) whose CARLA steer is nearest ``steer``."""
        return int(np.argmin(np.abs(self._driving_steers - steer)))

    # --- what the ego sees --------------------------------------------------------------

    def _traffic_ahead(self, speed: float) -> bool:
        """The training rule: brake when the car or red light ahead is within stopping reach."""
        traffic = self.world.traffic
        if traffic is None:
            return False
        gap = traffic.ego_leader[0]
        return gap < self.config.brake_headway + speed ** 2 / (2.0 * 3.0)

    def observe(self) -> dict[str, np.ndarray]:
        """[coll, d, phi] (and v), phi at the waypoint ``heading_preview`` ahead."""
        world = self.world
        speed = world.car.speed(world.data)
        values = {"coll": float(self._collided), "d": self._state.d[0],
                  "phi": self._waypoint_phi(self._state, self._pose[2]), "v": speed}
        return {OBSERVATION_KEY: observation_vector(self.observation_specs[OBSERVATION_KEY], values)}

    def _waypoint_phi(self, state, yaw: float) -> float:
        """``yaw`` (rad) minus the route's heading ``heading_preview`` m ahead (rad, wrapped)."""
        route = self.world.route
        s = min(float(state.s[0]) + self.config.heading_preview, route.length)
        return float(wrap_angle(yaw - route.path.heading(np.array([s]))[0]))


@dataclass(frozen=True)
class SupervisorConfig(DrivingConfig):
    """The supervisor's town drive (seed 000 Table 3): every route from its start, among 20 cars and
    30 pedestrians, for up to 240 s, with no rule braking (the braking policy does)."""

    random_start: bool = False
    traffic: int = 20
    pedestrians: int = 30
    max_seconds: float = 240.0
    brake_for_traffic: bool = False

    def validate(self) -> None:
        super().validate()
        if self.action_mode != "discrete":
            raise ValueError(f"SupervisorConfig.action_mode must be 'discrete' (the supervisor picks among "
                             f"Table I's actions), got {self.action_mode!r}")

    @classmethod
    def deploying(cls, trained: DrivingConfig, **changes) -> SupervisorConfig:
        """The supervisor's drive for a driving policy trained in ``trained`` (its observation and
        action settings kept), with the supervisor's defaults and then ``changes``."""
        shared = {f.name: getattr(trained, f.name) for f in fields(DrivingConfig)}
        drive = {f.name: getattr(cls, f.name) for f in fields(cls) if getattr(cls, f.name, None) != getattr(
            DrivingConfig, f.name, None)}  # the fields whose defaults this class changes
        return cls(**{**shared, **drive, **changes})


class SupervisorTask(DrivingTask):
    """Seed 000's combined architecture (Fig. 6) as a task: the driving task with the camera on.

    It emits both policies' observations, the braking task's [d_obs, v, coll] (d_obs perceived
    from the rendered images, or the red stop line ahead if closer) beside the driving one, and
    takes all six Table I actions; the learning side's supervisor picks among them.
    """

    name = "supervisor"
    policy_keys = (OBSERVATION_KEY, BRAKING_KEY)
    info_keys = (*DrivingTask.info_keys, "d_obs")
    actions = tuple(range(len(TABLE_I)))
    senses_obstacles = True

    @staticmethod
    def _default_config() -> SupervisorConfig:
        return SupervisorConfig()

    @classmethod
    def policy_specs(cls, config: DrivingConfig) -> dict[str, ObservationSpec]:
        return {**super().policy_specs(config), BRAKING_KEY: braking_observation_spec(config.perception)}

    def observe(self) -> dict[str, np.ndarray]:
        observations = super().observe()
        world, cfg = self.world, self.config
        d_obs = perceive(self.rig.render(), world.network, EgoState.of(world), cfg.perception).d_obs
        if world.traffic is not None:
            d_obs = min(d_obs, world.traffic.ego_stop_line())
        self._d_obs = d_obs
        observations[BRAKING_KEY] = observation_vector(
            self.observation_specs[BRAKING_KEY],
            {"d_obs": d_obs, "v": world.car.speed(world.data), "coll": float(self._collided)})
        return observations

    def info(self) -> dict[str, float]:
        return {**super().info(), "d_obs": self._d_obs}
