"""Lanes, routes and the road network, with vectorised Frenet queries.

A :class:`RoadNetwork` holds lanes (centre-line paths with a width, driven in
the direction of the path), which lane follows which, named routes (lane
sequences), and the :class:`Layout` that the scene builder draws. It knows
nothing of MuJoCo.
"""

from __future__ import annotations

import bisect
import functools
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
    layout: "Layout" = field(repr=False)

    @functools.cached_property
    def on_road(self) -> np.ndarray:
        return self.layout.on_road(self.xy)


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
