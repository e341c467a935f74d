"""A town: a grid of blocks with two-way two-lane streets, right-hand traffic.

Nodes (intersections) sit on a grid ``(i, j)`` at ``(i * pitch, j * pitch)``.
Each street between neighbouring nodes carries one lane each way; inside an
intersection, connector lanes join every incoming lane to the outgoing lanes
straight on (a line), to the right (a quarter circle of radius ``e - h``) and
to the left (radius ``e + h``), where ``h`` is half the road width (one lane)
and ``e = h + corner_radius`` is where the street lanes stop. The inner edge
of a right turn's band is then exactly the rounded curb of the corner.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjdrive.checks import check_range
from mjdrive.roads.geometry import Path, Segment
from mjdrive.roads.network import Approach, Junction, Lane, Layout, RoadNetwork, Route
from mjdrive.roads.shapes import Disc, Rect, Strip

Node = tuple[int, int]

# Seed 000 drives three routes (0-2); ours each contain a left and/or right turn.
# Routes 3-6 cross the town straight, through two intersections: lane following
# for a policy that sees only a camera and so cannot know where a route turns
# (seed 003). Waypoints are grid nodes; consecutive nodes share a row or a column.
# They use nodes 0-3 only, so they exist in every town TownConfig accepts (at
# least 3 x 3 blocks); in a larger town they stay in its south-west 3 x 3 blocks.
DEFAULT_ROUTES: tuple[tuple[str, tuple[Node, ...]], ...] = (
    ("east then left", ((0, 1), (2, 1), (2, 3))),
    ("north then right", ((1, 0), (1, 2), (3, 2))),
    ("west, right, left", ((3, 1), (2, 1), (2, 2), (0, 2))),
    ("straight east", ((0, 1), (3, 1))),
    ("straight west", ((3, 2), (0, 2))),
    ("straight north", ((1, 0), (1, 3))),
    ("straight south", ((2, 3), (2, 0))),
)
STRAIGHT_ROUTES = (3, 4, 5, 6)


@dataclass(frozen=True)
class TownConfig:
    """Town geometry (metres): (blocks_x + 1) x (blocks_y + 1) junctions, ``pitch`` apart.

    Every task that drives in the town (driving, supervisor, pixels, rays) has one as its
    ``town`` field, so ``task.town.blocks_x=4`` or ``task.town.lane_width=3.0`` changes its layout.
    """

    blocks_x: int = 3
    blocks_y: int = 3
    pitch: float = 70.0            # m between neighbouring street centre lines
    lane_width: float = 3.5        # m, a typical urban lane
    corner_radius: float = 4.5     # m, curb radius at block corners
    sidewalk_width: float = 3.0    # m
    crosswalk_width: float = 3.0   # m along the street
    margin: float = 20.0           # m of raised border outside the outer streets
    curb_height: float = 0.15      # m
    line_width: float = 0.15       # m

    def validate(self) -> None:
        check_range("TownConfig.blocks_x", self.blocks_x, 3, 12, integer=True)
        check_range("TownConfig.blocks_y", self.blocks_y, 3, 12, integer=True)
        check_range("TownConfig.lane_width", self.lane_width, 2.5, 5.0)
        check_range("TownConfig.corner_radius", self.corner_radius, 1.0, 20.0)
        # The sidewalk's centre line rounds a corner at corner_radius - sidewalk_width / 2.
        check_range("TownConfig.sidewalk_width", self.sidewalk_width, 0.5, 2.0 * self.corner_radius - 0.5)
        check_range("TownConfig.crosswalk_width", self.crosswalk_width, 0.5, 10.0, "m")
        check_range("TownConfig.margin", self.margin, 0.0, 200.0, "m")
        check_range("TownConfig.curb_height", self.curb_height, 0.02, 0.5, "m")
        check_range("TownConfig.line_width", self.line_width, 0.05, min(0.5, 0.5 * self.lane_width), "m")
        min_pitch = 2 * self.stop_distance + 2 * self.crosswalk_width + 10.0
        check_range("TownConfig.pitch", self.pitch, min_pitch, 500.0)

    @property
    def stop_distance(self) -> float:
        """Distance ``e`` (m) from an intersection's centre to where street lanes end."""
        return self.lane_width + self.corner_radius

    def node(self, node) -> Node:
        """The junction ``node`` = (i, j) names, a negative index counting from the far edge as in
        Python (-1: blocks_x or blocks_y); raises ValueError when it lies outside the town."""
        size = (self.blocks_x, self.blocks_y)
        whole = len(node) == 2 and all(isinstance(k, (int, np.integer)) and not isinstance(k, bool) for k in node)
        if not whole or any(not -(n + 1) <= k <= n for k, n in zip(node, size)):
            raise ValueError(f"town node {tuple(node)!r} lies outside the town's junctions (i, j) with "
                             f"i in [0, {self.blocks_x}], j in [0, {self.blocks_y}] (or negative, from the far edge)")
        return tuple(int(k) % (n + 1) for k, n in zip(node, size))


def _right(u: np.ndarray) -> np.ndarray:
    """Unit vector 90 degrees clockwise of ``u``."""
    return np.array([u[1], -u[0]])


def _angle(u: np.ndarray) -> float:
    return float(np.arctan2(u[1], u[0]))


ARMS = {"E": np.array([1.0, 0.0]), "N": np.array([0.0, 1.0]),
        "W": np.array([-1.0, 0.0]), "S": np.array([0.0, -1.0])}


class _TownBuilder:
    """Builds lanes and layout for one :class:`TownConfig`; used once by make_town."""

    def __init__(self, config: TownConfig):
        self.c = config
        self.h = config.lane_width  # half the road's width: one lane each way
        self.e = config.stop_distance
        self.nodes = [(i, j) for i in range(config.blocks_x + 1) for j in range(config.blocks_y + 1)]
        self.lanes: list[Lane] = []
        self.street: dict[tuple[Node, Node], int] = {}
        self.connector: dict[tuple[Node, str, str], int] = {}
        self.successors: dict[int, list[int]] = {}

    def position(self, node: Node) -> np.ndarray:
        return np.array(node, dtype=float) * self.c.pitch

    def arms(self, node: Node) -> list[str]:
        i, j = node
        present = {"E": i < self.c.blocks_x, "N": j < self.c.blocks_y, "W": i > 0, "S": j > 0}
        return [name for name, ok in present.items() if ok]

    def neighbour(self, node: Node, arm: str) -> Node:
        u = ARMS[arm].astype(int)
        return node[0] + int(u[0]), node[1] + int(u[1])

    def add_lane(self, name: str, segment: Segment) -> int:
        lane = Lane(len(self.lanes), name, Path([segment]), self.c.lane_width)
        self.lanes.append(lane)
        self.successors[lane.id] = []
        return lane.id

    # --- lanes ----------------------------------------------------------------------

    def build_streets(self) -> None:
        half_lane = 0.5 * self.c.lane_width
        for node in self.nodes:
            for arm in self.arms(node):
                u = ARMS[arm]
                start = self.position(node) + self.e * u + half_lane * _right(u)
                other = self.neighbour(node, arm)
                segment = Segment(start[0], start[1], _angle(u), self.c.pitch - 2 * self.e)
                self.street[(node, other)] = self.add_lane(f"street {node}->{other}", segment)

    def build_connectors(self) -> None:
        half_lane = 0.5 * self.c.lane_width
        for node in self.nodes:
            for arm_in in self.arms(node):
                travel = -ARMS[arm_in]
                start = self.position(node) + self.e * ARMS[arm_in] + half_lane * _right(travel)
                incoming = self.street[(self.neighbour(node, arm_in), node)]
                for arm_out in self.arms(node):
                    if arm_out == arm_in:
                        continue  # no U-turns
                    segment = self._turn(start, travel, ARMS[arm_out])
                    lane_id = self.add_lane(f"node {node} {arm_in}->{arm_out}", segment)
                    self.connector[(node, arm_in, arm_out)] = lane_id
                    self.successors[incoming].append(lane_id)
                    self.successors[lane_id].append(self.street[(node, self.neighbour(node, arm_out))])

    def _turn(self, start: np.ndarray, travel: np.ndarray, out: np.ndarray) -> Segment:
        heading = _angle(travel)
        half_lane = 0.5 * self.c.lane_width
        turn = travel[0] * out[1] - travel[1] * out[0]  # +1 left, -1 right, 0 straight
        if abs(turn) < 0.5:
            return Segment(start[0], start[1], heading, 2 * self.e)
        radius = self.e + half_lane if turn > 0 else self.e - half_lane
        return Segment(start[0], start[1], heading, 0.5 * np.pi * radius, np.sign(turn) / radius)

    # --- routes -----------------------------------------------------------------------

    def route(self, name: str, waypoints: tuple[Node, ...]) -> Route:
        nodes = self._expand(waypoints)
        lanes = [self.lanes[self.street[(nodes[0], nodes[1])]]]
        for prev, here, nxt in zip(nodes[:-2], nodes[1:-1], nodes[2:]):
            arm_in = self._arm_towards(here, prev)
            arm_out = self._arm_towards(here, nxt)
            lanes.append(self.lanes[self.connector[(here, arm_in, arm_out)]])
            lanes.append(self.lanes[self.street[(here, nxt)]])
        return Route(name, lanes)

    def _expand(self, waypoints: tuple[Node, ...]) -> list[Node]:
        for waypoint in waypoints:
            if not (0 <= waypoint[0] <= self.c.blocks_x and 0 <= waypoint[1] <= self.c.blocks_y):
                raise ValueError(f"route waypoint {waypoint} lies outside the town's junctions (i, j) with "
                                 f"i in [0, {self.c.blocks_x}], j in [0, {self.c.blocks_y}]")
        nodes = [waypoints[0]]
        for target in waypoints[1:]:
            here = nodes[-1]
            if here[0] != target[0] and here[1] != target[1]:
                raise ValueError(f"route waypoints {here} and {target} share no row or column")
            step = (int(np.sign(target[0] - here[0])), int(np.sign(target[1] - here[1])))
            while nodes[-1] != target:
                nodes.append((nodes[-1][0] + step[0], nodes[-1][1] + step[1]))
        return nodes

    @staticmethod
    def _arm_towards(node: Node, other: Node) -> str:
        u = np.array(other) - np.array(node)
        return next(name for name, v in ARMS.items() if np.allclose(v, np.sign(u)))

    # --- junctions and walkways ---------------------------------------------------------

    def junctions(self) -> list[Junction]:
        c = self.c
        walk_centre = self.e + 0.5 + 0.5 * c.crosswalk_width
        stop_back = 0.5 + c.crosswalk_width + 0.5  # lane end -> crosswalk -> stop line
        signal_out = self.e + 0.5 + c.crosswalk_width + 1.5
        out = []
        for node in self.nodes:
            centre = self.position(node)
            approaches = []
            for arm in self.arms(node):
                u = ARMS[arm]
                walk = Rect(*(centre + walk_centre * u), _angle(u), c.crosswalk_width, 2 * self.h)
                signal = centre + signal_out * u + (self.h + 0.6) * _right(-u)
                approaches.append(Approach(
                    arm=arm, direction=(float(u[0]), float(u[1])),
                    incoming=self.street[(self.neighbour(node, arm), node)], stop_back=stop_back,
                    connectors={o: self.connector[(node, arm, o)] for o in self.arms(node) if o != arm},
                    crosswalk=walk, signal=(float(signal[0]), float(signal[1]))))
            out.append(Junction(node, (float(centre[0]), float(centre[1])), tuple(approaches)))
        return out

    def walkways(self) -> list[Path]:
        """The sidewalk's centre line around every block: a rounded rectangle, anticlockwise."""
        c = self.c
        inset = 0.5 * c.sidewalk_width
        radius = c.corner_radius - inset
        loops = []
        for i in range(c.blocks_x):
            for j in range(c.blocks_y):
                x0, y0 = i * c.pitch + self.h, j * c.pitch + self.h
                side = c.pitch - 2 * self.h - 2 * c.corner_radius  # straight part of each edge
                first = Segment(x0 + c.corner_radius, y0 + inset, 0.0, side)
                segments = [first]
                for _ in range(4):
                    segments.append(Segment.following(segments[-1], 0.5 * np.pi * radius, 1.0 / radius))
                    segments.append(Segment.following(segments[-1], side))
                loops.append(Path(segments[:-1]))
        return loops

    # --- layout -----------------------------------------------------------------------

    def layout(self) -> Layout:
        c = self.c
        width_x = c.blocks_x * c.pitch
        width_y = c.blocks_y * c.pitch
        road = [Rect(0.5 * width_x, j * c.pitch, 0.0, width_x + 2 * self.e, 2 * self.h)
                for j in range(c.blocks_y + 1)]
        road += [Rect(i * c.pitch, 0.5 * width_y, 0.5 * np.pi, width_y + 2 * self.e, 2 * self.h)
                 for i in range(c.blocks_x + 1)]
        road += [Rect(*self.position(n), 0.0, 2 * self.e, 2 * self.e) for n in self.nodes]
        raised, lots = self._blocks()
        dashed, stops, crosswalks = self._markings()
        extent = (-self.h - c.margin, -self.h - c.margin,
                  width_x + self.h + c.margin, width_y + self.h + c.margin)
        return Layout(road=tuple(road), raised=tuple(raised), solid_lines=tuple(stops),
                      dashed_lines=tuple(dashed), crosswalks=tuple(crosswalks), lots=tuple(lots),
                      extent=extent, curb_height=c.curb_height, sidewalk_width=c.sidewalk_width)

    def _blocks(self) -> tuple[list[Rect | Disc], list[Rect]]:
        """Raised platforms (rounded blocks and the outer border) and building lots."""
        c, h, r = self.c, self.h, self.c.corner_radius
        raised: list[Rect | Disc] = []
        lots: list[Rect] = []
        inset = c.sidewalk_width + 1.0
        for i in range(c.blocks_x):
            for j in range(c.blocks_y):
                x0, y0 = i * c.pitch + h, j * c.pitch + h
                size = c.pitch - 2 * h
                cx, cy = x0 + 0.5 * size, y0 + 0.5 * size
                raised.append(Rect(cx, cy, 0.0, size, size - 2 * r))
                raised.append(Rect(cx, cy, 0.0, size - 2 * r, size))
                raised += [Disc(x, y, r) for x in (x0 + r, x0 + size - r) for y in (y0 + r, y0 + size - r)]
                lots.append(Rect(cx, cy, 0.0, size - 2 * inset, size - 2 * inset))
        width_x, width_y = c.blocks_x * c.pitch, c.blocks_y * c.pitch
        span_x, span_y = width_x + 2 * (h + c.margin), width_y + 2 * (h + c.margin)
        mid_x, mid_y = 0.5 * width_x, 0.5 * width_y
        border = [
            Rect(mid_x, -h - 0.5 * c.margin, 0.0, span_x, c.margin),
            Rect(mid_x, width_y + h + 0.5 * c.margin, 0.0, span_x, c.margin),
            Rect(-h - 0.5 * c.margin, mid_y, 0.0, c.margin, span_y),
            Rect(width_x + h + 0.5 * c.margin, mid_y, 0.0, c.margin, span_y),
        ]
        raised += border
        lot_depth = c.margin - inset
        lots += [
            Rect(mid_x, -h - inset - 0.5 * lot_depth, 0.0, width_x, lot_depth),
            Rect(mid_x, width_y + h + inset + 0.5 * lot_depth, 0.0, width_x, lot_depth),
            Rect(-h - inset - 0.5 * lot_depth, mid_y, 0.0, lot_depth, width_y),
            Rect(width_x + h + inset + 0.5 * lot_depth, mid_y, 0.0, lot_depth, width_y),
        ]
        return raised, lots

    def _markings(self) -> tuple[list[Strip], list[Strip], list[Rect]]:
        """Centre lines (dashed), stop lines (solid) and crosswalk areas."""
        c = self.c
        line = 0.5 * c.line_width
        walk_start = self.e + 0.5
        walk_end = walk_start + c.crosswalk_width
        dashed, stops, crosswalks = [], [], []
        for (a, b), lane_id in self.street.items():
            u = ARMS[self._arm_towards(a, b)]
            pa = self.position(a)
            crosswalks.append(Rect(*(pa + (walk_start + 0.5 * c.crosswalk_width) * u), _angle(u),
                                   c.crosswalk_width, 2 * self.h))
            if a < b:  # one centre line per street
                start = pa + (walk_end + 1.0) * u
                length = c.pitch - 2 * (walk_end + 1.0)
                dashed.append(Strip(Path([Segment(start[0], start[1], _angle(u), length)]), line, line))
            # Stop line across the lane that arrives at ``a`` (driven from b to a).
            arriving = -u
            centre = pa + (walk_end + 0.5) * u + 0.5 * c.lane_width * _right(arriving)
            across = _right(arriving)
            p0 = centre - 0.5 * c.lane_width * across
            stops.append(Strip(Path([Segment(p0[0], p0[1], _angle(across), c.lane_width)]), 0.2, 0.2))
        return dashed, stops, crosswalks


def make_town(config: TownConfig | None = None,
              routes: tuple[tuple[str, tuple[Node, ...]], ...] = DEFAULT_ROUTES) -> RoadNetwork:
    """Build the town network with its routes (by default the three of DEFAULT_ROUTES)."""
    config = config or TownConfig()
    config.validate()
    builder = _TownBuilder(config)
    builder.build_streets()
    builder.build_connectors()
    built_routes = [builder.route(name, waypoints) for name, waypoints in routes]
    return RoadNetwork("town", builder.lanes, builder.successors, builder.layout(), built_routes,
                       junctions=builder.junctions(), walkways=builder.walkways())
