"""A one-way multi-lane highway with gentle curves.

The road's reference line runs straight, bends left, straight, bends right and
straight again; every lane is an exact parallel offset of it. Lane 0 is the
leftmost lane and the index grows to the right, as in highway-env, so the
"right lane" reward of seed 002 means the highest index.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjdrive.checks import check_range
from mjdrive.roads.geometry import Path, Segment
from mjdrive.roads.network import Lane, Layout, RoadNetwork, Route
from mjdrive.roads.shapes import Strip


@dataclass(frozen=True)
class HighwayConfig:
    """Highway geometry (metres, radians)."""

    num_lanes: int = 3            # seed 002 drives 3 lanes, seed 004 drives 4
    lane_width: float = 4.0       # m, highway-env's StraightLane.DEFAULT_WIDTH
    length: float = 1000.0        # m along the reference line
    curve_radius: float = 1000.0  # m; gentle: 27 m/s gives 0.73 m/s^2 lateral
    curve_angle: float = 0.2      # rad swept by each of the two bends
    shoulder: float = 1.0         # m of paved shoulder beyond each edge line
    roadside: float = 12.0        # m of verge beyond the shoulder for scenery
    line_width: float = 0.15      # m, painted line width
    dash_length: float = 3.0      # m
    dash_gap: float = 9.0         # m

    def validate(self) -> None:
        check_range("HighwayConfig.num_lanes", self.num_lanes, 1, 8, integer=True)
        check_range("HighwayConfig.lane_width", self.lane_width, 2.5, 5.0)
        check_range("HighwayConfig.curve_radius", self.curve_radius, 100.0, 1e5)
        check_range("HighwayConfig.curve_angle", self.curve_angle, 0.0, 1.0)
        min_length = 2 * self.curve_radius * self.curve_angle + 30.0
        check_range("HighwayConfig.length", self.length, min_length, 1e5)


def reference_line(config: HighwayConfig) -> Path:
    """The road's centre line: straight, left bend, straight, right bend, straight."""
    arc = config.curve_radius * config.curve_angle
    straight = (config.length - 2 * arc) / 3.0
    k = 1.0 / config.curve_radius
    first = Segment(0.0, 0.0, 0.0, straight)
    segments = [first]
    for length, curvature in ((arc, k), (straight, 0.0), (arc, -k), (straight, 0.0)):
        if length > 0:
            segments.append(Segment.following(segments[-1], length, curvature))
    return Path(segments)


def lane_offset(config: HighwayConfig, index: int) -> float:
    """Lateral offset (m, left positive) of lane ``index``'s centre from the reference line."""
    return (0.5 * (config.num_lanes - 1) - index) * config.lane_width


def make_highway(config: HighwayConfig | None = None) -> RoadNetwork:
    """Build the highway network; one route per lane, each the whole lane."""
    config = config or HighwayConfig()
    config.validate()
    ref = reference_line(config)
    lanes = [
        Lane(i, f"lane {i}", ref.offset(lane_offset(config, i)), config.lane_width)
        for i in range(config.num_lanes)
    ]
    half = 0.5 * config.num_lanes * config.lane_width
    edge = half + config.shoulder
    line = 0.5 * config.line_width

    def line_at(offset: float) -> Strip:
        return Strip(ref.offset(offset), line, line)

    dividers = tuple(line_at(half - i * config.lane_width) for i in range(1, config.num_lanes))
    layout = Layout(
        road=(Strip(ref, edge, edge),),
        solid_lines=(line_at(half), line_at(-half)),
        dashed_lines=dividers,
        roadside=(
            Strip(ref.offset(edge + 0.5 * config.roadside), 0.5 * config.roadside, 0.5 * config.roadside),
            Strip(ref.offset(-edge - 0.5 * config.roadside), 0.5 * config.roadside, 0.5 * config.roadside),
        ),
        extent=_extent(ref, edge + config.roadside),
        dash=(config.dash_length, config.dash_gap),
    )
    routes = [Route(f"lane {lane.id}", [lane]) for lane in lanes]
    offsets = np.array([lane_offset(config, i) for i in range(config.num_lanes)])
    return RoadNetwork("highway", lanes, {lane.id: [] for lane in lanes}, layout, routes,
                       reference=ref, lane_offsets=offsets)


def _extent(ref: Path, half_width: float) -> tuple[float, float, float, float]:
    s, _ = ref.sample(10.0)
    points = np.concatenate([ref.frame_at(s, np.full(len(s), d)) for d in (-half_width, half_width)])
    lo, hi = points.min(axis=0), points.max(axis=0)
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])
