"""Semantic classes: the one table that segmentation, sensors and scenes share.

Every geom in an mjdrive scene carries its class id in ``geom_user[:, 0]``
(MJCF ``<geom user="7"/>``), so a standalone XML file keeps its labels.
Ids are stable: append new classes, never renumber.
"""

from __future__ import annotations

import enum

import numpy as np


class SemanticClass(enum.IntEnum):
    """Class ids written into ``geom_user[:, 0]``; 0 is background (sky)."""

    NONE = 0
    ROAD = 1
    LANE_MARKING = 2
    SIDEWALK = 3
    BUILDING = 4
    VEGETATION = 5
    POLE = 6
    VEHICLE = 7
    PEDESTRIAN = 8
    EGO = 9
    TERRAIN = 10
    TRAFFIC_LIGHT = 11
    PROP = 12


# RGB colours for colourised segmentation, loosely following CARLA's palette.
CLASS_COLORS: dict[SemanticClass, tuple[int, int, int]] = {
    SemanticClass.NONE: (0, 0, 0),
    SemanticClass.ROAD: (128, 64, 128),
    SemanticClass.LANE_MARKING: (157, 234, 50),
    SemanticClass.SIDEWALK: (244, 35, 232),
    SemanticClass.BUILDING: (70, 70, 70),
    SemanticClass.VEGETATION: (107, 142, 35),
    SemanticClass.POLE: (153, 153, 153),
    SemanticClass.VEHICLE: (0, 0, 142),
    SemanticClass.PEDESTRIAN: (220, 20, 60),
    SemanticClass.EGO: (0, 220, 220),
    SemanticClass.TERRAIN: (152, 251, 152),
    SemanticClass.TRAFFIC_LIGHT: (250, 170, 30),
    SemanticClass.PROP: (190, 153, 153),
}


def color_table() -> np.ndarray:
    """RGB colour per class id, shape (num_classes, 3), dtype uint8."""
    table = np.zeros((max(SemanticClass) + 1, 3), dtype=np.uint8)
    for cls, rgb in CLASS_COLORS.items():
        table[cls] = rgb
    return table


def geom_classes(model) -> np.ndarray:
    """Class id of every geom of a compiled ``mujoco.MjModel``, shape (ngeom,), int.

    Geoms without user data (``nuser_geom == 0``) are class NONE.
    """
    if model.nuser_geom == 0:
        return np.zeros(model.ngeom, dtype=np.int64)
    return model.geom_user[:, 0].astype(np.int64)
