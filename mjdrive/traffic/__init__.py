"""Traffic: vectorised models of the other road users, moved as kinematic bodies.

Each model keeps numpy arrays over all its agents and is advanced once per
control period by the world, which writes the resulting poses into MuJoCo's
mocap bodies. A model offers ``reset(ego_pose, ego_speed, seed)``,
``advance(dt, ego_pose, ego_speed)``, ``poses()`` ((capacity, 3) [x, y, yaw])
and ``active`` ((capacity,) bool).
"""

from mjdrive.traffic.highway import EgoOnRoad, HighwayTraffic, HighwayTrafficConfig, PoissonConfig
from mjdrive.traffic.idm import IDMConfig, MOBILConfig, idm_acceleration
from mjdrive.traffic.pedestrians import PedestrianConfig, Pedestrians
from mjdrive.traffic.signals import SignalConfig, Signals
from mjdrive.traffic.town import TownTraffic, TownTrafficConfig


def traffic_capacity(config) -> int:
    """How many kinematic cars a traffic configuration needs at most."""
    if isinstance(config, HighwayTrafficConfig):
        return config.vehicles if config.poisson is None else max(config.vehicles, config.poisson.pool)
    if isinstance(config, TownTrafficConfig):
        return config.vehicles
    raise TypeError(f"traffic must be a HighwayTrafficConfig or TownTrafficConfig, got {type(config).__name__}")


def make_traffic(network, config, capacity: int, footprint):
    """The traffic model for ``config`` on ``network`` with ``capacity`` kinematic cars."""
    if isinstance(config, HighwayTrafficConfig):
        return HighwayTraffic(network, config, capacity, footprint)
    if isinstance(config, TownTrafficConfig):
        return TownTraffic(network, config, capacity, footprint)
    raise TypeError(f"traffic must be a HighwayTrafficConfig or TownTrafficConfig, got {type(config).__name__}")


__all__ = ["EgoOnRoad", "HighwayTraffic", "HighwayTrafficConfig", "IDMConfig", "MOBILConfig",
           "PedestrianConfig", "Pedestrians", "PoissonConfig", "SignalConfig", "Signals", "TownTraffic", "TownTrafficConfig",
           "idm_acceleration", "make_traffic", "traffic_capacity"]
