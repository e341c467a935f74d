"""Lanes, routes and the road network, with vectorised Frenet queries.

A :class:`RoadNetwork` holds lanes (centre-line paths with a width, driven in
the direction of the path), which lane follows which, named routes (lane
sequences), and the :class:`Layout` that the scene builder draws. It knows
nothing of MuJoCo.
"""

from __future__ import annotations

import bisect
import functools
import heapq
from dataclasses import dataclass, field

import numpy as np

from mjdrive.roads.geometry import Path, wrap_angle
from mjdrive.roads.shapes import Disc, Rect, Shape, Strip, inside_any


@dataclass(frozen=True)
class Lane:
    """One lane: its centre line (driven from s = 0 to s = length) and width (m)."""

    id: int
    name: str
    path: Path
    width: float

    @property
    def length(self) -> float:
        return self.path.length


@dataclass(frozen=True)
class Layout:
    """Everything drawn on the ground, as plain shapes.

    Attributes:
        road: the drivable surface (strips and rectangles).
        raised: sidewalk platforms, raised by ``curb_height`` (m); they are
            the curbs, and they cut their footprint out of ``road``.
        solid_lines, dashed_lines: lane markings, as strips of marking width.
        crosswalks: crosswalk areas (each drawn as zebra stripes across it).
        lots: building lots inside blocks (rectangles).
        roadside: verges beside the road where scenery (trees, poles) may stand.
        dash: (painted length, gap) of dashed lines (m).
        extent: (xmin, ymin, xmax, ymax) of the whole map (m).
    """

    road: tuple[Shape, ...]
    raised: tuple[Rect | Disc, ...] = ()
    solid_lines: tuple[Strip, ...] = ()
    dashed_lines: tuple[Strip, ...] = ()
    crosswalks: tuple[Rect, ...] = ()
    lots: tuple[Rect, ...] = ()
    roadside: tuple[Strip, ...] = ()
    dash: tuple[float, float] = (3.0, 9.0)
    extent: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    curb_height: float = 0.15
    sidewalk_width: float = 3.0

    def on_road(self, xy) -> np.ndarray:
        """Whether each point (N, 2) is on the drivable surface; (N,) bool."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        on = inside_any(self.road, xy)
        return on & ~inside_any(self.raised, xy) if self.raised else on


@dataclass(frozen=True)
class Approach:
    """One arm of a junction as traffic arrives on it.

    Attributes:
        arm: the arm's name ('E', 'N', 'W' or 'S' in the town).
        direction: unit vector from the junction's centre out along the arm (2,).
        incoming: id of the lane that arrives on this arm.
        stop_back: distance (m) from the incoming lane's end back to its stop line.
        connectors: outgoing arm name -> id of the connector lane from this arm.
        crosswalk: the crosswalk across this arm.
        signal: where this arm's traffic light stands, (x, y) m.
    """

    arm: str
    direction: tuple[float, float]
    incoming: int
    stop_back: float
    connectors: dict[str, int]
    crosswalk: Rect
    signal: tuple[float, float]


@dataclass(frozen=True)
class Junction:
    """An intersection: its node, centre (m) and the arms traffic arrives on."""

    node: tuple[int, int]
    centre: tuple[float, float]
    approaches: tuple[Approach, ...]

    @property
    def signalised(self) -> bool:
        """Three or more arms; a two-arm corner needs no signal (its turns never cross)."""
        return len(self.approaches) >= 3


@dataclass(frozen=True)
class Frenet:
    """Route-relative state of N poses; every field has shape (N,).

    Attributes:
        s: progress along the route (m).
        d: signed lateral offset from the lane centre (m, left positive);
            seed 000 eq. 3.
        phi: heading error, pose yaw minus lane heading (rad, wrapped to
            [-pi, pi), positive when the car points left of the lane).
        lane_id: id of the route lane at ``s``.
        on_road: whether the pose's position is on the drivable surface
            (computed when first read: a controller that needs only s, d and
            phi does not pay for it).
    """

    s: np.ndarray
    d: np.ndarray
    phi: np.ndarray
    lane_id: np.ndarray
    xy: np.ndarray = field(repr=False)
    layout: Layout = field(repr=False)

    @functools.cached_property
    def on_road(self) -> np.ndarray:
        return self.layout.on_road(self.xy)


class StreetGraph:
    """Shortest street routes between junctions: what a navigation system gives.

    The graph's nodes are the network's junctions (at their centres) and its edges
    the streets between neighbouring junctions, both ways, each as the straight
    line joining the two centres (the street's centre line in the town, whose
    length is the town's pitch). A route runs along those lines and may turn any
    way at a junction; it ignores lanes and their direction. Distances and next
    hops between all junctions are computed once (Dijkstra from every junction),
    so that a query for one position costs one projection onto the edges.
    """

    def __init__(self, centres, nodes, edges):
        """``centres`` (K, 2) m; ``nodes``: each junction's name (the town's (i, j));
        ``edges``: (a, b) index pairs of neighbouring junctions (once each)."""
        self.centres = np.asarray(centres, dtype=float).reshape(-1, 2)
        self.nodes = tuple(nodes)
        self._index = {node: k for k, node in enumerate(self.nodes)}
        self.edges = np.asarray(edges, dtype=int).reshape(-1, 2)
        if not len(self.edges):
            raise ValueError("a street graph needs at least one street between two junctions")
        a, b = self.centres[self.edges[:, 0]], self.centres[self.edges[:, 1]]
        self.edge_length = np.hypot(*(b - a).T)
        self._start = a
        self._unit = (b - a) / self.edge_length[:, None]
        k = len(self.centres)
        self.neighbours: list[list[tuple[int, float]]] = [[] for _ in range(k)]
        for (i, j), length in zip(self.edges.tolist(), self.edge_length.tolist()):
            self.neighbours[i].append((j, length))
            self.neighbours[j].append((i, length))
        self.distance = np.full((k, k), np.inf)   # distance[i, g]: the shortest route from i to g (m)
        self.next_hop = np.full((k, k), -1, int)  # next_hop[i, g]: the junction after i on it (-1 at g)
        for goal in range(k):
            self._dijkstra(goal)

    @classmethod
    def from_network(cls, network: RoadNetwork) -> StreetGraph:
        """The junctions of ``network`` joined by its lanes that run from one junction to another
        (each lane end taken at the nearest junction centre; connectors, whose two ends are at one
        junction, join nothing)."""
        if not network.junctions:
            raise ValueError(f"the {network.name} network has no junctions to route between")
        centres = np.array([j.centre for j in network.junctions], dtype=float)
        edges = set()
        for lane in network.lanes:
            ends = lane.path.position(np.array([0.0, lane.length]))
            near = np.argmin(np.hypot(*(ends[:, None, :] - centres[None]).transpose(2, 0, 1)), axis=1)
            if near[0] != near[1]:
                edges.add((int(min(near)), int(max(near))))
        return cls(centres, [j.node for j in network.junctions], sorted(edges))

    def index(self, node) -> int:
        """The index of junction ``node`` (its name, e.g. the town's (i, j))."""
        try:
            return self._index[tuple(node) if isinstance(node, (list, tuple, np.ndarray)) else node]
        except KeyError:
            raise ValueError(f"no junction {node!r} in the street graph") from None

    def _dijkstra(self, goal: int) -> None:
        dist, hop = self.distance[:, goal], self.next_hop[:, goal]
        dist[goal] = 0.0
        queue = [(0.0, goal)]
        while queue:
            d, i = heapq.heappop(queue)
            if d > dist[i]:
                continue
            for j, length in self.neighbours[i]:
                if d + length < dist[j] - 1e-9:
                    dist[j], hop[j] = d + length, i
                    heapq.heappush(queue, (d + length, j))

    def project(self, xy) -> tuple[int, float]:
        """The street nearest the point ``xy`` (2,) m: its edge index and the arc length (m) of the
        point's projection from the edge's first junction."""
        p = np.asarray(xy, dtype=float)[:2]
        t = np.clip(np.einsum("ij,ij->i", p - self._start, self._unit), 0.0, self.edge_length)
        gap = p - (self._start + t[:, None] * self._unit)
        edge = int(np.argmin(np.einsum("ij,ij->i", gap, gap)))
        return edge, float(t[edge])

    def route(self, xy, goal: int, ahead: float = 0.0) -> tuple[np.ndarray, float, int]:
        """The shortest street route from the point ``xy`` to junction index ``goal``.

        The point is first projected onto its nearest street; the route leaves along it
        towards the end from which the rest is shorter, whichever way the car faces (a car
        headed the wrong way sees the route behind it, and every metre on costs progress).

        Returns:
            ``(point, distance, next_junction)``: the point (2,) m ``ahead`` m along the route
            (the goal's centre when the route is shorter), the route's length (m) from the
            projection, and the index of the first junction it reaches.
        """
        edge, t = self.project(xy)
        a, b = self.edges[edge]
        length = self.edge_length[edge]
        via_a, via_b = t + self.distance[a, goal], (length - t) + self.distance[b, goal]
        towards_a = via_a <= via_b
        node, left = (int(a), t) if towards_a else (int(b), length - t)
        direction = -self._unit[edge] if node == a else self._unit[edge]
        here = self._start[edge] + t * self._unit[edge]
        distance = float(via_a if towards_a else via_b)
        if ahead <= left:
            return here + ahead * direction, distance, node
        ahead -= left
        first, i = node, node
        while i != goal:
            j = int(self.next_hop[i, goal])
            step = self.centres[j] - self.centres[i]
            length = float(np.hypot(*step))
            if ahead <= length:
                return self.centres[i] + (ahead / length) * step, distance, first
            ahead -= length
            i = j
        return self.centres[goal].copy(), distance, first


class Route:
    """A sequence of connected lanes, driven as one path."""

    def __init__(self, name: str, lanes: list[Lane]):
        if not lanes:
            raise ValueError(f"route {name!r} needs at least one lane")
        self.name = name
        self.lanes = tuple(lanes)
        self.path = Path.concatenate([lane.path for lane in lanes])
        self.lane_start = np.concatenate([[0.0], np.cumsum([l.length for l in lanes])[:-1]])
        self.lane_ids = np.array([lane.id for lane in lanes])
        self._lane_start_list = self.lane_start.tolist()  # for bisect in lane_index_at
        self.length = self.path.length

    def __repr__(self) -> str:
        return f"Route({self.name!r}, {len(self.lanes)} lanes, {self.length:.1f} m)"

    def lane_at(self, s) -> np.ndarray:
        """Id of the lane containing arc length ``s`` (shape (N,))."""
        index = np.searchsorted(self.lane_start, np.asarray(s, dtype=float), side="right") - 1
        return self.lane_ids[np.clip(index, 0, len(self.lanes) - 1)]

    def lane_index_at(self, s: float) -> int:
        """Index in :attr:`lanes` of the lane containing one arc length ``s`` (m)."""
        index = bisect.bisect_right(self._lane_start_list, s) - 1
        return min(max(index, 0), len(self.lanes) - 1)

    def waypoints(self, spacing: float = 2.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Waypoints every ``spacing`` m: s (K,), xy (K, 2), heading (K,)."""
        s, xy = self.path.sample(spacing)
        return s, xy, self.path.heading(s)

    def start_pose(self, s: float = 0.0) -> np.ndarray:
        """Pose [x, y, yaw] on the lane centre at arc length ``s``."""
        xy = self.path.position(np.array([s]))[0]
        return np.array([xy[0], xy[1], float(self.path.heading(np.array([s]))[0])])


@dataclass
class RoadNetwork:
    """Lanes, their connections, named routes and the drawn layout."""

    name: str
    lanes: list[Lane]
    successors: dict[int, list[int]]
    layout: Layout
    routes: list[Route] = field(default_factory=list)
    reference: Path | None = None
    """For a one-way multi-lane road: the line whose parallel offsets the lanes are."""
    lane_offsets: np.ndarray | None = None
    """With ``reference``: each lane centre's lateral offset from it (m, left positive)."""
    junctions: list[Junction] = field(default_factory=list)
    """Intersections, for signals and crossing pedestrians (the town's)."""
    walkways: list[Path] = field(default_factory=list)
    """Closed sidewalk loops pedestrians walk (the town's blocks)."""

    def __post_init__(self):
        # Every lane's segments side by side, for queries against all lanes at once.
        self._all_segments = Path([seg for lane in self.lanes for seg in lane.path.segments])
        self._segment_lane = np.concatenate([np.full(len(l.path.segments), l.id) for l in self.lanes])
        self._segment_half_width = 0.5 * np.array([self.lanes[i].width for i in self._segment_lane])
        self._segment_s0 = np.concatenate([lane.path.s0 for lane in self.lanes])  # within its lane

    def lane(self, lane_id: int) -> Lane:
        return self.lanes[lane_id]

    @functools.cached_property
    def street_graph(self) -> StreetGraph:
        """Shortest street routes between the junctions (built on first use); see :class:`StreetGraph`."""
        return StreetGraph.from_network(self)

    def route(self, index: int) -> Route:
        """Route by index; raises IndexError naming the valid range."""
        if not isinstance(index, (int, np.integer)) or not 0 <= index < len(self.routes):
            raise IndexError(
                f"route must be an integer in [0, {len(self.routes) - 1}] for the "
                f"{self.name} scene, got {index!r}"
            )
        return self.routes[index]

    def frenet(self, route: Route, poses, s_hint=None, window: float = 30.0) -> Frenet:
        """Route-relative state of poses [x, y, yaw] (shape (N, 3)).

        ``s_hint`` (scalar or (N,)) restricts the projection to within
        ``window`` m of the last known progress, so routes that cross
        themselves stay unambiguous.
        """
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        xy = poses[:, :2]
        if len(poses) == 1 and np.ndim(s_hint) == 0:  # one pose, the ego's: scalar code, the same numbers
            x, y, yaw = poses[0].tolist()
            if s_hint is None:
                s, d, _ = route.path.project_point(x, y)
            else:
                s, d, _ = route.path.project_point(x, y, float(s_hint) - window, float(s_hint) + window)
            phi = wrap_angle(yaw - route.path.heading_at(s))
            lane = route.lane_index_at(s)
            return Frenet(np.array([s]), np.array([d]), np.array([phi]), route.lane_ids[lane:lane + 1].copy(),
                          xy, self.layout)
        if s_hint is None:
            s, d, _ = route.path.project(xy)
        else:
            hint = np.broadcast_to(np.asarray(s_hint, dtype=float), (len(poses),))
            s, d, _ = route.path.project(xy, hint - window, hint + window)
        phi = wrap_angle(poses[:, 2] - route.path.heading(s))
        return Frenet(s, d, phi, route.lane_at(s), xy, self.layout)

    def lane_directions(self, xy, yaw: float, near: tuple[float, float, float] | None = None
                        ) -> tuple[np.ndarray, np.ndarray]:
        """Which points lie in lanes driven the way ``yaw`` (rad) points, and which
        only in lanes driven against it.

        Args:
            xy: points, shape (N, 2).
            yaw: the direction of travel to compare with (rad).
            near: optional (x, y, radius) m: only lanes passing within
                ``radius`` of (x, y) are considered (points must lie there too),
                which keeps per-frame queries cheap in a large map.

        Returns:
            ``(along, against)``, each (N,) bool: ``along`` where some lane holding
            the point runs within 90 deg of ``yaw``; ``against`` where lanes hold
            the point but all run more than 90 deg from it (the opposing lanes).
        """
        segments = None
        half_width = self._segment_half_width
        if near is not None:
            x, y, radius = near
            _, _, dist, _ = self._all_segments.offsets_per_segment(np.array([[x, y]]))
            segments = np.flatnonzero(dist[0] <= radius + half_width)
            half_width = half_width[segments]
        _, d, dist, heading = self._all_segments.offsets_per_segment(xy, segments)
        inside = (dist - np.abs(d) <= 1e-6) & (np.abs(d) <= half_width)
        aligned = np.cos(heading - yaw) > 0.0
        along = (inside & aligned).any(axis=1)
        return along, inside.any(axis=1) & ~along

    def locate(self, poses) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nearest lane to each pose [x, y, yaw] (N, 3) going the pose's way.

        Returns ``(lane_id, s, d)`` each (N,): the lane whose band holds the
        point with the smallest |d| among lanes whose heading is within 90 deg
        of the pose's yaw; lane_id is -1 where no lane holds the point.
        """
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        u, d, dist, heading = self._all_segments.offsets_per_segment(poses[:, :2])
        inside = (dist - np.abs(d) <= 1e-6) & (np.abs(d) <= self._segment_half_width)
        aligned = np.cos(heading - poses[:, 2:3]) > 0.0
        score = np.where(inside & aligned, np.abs(d), np.inf)
        best = np.argmin(score, axis=1)
        rows = np.arange(len(poses))
        found = np.isfinite(score[rows, best])
        best_id = np.where(found, self._segment_lane[best], -1)
        best_s = np.where(found, self._segment_s0[best] + u[rows, best], 0.0)
        best_d = d[rows, best]
        return best_id, best_s, np.where(best_id >= 0, best_d, np.nan)
