"""Seed 001's destination-seeking car: rangefinder beams (three by default), the bearing and the distance.

The car starts at one corner of the town (by node (0, 0), heading east along
the town's south street) and must reach the far
corner (node (3, 3) in the default town, (blocks_x, blocks_y) in ``town``, the
task's :class:`~mjdrive.roads.town.TownConfig`) along the streets without hitting anything: the curbs,
and the parked cars and traffic cones spread over the streets at each reset
(seed 001's car must "follow the path or the road without hitting any
obstacles"). By default it sees three beams (straight ahead and 30 degrees either side,
as far as ``ray_range``; each beam is a pair of level rays, one at
``ray_height`` for car bodies and cones and one at ``curb_ray_height`` for
the 0.15 m curbs, reading the nearer) and the bearing (rad, + = to the left)
and distance (m) to the destination.

Options beyond seed 001 (its behaviour is the default):

* ``guidance="route"``: instead of the straight-line bearing and distance, the
  observation holds ``route_bearing``, the bearing (rad, + = left) to the point
  ``route_ahead`` m along the shortest street route to the destination (what a
  navigation system shows; :class:`~mjdrive.roads.network.StreetGraph`), and
  ``route_distance``, the route's remaining length (m). ``guidance="both"``
  gives all four.
* ``progress="route"``: closer/farther is judged by the route distance instead
  of the straight-line one.
* ``goal_range=(lo, hi)`` (m, not (0, 0)): each episode's destination is drawn
  among the junctions whose route distance from the start lies in the range (a
  curriculum from near to far destinations sets it); (0, 0) keeps ``goal``.
* ``round_trip=True``: reaching the destination does not end the episode; the
  destination switches to the start's corner (and back, on and on, seed 001's
  back and forth), paying ``goal_reward`` each time; ``info["legs"]`` counts the
  destinations reached. The episode ends on a hit or after ``max_decisions``.
* ``ray_angles``: the beams' directions (rad from the heading, + = left); seed 001's
  three by default. More beams (``task.ray_angles=0,0.2618,-0.2618,0.5236,-0.5236``: five, 15
  degrees apart) see an obstacle beside the path that three beams 30 degrees apart pass;
  the observation holds one range per beam, named by its angle (``ray_+15deg``), in the
  order given; up to 181 beams (a scanning rangefinder, a lidar's one layer:
  :func:`fan_angles`). A sensor seed 001's car does not have.
* ``beam_width`` (rad, 0 by default: thin beams): each beam as wide as a proximity
  sensor's cone, reading the nearest thing among rays a degree apart across it at
  ``ray_height`` (the curb ray stays thin: wide, it would read the curb beside the
  lane). A thin beam sees only what lies on its line, so beyond a few metres the car's
  own path (1.8 m wide) is watched by the centre beam's line alone and a cone half a
  metre beside it is passed unseen; ``task.beam_width=0.1745`` (10 degrees) covers the
  path from 10 m on (a wider beam reads the poles and trees beside the street as if
  they stood in it: 30 degrees sees them 13 m ahead).
* ``observe_lead=True``: the observation also holds ``heading_lead``, the heading
  command's lead over the car's heading (rad, + = left, within +-``max_heading_lead``).
  The actions turn that command, so without it the same beams and bearing follow
  from commands up to 120 degrees apart: the policy cannot tell a car about to turn
  from one about to go straight. Seed 001's observation lacks it.
* ``guide_reward``: paid for each decision whose action is the guide's: the turn that
  brings the heading command nearest the heading the guide wants. ``guide="route"`` wants
  the bearing to the route's look-ahead point (``route_ahead`` m along the shortest street
  route), as a navigation system's driver would turn; it does not see obstacles, and the
  hit reward teaches those. ``guide="gap"`` follows the gap
  (:mod:`mjdrive.tasks.gap_follow`): of the headings whose corridor ``gap_half_width`` m
  either side of the car's line the beams read free for ``gap_clearance`` m, the one
  nearest that bearing; it reads the policy's own beams, so the policy can learn what it
  does. ``guide="plan"`` plans over the actions themselves
  (:mod:`mjdrive.tasks.arc_planner`): of the sequences of ``plan_horizon`` actions whose
  predicted path keeps the car's footprint, grown by ``plan_margin``, clear of every point
  the beams hit (those ``scan_memory`` remembers, with it), the first action of the one that
  ends nearest that look-ahead point. The reward is shaped as the junction pixel task's guide
  shapes it (seed 000's r(s, pi_sub(s))).
* ``scan_memory`` (decisions, 0 by default): remember the hits of the last this many scans
  (:mod:`mjdrive.tasks.scan_memory`, placed by the car's own pose) and add them to the
  observation as a ring of ``MEMORY_SECTORS`` ranges around the car (``memory_+002deg``, the
  nearest remembered hit per 5-degree sector of a full turn): what passed behind the bumper,
  beside the car's body, where no beam looks. The plan guide plans against the same points.
* ``clearance=True``: the task also gives :data:`CLEARANCE_KEY`, which the policy does not
  see: for each action, how long (s, up to ``plan_horizon`` decisions) the car's footprint,
  grown by ``clearance_margin``, stays clear of the points the beams hit (and those
  ``scan_memory`` remembers) along the best sequence of actions beginning with it
  (:meth:`~mjdrive.tasks.arc_planner.ArcPlanner.clearance`). The margin is wider than the
  plan guide's, so that a swerve it allows has room for the planner's prediction error. A
  shield put after a learned policy reads it (``agents.rules.ray_shield``), as seed 004's
  layer reads the lane gaps. ``observe_clearance=True`` adds the same three clearances to the
  policy's own observation, at its end (``clearance.keep``, ``clearance.right``,
  ``clearance.left``).
* ``start="far_corner"``: the car starts by the far corner (node (3, 3), heading
  west along the north street) and the destination is ``goal`` mirrored through
  the town's centre (node (0, 0) by default): the corner start's trip the other way.
* ``town``: the town's layout (``task.town.blocks_x=4``, ``task.town.lane_width=3.0``,
  ...). ``goal`` is a junction (i, j), a negative index counting from the far edge
  (the default (-1, -1) is the far corner of any layout); the parked cars and cones
  stand on the layout's streets. A layout whose distances exceed the inputs' bounds
  (``max_distance``, and ``max_route_distance`` with route guidance) is refused: the
  inputs would saturate; raise the bound (a new policy input) for it.

Actions (seed 001 Table 4-1) turn a heading command: keep it, +20 degrees
(right, as in the paper's table) or -20 degrees (left); a steering loop at the
world's 20 Hz turns the car towards the command, and a PI loop holds the fixed
``speed``. A decision lasts ``decision_period``.

Reward (seed 001 section 4.2): ``hit_reward`` on a hit, which ends the
episode; ``goal_reward`` on reaching the destination (ends it too, unless
``round_trip``); reaching it is always judged by the straight-line distance;
``closer_reward`` when the distance fell during the decision, else
``farther_reward``; plus ``edge_reward`` within ``edge_margin`` of the map's
edge. Mounting a curb (the car's centre leaving the road) and leaving the map
count as hits.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from mjdrive.checks import check_range
from mjdrive.controllers import FollowerConfig, SpeedPID
from mjdrive.roads import TownConfig, make_town, wrap_angle
from mjdrive.roads.network import StreetGraph
from mjdrive.scene import SceneConfig
from mjdrive.sensors import SensorConfig, SensorRig
from mjdrive.tasks.base import (
    COLLISION,
    COMPLETED,
    LEFT_MAP,
    OFF_ROAD,
    RUNNING,
    ObservationSpec,
    TaskBase,
    observation_vector,
    reject_route,
    summed,
)
from mjdrive.tasks.arc_planner import ArcModel, ArcPlanner, plan_horizon_time
from mjdrive.tasks.gap_follow import gap_heading
from mjdrive.tasks.scan_memory import ScanMemory, hit_points, polar_ranges, sector_centres, to_car
from mjdrive.vehicle import Controls
from mjdrive.world import World

OBSERVATION_KEY = "rays_observation"
CLEARANCE_KEY = "clearance"  # s per action, with clearance=True: see the module docstring
CLEARANCE_NAMES = ("clearance.keep", "clearance.right", "clearance.left")  # its entries, in RAY_ACTIONS' order
KEEP, RIGHT, LEFT = 0, 1, 2
RAY_ACTIONS = ("keep heading", "turn right 20 deg", "turn left 20 deg")  # seed 001 Table 4-1: 0, +20, -20
_TURN = {KEEP: 0.0, RIGHT: -1.0, LEFT: 1.0}  # sign of the heading change (+ = left, counter-clockwise)
# The corner starts' nodes, and their lanes: from (0, 0) east along the town's south edge, and
# from the far corner (blocks_x, blocks_y) west along the north edge (-1: counted from the far edge).
_START_NODES = {"corner": (0, 0), "far_corner": (-1, -1)}
_START_STEPS = {"corner": (1, 0), "far_corner": (-1, 0)}
MAX_BEAMS = 181  # a degree apart across +-90 degrees
MEMORY_SECTORS = 72  # the scan memory's ring: 5-degree sectors of a full turn
SEED_001_BEAMS = SensorConfig().ray_angles  # seed 001's three: ahead and 30 degrees either side (rad, + = left)
GUIDANCE_NAMES = {  # the observation's entries after the beams, by RayConfig.guidance
    "bearing": ("bearing", "distance"),
    "route": ("route_bearing", "route_distance"),
    "both": ("bearing", "distance", "route_bearing", "route_distance"),
}


@dataclass(frozen=True)
class RayConfig:
    """The destination-seeking task (SI units); seed 001's rewards and actions. ``town`` is the
    town's layout (:class:`~mjdrive.roads.town.TownConfig`); ``goal`` and the corner starts follow it."""

    hit_reward: float = -5.0            # seed 001: hitting an obstacle
    goal_reward: float = 2.5            # reaching the destination
    closer_reward: float = 0.1          # moving towards the destination
    farther_reward: float = -0.05       # moving away from it
    edge_reward: float = -0.1           # too close to the edges of the map
    edge_margin: float = 10.0           # m from the map's edge that is "too close"
    turn: float = np.radians(20.0)      # rad: seed 001's 20 degree increments
    speed: float = 3.0                  # m/s, held fixed
    decision_period: float = 0.4        # s per action (8 steering updates at 20 Hz)
    steer_gain: float = 3.0             # CARLA steer per rad of heading error (19 of 20 deg in 1.2 s)
    max_heading_lead: float = np.radians(60.0)  # rad the command may lead the car's heading
    goal: tuple[int, int] = (-1, -1)    # town node (i, j) of the destination, negative from the far
                                        # edge: (-1, -1) is the far corner, (3, 3) in the default town
    start: str = "corner"               # "corner": by node (0, 0), heading east; "anywhere": any street lane;
                                        # "far_corner": by node (3, 3), heading west, to the mirrored goal
    start_heading: float = 0.05         # rad: the start heading's spread about the lane's
    goal_radius: float = 8.0            # m from the destination that counts as reached
    max_decisions: int = 800            # 320 s
    parked_cars: int = 12               # obstacles drawn onto the streets at each reset
    cones: int = 20
    obstacle_clearance: float = 25.0    # m kept free around the start
    ray_range: float = 20.0             # m a beam reads when it hits nothing
    ray_angles: tuple[float, ...] = SEED_001_BEAMS  # rad from the heading, + = left, one per beam
    beam_width: float = 0.0             # rad: each beam's full width (0: one thin ray)
    ray_height: float = 0.5             # m: car bodies and cones
    curb_ray_height: float = 0.1        # m: below the curbs' 0.15 m
    max_distance: float = 400.0         # m: the distance input's upper bound
    guidance: str = "bearing"           # "bearing": straight-line bearing and distance (seed 001);
                                        # "route": to the shortest street route; "both"
    route_ahead: float = 12.0           # m along the route of the point route_bearing points to
    max_route_distance: float = 600.0   # m: the route distance input's upper bound
    progress: str = "straight"          # closer/farther by the "straight" (seed 001) or "route" distance
    observe_lead: bool = False          # add heading_lead, the heading command's lead (rad) over the car's heading
    guide_reward: float = 0.0           # per decision turning as the guide does (see the module docstring)
    guide: str = "route"                # the guide: "route" (the route's bearing), "gap" (follow the gap)
                                        # or "plan" (plan over the actions' paths)
    gap_half_width: float = 1.5         # m either side of the car's line the gap guide keeps free
    gap_clearance: float = 10.0         # m ahead a heading must be free for the gap guide to take it
    plan_horizon: int = 4               # decisions the plan guide looks ahead (3^horizon action sequences)
    plan_margin: float = 0.3            # m the plan guide grows the car's footprint by on every side
    clearance: bool = False             # give CLEARANCE_KEY: each action's time clear (a shield's input)
    clearance_margin: float = 0.5       # m the clearances grow the footprint by (wider than plan_margin)
    observe_clearance: bool = False     # add the clearances to the policy's observation, at its end
    scan_memory: int = 0                # decisions of scans remembered and observed as a ring (0: none)
    goal_range: tuple[float, float] = (0.0, 0.0)  # m of route from the start to a drawn goal; (0, 0): goal
    round_trip: bool = False            # on reaching the destination, head back to the start's corner
    scenery_seed: int = 0
    town: TownConfig = field(default_factory=TownConfig)  # the town's layout (blocks, pitch, lane width, ...)
    speed_control: FollowerConfig = field(default_factory=FollowerConfig)

    def validate(self) -> None:
        for name in ("hit_reward", "goal_reward", "closer_reward", "farther_reward", "edge_reward", "guide_reward"):
            check_range(f"RayConfig.{name}", getattr(self, name), -1e3, 1e3)
        check_range("RayConfig.turn", self.turn, 0.01, np.pi / 2, "rad")
        check_range("RayConfig.speed", self.speed, 0.5, 20.0, "m/s")
        check_range("RayConfig.decision_period", self.decision_period, 0.05, 5.0, "s")
        check_range("RayConfig.goal_radius", self.goal_radius, 1.0, 50.0, "m")
        check_range("RayConfig.start_heading", self.start_heading, 0.0, 0.5, "rad")
        check_range("RayConfig.max_decisions", self.max_decisions, 1, 100_000, integer=True)
        check_range("RayConfig.parked_cars", self.parked_cars, 0, 48, integer=True)
        check_range("RayConfig.cones", self.cones, 0, 200, integer=True)
        check_range("RayConfig.ray_range", self.ray_range, 1.0, 200.0, "m")
        angles = self.ray_angles
        if (not 1 <= len(angles) <= MAX_BEAMS or any(not -np.pi / 2 <= a <= np.pi / 2 for a in angles)
                or (len(angles) > 1 and np.diff(np.sort(angles)).min() < np.radians(1.0) - 1e-9)
                or len(set(beam_names(angles))) != len(angles)):
            raise ValueError(f"RayConfig.ray_angles must be 1 to {MAX_BEAMS} beam angles in [-pi/2, pi/2] rad (+ = left), "
                             f"at least a degree apart and with distinct whole-degree names, got {angles!r}")
        check_range("RayConfig.beam_width", self.beam_width, 0.0, np.pi / 2, "rad")
        check_range("RayConfig.ray_height", self.ray_height, 0.2, 1.5, "m")
        check_range("RayConfig.curb_ray_height", self.curb_ray_height, 0.02, 0.14, "m")
        check_range("RayConfig.route_ahead", self.route_ahead, 0.0, 100.0, "m")
        check_range("RayConfig.max_route_distance", self.max_route_distance, 1.0, 10_000.0, "m")
        if self.start not in ("corner", "anywhere", "far_corner"):
            raise ValueError(f"RayConfig.start must be 'corner', 'anywhere' or 'far_corner', got {self.start!r}")
        if self.guide not in ("route", "gap", "plan"):
            raise ValueError(f"RayConfig.guide must be 'route', 'gap' or 'plan', got {self.guide!r}")
        check_range("RayConfig.plan_horizon", self.plan_horizon, 1, 5, integer=True)
        check_range("RayConfig.plan_margin", self.plan_margin, 0.0, 1.5, "m")
        check_range("RayConfig.clearance_margin", self.clearance_margin, 0.0, 1.5, "m")
        check_range("RayConfig.scan_memory", self.scan_memory, 0, 20, integer=True)
        check_range("RayConfig.gap_half_width", self.gap_half_width, 0.5, 5.0, "m")
        check_range("RayConfig.gap_clearance", self.gap_clearance, 1.0, self.ray_range, "m")
        if self.guidance not in GUIDANCE_NAMES:
            raise ValueError(f"RayConfig.guidance must be one of {tuple(GUIDANCE_NAMES)}, got {self.guidance!r}")
        if self.progress not in ("straight", "route"):
            raise ValueError(f"RayConfig.progress must be 'straight' or 'route', got {self.progress!r}")
        if (len(self.goal_range) != 2 or not 0.0 <= self.goal_range[0] <= self.goal_range[1] <= 10_000.0):
            raise ValueError(f"RayConfig.goal_range must be (lo, hi) m with 0 <= lo <= hi, got {self.goal_range!r}")
        self.town.validate()
        try:
            self.town.node(self.goal)
        except (TypeError, ValueError) as error:
            raise ValueError(f"RayConfig.goal: {error}") from None
        self.speed_control.validate()


def fan_angles(half_angle: float, spacing: float) -> tuple[float, ...]:
    """Beams ``spacing`` degrees apart from ``-half_angle`` to ``+half_angle`` degrees (rad, a
    rangefinder's scan; ``fan_angles(90, 3)``: 61 beams)."""
    count = int(round(2 * half_angle / spacing)) + 1
    return tuple(float(a) for a in np.radians(np.linspace(-half_angle, half_angle, count)))


def memory_names() -> tuple[str, ...]:
    """The observation's name of each sector of the scan memory's ring, by its centre's angle
    (degrees on the half, printed to a whole degree: ``memory_-178deg``, ``memory_-172deg``, ...;
    unique, kept as the shipped policy's inputs are named)."""
    return tuple(f"memory_{np.degrees(a) + 0.0:+04.0f}deg" for a in sector_centres(MEMORY_SECTORS))


def clearance_spec(config: RayConfig) -> ObservationSpec:
    """Names and bounds of :data:`CLEARANCE_KEY`'s vector (3,): one clearance (s) per action, in
    the order of :data:`RAY_ACTIONS`, from 0 to the planner's horizon (``plan_horizon`` decisions
    of ``decision_period`` s, its :attr:`~mjdrive.tasks.arc_planner.ArcPlanner.horizon_time`)."""
    horizon_time = plan_horizon_time(config.plan_horizon, config.decision_period)
    return ObservationSpec(CLEARANCE_NAMES, (0.0,) * len(CLEARANCE_NAMES), (horizon_time,) * len(CLEARANCE_NAMES))


def beam_names(angles: tuple[float, ...]) -> tuple[str, ...]:
    """The observation's name of each beam: seed 001's three as its sensors were named
    (``ray_centre``, ``ray_left``, ``ray_right``), any other set by angle (``ray_+15deg``)."""
    if tuple(angles) == SEED_001_BEAMS:
        return ("ray_centre", "ray_left", "ray_right")
    return tuple(f"ray_{np.degrees(a) + 0.0:+.0f}deg" for a in angles)  # + 0.0: -0 names as +0


def _check_input_bounds(config: RayConfig, network, graph: StreetGraph) -> None:
    """Refuse a town whose distances exceed the observation's bounds (they would be clipped, so
    the policy's input would saturate): the straight-line distance from any point of the road to
    any junction (a destination) against ``max_distance``, and the street-route distance against
    ``max_route_distance`` where the observation holds them."""
    names = GUIDANCE_NAMES[config.guidance]
    if "distance" in names:
        corners = []
        for rect in network.layout.road:  # the town's road is rectangles; the road's farthest points are corners
            c, s = np.cos(rect.yaw), np.sin(rect.yaw)
            for a, b in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
                u, v = 0.5 * a * rect.length, 0.5 * b * rect.width
                corners.append((rect.x + c * u - s * v, rect.y + s * u + c * v))
        gaps = np.array(corners)[:, None, :] - graph.centres[None]
        farthest = float(np.hypot(gaps[..., 0], gaps[..., 1]).max())
        if farthest > config.max_distance:
            raise ValueError(f"RayConfig.max_distance ({config.max_distance:g} m) is shorter than the farthest a "
                             f"point of this town's roads lies from a junction ({farthest:.1f} m): the distance "
                             f"input would saturate; set task.max_distance={np.ceil(farthest):g} or more (a new "
                             "policy input) or use a smaller town")
    if "route_distance" in names:
        # Along a street of length L between junctions a and b the route to g is the shorter of
        # t + d(a, g) and L - t + d(b, g): at most (L + d(a, g) + d(b, g)) / 2.
        a, b = graph.edges[:, 0], graph.edges[:, 1]
        longest = float((0.5 * (graph.edge_length[:, None] + graph.distance[a] + graph.distance[b])).max())
        if longest > config.max_route_distance:
            raise ValueError(f"RayConfig.max_route_distance ({config.max_route_distance:g} m) is shorter than this "
                             f"town's longest street route ({longest:.1f} m): the route distance input would "
                             f"saturate; set task.max_route_distance={np.ceil(longest):g} or more (a new policy "
                             "input) or use a smaller town")


class RayTask(TaskBase):
    """One world of the destination-seeking task; see the module docstring."""

    name = "rays"
    observation_key = OBSERVATION_KEY
    policy_keys = (OBSERVATION_KEY,)
    info_keys = ("reason", "distance", "x", "y", "min_ray", "turn", "route_distance", "legs", "guide_action")
    num_actions = len(RAY_ACTIONS)

    def __init__(self, config: RayConfig | None = None):
        self.config = cfg = config or RayConfig()
        cfg.validate()
        self.observation_specs = self.policy_specs(cfg)
        self._beam_names = beam_names(cfg.ray_angles)  # the observation's first entries, one per beam
        self._beam_angles = np.array(cfg.ray_angles)
        self._ranges = np.full(len(cfg.ray_angles), cfg.ray_range)  # m: the beams' last readings
        self._memory = ScanMemory(cfg.scan_memory) if cfg.scan_memory else None
        self._obstacles = np.zeros((0, 2))  # m, car frame: the hits last observed (or remembered), the plan guide's
        network = make_town(cfg.town)
        _check_input_bounds(cfg, network, network.street_graph)  # before the scene is compiled
        self.world = world = World(network, mocap_cars=cfg.parked_cars, cones=cfg.cones,
                                   scene_config=SceneConfig(seed=cfg.scenery_seed))
        self.rig = SensorRig(world, SensorConfig(ray_height=cfg.ray_height, ray_low_height=cfg.curb_ray_height,
                                                 ray_level=True, ray_range=cfg.ray_range,
                                                 ray_angles=tuple(cfg.ray_angles), beam_width=cfg.beam_width))
        self.speed_pid = SpeedPID(cfg.speed_control)
        # the plan guide's and the clearances' planner (None: neither is asked for)
        self.planner = (self._make_planner() if cfg.guide == "plan" or cfg.clearance or cfg.observe_clearance
                        else None)
        if cfg.clearance:
            self.observation_specs[CLEARANCE_KEY] = clearance_spec(cfg)
        self.controls_per_decision = max(1, int(round(cfg.decision_period / world.control_period)))
        self.max_decisions = cfg.max_decisions
        self.graph: StreetGraph = world.network.street_graph
        self._set_goal(cfg.town.node(cfg.goal))
        self._home = self._goal_index
        self._streets = [lane for lane in world.network.lanes if lane.name.startswith("street")]
        self._start_nodes = {start: cfg.town.node(node) for start, node in _START_NODES.items()}
        self._start_lanes = {}
        for start, (i, j) in self._start_nodes.items():
            step = _START_STEPS[start]
            name = f"street {(i, j)}->{(i + step[0], j + step[1])}"
            self._start_lanes[start] = next(lane for lane in self._streets if lane.name == name)
        self._heading_command = 0.0
        self._distance = self._previous_distance = 0.0
        self._route_distance = self._previous_route_distance = 0.0
        self._route_point = np.zeros(2)
        self._reached = self._closer = False
        self.legs = 0
        self._turn = 0.0
        self._action = self._guide_action = self._plan_action = KEEP
        self._hit = self._off_road = False
        self._off_map = False
        self._x = self._y = 0.0  # m: the car's position when the decision was judged
        self._min_ray = 0.0

    @classmethod
    def policy_specs(cls, config: RayConfig) -> dict[str, ObservationSpec]:
        r = config.ray_range
        bounds = {"bearing": (-np.pi, np.pi), "distance": (0.0, config.max_distance),
                  "route_bearing": (-np.pi, np.pi), "route_distance": (0.0, config.max_route_distance)}
        bounds["heading_lead"] = (-float(config.max_heading_lead), float(config.max_heading_lead))
        names = GUIDANCE_NAMES[config.guidance] + (("heading_lead",) if config.observe_lead else ())
        ranges = beam_names(config.ray_angles) + (memory_names() if config.scan_memory else ())
        if config.observe_clearance:
            clearances = clearance_spec(config)
            names += clearances.names
            bounds.update({n: (lo, hi) for n, lo, hi in zip(clearances.names, clearances.low, clearances.high)})
        return {OBSERVATION_KEY: ObservationSpec((*ranges, *names),
                                                 (*(0.0 for _ in ranges), *(bounds[n][0] for n in names)),
                                                 (*(r for _ in ranges), *(bounds[n][1] for n in names)))}

    def _make_planner(self) -> ArcPlanner:
        """The plan guide's planner, predicting this task's own controller and car."""
        cfg, world, params = self.config, self.world, self.world.car.params
        model = ArcModel(turns=tuple(_TURN[a] * cfg.turn for a in (KEEP, RIGHT, LEFT)), speed=cfg.speed,
                         decision_period=cfg.decision_period, steer_gain=cfg.steer_gain,
                         max_heading_lead=cfg.max_heading_lead, wheelbase=params.wheelbase,
                         max_steer=params.max_steer, rear_axle=params.rear_axle,
                         front=float(world.footprint[:, 0].max()), rear=float(world.footprint[:, 0].min()),
                         half_width=float(np.abs(world.footprint[:, 1]).max()))
        return ArcPlanner(model, horizon=cfg.plan_horizon, margin=cfg.plan_margin)

    # --- episodes ---------------------------------------------------------------------

    def begin_episode(self, rng: np.random.Generator, route: int | None) -> None:
        """At the town's first corner (or anywhere, see ``config.start``), obstacles drawn from ``rng``
        (then the destination, where ``config.goal_range`` draws it)."""
        reject_route(self, route)
        cfg, world = self.config, self.world
        world.reset(0)
        if cfg.start in self._start_lanes:
            lane = self._start_lanes[cfg.start]
            s = rng.uniform(0.0, 10.0)
        else:
            lane = self._streets[rng.integers(len(self._streets))]
            s = rng.uniform(0.0, lane.length - 10.0)
        point, heading = lane.path.pose_at(np.array([s]))
        x, y = (float(v) for v in point[0])
        yaw = float(heading[0]) + rng.uniform(-cfg.start_heading, cfg.start_heading)
        world.car.place(world.data, x, y, yaw, cfg.speed)
        self._place_obstacles(rng, np.array([x, y]))
        if self._memory is not None:
            self._memory.clear()
        self.speed_pid.reset()
        self._heading_command = yaw
        self._choose_goal(rng, np.array([x, y]))
        self._distance = self._goal_distance()
        self._update_route()
        self._reached = False
        self.legs = 0

    def _set_goal(self, node) -> None:
        self._goal_index = self.graph.index(node)
        self.goal = self.graph.centres[self._goal_index].copy()  # the junction's centre, (i, j) x pitch

    def _choose_goal(self, rng: np.random.Generator, start: np.ndarray) -> None:
        """The episode's destination and, for a round trip, its other end (the start's corner)."""
        cfg, graph = self.config, self.graph
        goal = cfg.town.node(cfg.goal)
        if cfg.start == "far_corner":  # mirrored through the town's centre
            goal = (cfg.town.blocks_x - goal[0], cfg.town.blocks_y - goal[1])
        if cfg.start in self._start_nodes:
            home = graph.index(self._start_nodes[cfg.start])
        else:
            home = int(np.argmin(np.hypot(*(graph.centres - start).T)))  # the junction nearest the start
        if cfg.goal_range != (0.0, 0.0):
            lo, hi = cfg.goal_range
            distances = np.array([graph.route(start, g)[1] for g in range(len(graph.nodes))])
            within = np.flatnonzero((distances >= lo) & (distances <= hi))
            if len(within):
                goal = graph.nodes[int(rng.choice(within))]
            else:  # none in range: the junction whose distance is nearest to it
                goal = graph.nodes[int(np.argmin(np.maximum(lo - distances, distances - hi)))]
        self._set_goal(goal)
        if home == self._goal_index:  # a round trip needs two ends: then the junction farthest by route
            home = int(np.argmax(graph.distance[:, self._goal_index]))
        self._home = home

    def _place_obstacles(self, rng, start: np.ndarray) -> None:
        """Parked cars at the curb side of random street lanes, cones anywhere across them."""
        cfg, world = self.config, self.world

        def spots(count: int, offsets) -> np.ndarray:
            chosen = []
            while len(chosen) < count:
                lane = self._streets[rng.integers(len(self._streets))]
                s = rng.uniform(8.0, lane.length - 8.0)
                point, heading = lane.path.pose_at(np.array([s]), np.array([offsets()]))
                pose = np.array([point[0, 0], point[0, 1], heading[0]])
                if np.linalg.norm(pose[:2] - start) > cfg.obstacle_clearance:
                    chosen.append(pose)
            return np.array(chosen).reshape(count, 3)

        half = 0.5 * self._streets[0].width
        if cfg.parked_cars:
            world.set_mocap_poses(spots(cfg.parked_cars, lambda: -(half - 1.0)))
        if cfg.cones:
            world.set_cone_positions(spots(cfg.cones, lambda: rng.uniform(-half + 0.3, half - 0.3))[:, :2])
        mujoco.mj_forward(world.model, world.data)

    # --- one decision: turn the heading command (KEEP, RIGHT, LEFT) and drive ----------

    def apply(self, action: int) -> None:
        self._guide_action = self.guide_action()
        self._action = action
        self._turn = _TURN[action]
        self._heading_command += self._turn * self.config.turn
        self._hit = self._off_road = False

    def after_control_step(self) -> bool:
        """A hit or mounting a curb ends the decision at once (checked every period on purpose)."""
        world = self.world
        self._hit = world.contacts.collided
        self._off_road = not bool(world.network.layout.on_road(world.car.pose(world.data)[None, :2])[0])
        return self._hit or self._off_road

    def measure(self) -> None:
        """The distances to the destination (and the last ones), the car's position and whether it left
        the map; on a round trip, a destination reached gives way to the other end."""
        cfg = self.config
        self._previous_distance, self._distance = self._distance, self._goal_distance()
        self._previous_route_distance = self._route_distance
        self._update_route()
        self._x, self._y, _ = self.world.car.pose(self.world.data)
        self._off_map = not self._inside(self._x, self._y, 0.0)
        self._reached = self._distance <= cfg.goal_radius
        self._closer = self._progress_made()  # on a round trip, judged on the leg just finished
        if not self._reached or self._hit or self._off_road:
            return
        self.legs += 1
        if cfg.round_trip and not self._off_map:
            here = self._goal_index
            self._set_goal(self.graph.nodes[self._home])
            self._home = here
            self._distance = self._previous_distance = self._goal_distance()
            self._update_route()
            self._previous_route_distance = self._route_distance

    def _progress_made(self) -> bool:
        if self.config.progress == "route":
            return self._route_distance < self._previous_route_distance
        return self._distance < self._previous_distance

    def end_reason(self) -> int:
        if self._hit:
            return COLLISION
        if self._off_map:
            return LEFT_MAP
        if self._off_road:
            return OFF_ROAD
        return COMPLETED if self._reached and not self.config.round_trip else RUNNING

    def reward(self, reason: int) -> tuple[float, dict[str, float]]:
        """Seed 001 section 4.2."""
        cfg = self.config
        hit = self._hit or self._off_road
        return summed({
            "hit": cfg.hit_reward * float(hit or self._off_map),
            "goal": cfg.goal_reward * float(self._reached and not hit),
            "progress": cfg.closer_reward if self._closer else cfg.farther_reward,
            "edge": cfg.edge_reward * float(not self._inside(self._x, self._y, cfg.edge_margin)),
            "guide": cfg.guide_reward * float(self._action == self._guide_action),
        })

    def info(self) -> dict[str, float]:
        return {"distance": self._distance, "x": float(self._x), "y": float(self._y), "min_ray": self._min_ray,
                "turn": self._turn, "route_distance": self._route_distance, "legs": float(self.legs),
                "guide_action": float(self._guide_action)}

    def guide_action(self) -> int:
        """The guide's action now: the turn (KEEP, RIGHT or LEFT) whose heading command, clamped as
        :meth:`controls` clamps it, lies nearest the heading the guide wants: the bearing to the
        route's look-ahead point, or (``guide="gap"``) the free heading nearest it as the beams
        last read (:func:`~mjdrive.tasks.gap_follow.gap_heading`); with ``guide="plan"``, the
        planner's first action (:class:`~mjdrive.tasks.arc_planner.ArcPlanner`), planned when
        the task last observed (:meth:`observe`)."""
        cfg = self.config
        x, y, yaw = self.world.car.pose(self.world.data)
        if cfg.guide == "plan":
            return self._plan_action
        wanted = wrap_angle(np.arctan2(self._route_point[1] - y, self._route_point[0] - x) - yaw)  # car frame
        if cfg.guide == "gap":
            wanted = gap_heading(self._ranges, self._beam_angles, wanted, cfg.ray_range, cfg.gap_half_width,
                                 cfg.gap_clearance)
        lead = wrap_angle(self._heading_command - yaw)
        errors = [abs(wrap_angle(self._clamped(lead + _TURN[a] * cfg.turn) - wanted)) for a in (KEEP, RIGHT, LEFT)]
        return (KEEP, RIGHT, LEFT)[int(np.argmin(errors))]  # ties keep the heading

    # --- control and sensing ------------------------------------------------------------

    def controls(self) -> Controls:
        """Steer towards the heading command and hold the speed. The command is first clamped to
        within ``max_heading_lead`` of the car's heading (it is updated here), so that turning
        on and on cannot wind it up."""
        cfg, world = self.config, self.world
        yaw = float(world.car.pose(world.data)[2])
        lead = self._clamped(wrap_angle(self._heading_command - yaw))
        self._heading_command = yaw + lead
        speed = world.car.speed(world.data)
        throttle, brake = self.speed_pid.pedals(cfg.speed, speed, world.control_period)
        steer = float(np.clip(-cfg.steer_gain * lead, -1.0, 1.0))  # CARLA: negative steers left
        return Controls(throttle=throttle, steer=steer, brake=brake)

    def _clamped(self, lead: float) -> float:
        """A heading command's lead over the car's heading (rad), held within ``max_heading_lead``."""
        return float(np.clip(lead, -self.config.max_heading_lead, self.config.max_heading_lead))

    def _goal_distance(self) -> float:
        return float(np.linalg.norm(self.world.car.pose(self.world.data)[:2] - self.goal))

    def _update_route(self) -> None:
        """The point ``route_ahead`` m along the shortest street route to the destination, and the
        route's remaining length (m), from where the car is now; observe() reads them, so that a
        decision queries the street graph once."""
        self._route_point, self._route_distance, _ = self.graph.route(
            self.world.car.pose(self.world.data)[:2], self._goal_index, self.config.route_ahead)

    def _inside(self, x: float, y: float, margin: float) -> bool:
        xmin, ymin, xmax, ymax = self.world.network.layout.extent
        return xmin + margin <= x <= xmax - margin and ymin + margin <= y <= ymax - margin

    def observe(self) -> dict[str, np.ndarray]:
        """The beams' ranges (m, one per ``ray_angles``), the bearing (rad, + = left) and the distance (m) to the destination
        (or to the route's look-ahead point and along the route, see ``config.guidance``), with
        ``config.scan_memory`` the remembered hits' ring (m, after the beams), and with
        ``config.observe_lead`` the heading command's lead over the car's heading (rad, + = left)."""
        world, cfg = self.world, self.config
        x, y, yaw = world.car.pose(world.data)
        dx, dy = self.goal - np.array([x, y])
        self._ranges = self.rig.rays()
        values = dict(zip(self._beam_names, self._ranges, strict=True))
        if self.planner is not None or self._memory is not None:
            self._obstacles = hit_points(self._ranges, self._beam_angles, cfg.ray_range, world.ego_front)
        if self._memory is not None:
            pose = np.array([x, y, yaw])
            self._memory.add(self._obstacles, pose)
            self._obstacles = self._memory.points(pose)
            ring = polar_ranges(self._obstacles, MEMORY_SECTORS, cfg.ray_range)
            values.update(zip(memory_names(), ring, strict=True))
        values["bearing"] = float(wrap_angle(np.arctan2(dy, dx) - yaw))
        values["distance"] = float(np.hypot(dx, dy))
        if cfg.guidance != "bearing":
            point, values["route_distance"] = self._route_point, self._route_distance
            values["route_bearing"] = float(wrap_angle(np.arctan2(point[1] - y, point[0] - x) - yaw))
        lead = wrap_angle(self._heading_command - yaw)
        values["heading_lead"] = float(lead)
        if cfg.guide == "plan":  # planned here, against the hits just observed (or remembered)
            goal = to_car(self._route_point[None, :], np.array([x, y, yaw]))[0]
            self._plan_action = (KEEP, RIGHT, LEFT)[self.planner.plan(self._obstacles, goal, lead)]
        if cfg.clearance or cfg.observe_clearance:  # the planner's actions are ordered as KEEP, RIGHT, LEFT: 0, 1, 2
            clearance = self.planner.clearance(self._obstacles, lead, cfg.clearance_margin)
            values.update(zip(CLEARANCE_NAMES, clearance, strict=True))
        observation = observation_vector(self.observation_specs[OBSERVATION_KEY], values)
        self._min_ray = float(observation[:len(self._beam_names)].min())
        observations = {OBSERVATION_KEY: observation}
        if cfg.clearance:
            observations[CLEARANCE_KEY] = clearance.astype(np.float32)
        return observations
