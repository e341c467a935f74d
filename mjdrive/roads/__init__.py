"""Road geometry: exact lanes, routes and layouts for highway and town maps.

Pure numpy; knows nothing of MuJoCo. ``make_network(name)`` is the entry point.
"""

from mjdrive.roads.geometry import Path, Segment, wrap_angle
from mjdrive.roads.highway import HighwayConfig, make_highway
from mjdrive.roads.network import Frenet, Lane, Layout, RoadNetwork, Route
from mjdrive.roads.shapes import Disc, Rect, Strip
from mjdrive.roads.town import TownConfig, make_town

NETWORKS = {"highway": make_highway, "town": make_town}


def make_network(name: str) -> RoadNetwork:
    """The default network of a scene by name ('highway' or 'town')."""
    if name not in NETWORKS:
        raise ValueError(f"scene must be one of {sorted(NETWORKS)}, got {name!r}")
    return NETWORKS[name]()


__all__ = [
    "Disc", "Frenet", "HighwayConfig", "Lane", "Layout", "NETWORKS", "Path", "Rect",
    "RoadNetwork", "Route", "Segment", "Strip", "TownConfig", "make_highway",
    "make_network", "make_town", "wrap_angle",
]
