"""Merging many static shapes into one triangle mesh per material.

A software rasteriser (Mesa's llvmpipe) pays about 8 microseconds per geom
drawn whatever its size, so a town of a thousand boxes costs more in draw
calls than in pixels. The scene therefore draws its static dressing (road,
markings, sidewalks, buildings, trees) as a few merged meshes and keeps the
shapes that must collide as separate primitives in a hidden geom group.
Pure numpy; no MuJoCo.
"""

from __future__ import annotations

import numpy as np

# Unit cube corners and its 12 outward-facing (counter-clockwise) triangles.
_CUBE_VERTS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
_CUBE_FACES = np.array([
    [0, 1, 3], [0, 3, 2],  # x = -1
    [4, 6, 7], [4, 7, 5],  # x = +1
    [0, 4, 5], [0, 5, 1],  # y = -1
    [2, 3, 7], [2, 7, 6],  # y = +1
    [0, 2, 6], [0, 6, 4],  # z = -1
    [1, 5, 7], [1, 7, 3],  # z = +1
])


def _yaw_matrix(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class MeshBuilder:
    """Accumulates closed triangle shapes in world coordinates (m).

    Every shape may carry a texture coordinate ``uv`` for all its vertices,
    so one mesh can show several flat colours from a small texture atlas.
    """

    def __init__(self):
        self._verts: list[np.ndarray] = []
        self._faces: list[np.ndarray] = []
        self._uv: list[np.ndarray] = []
        self._count = 0

    def __len__(self) -> int:
        return len(self._faces)

    def _add(self, verts: np.ndarray, faces: np.ndarray, rotation=None, centre=None, uv=None) -> None:
        if rotation is not None:
            verts = verts @ np.asarray(rotation, dtype=float).T
        if centre is not None:
            verts = verts + np.asarray(centre, dtype=float)
        self._verts.append(verts)
        self._faces.append(faces + self._count)
        self._uv.append(np.tile(np.asarray(uv if uv is not None else (0.0, 0.0), dtype=float), (len(verts), 1)))
        self._count += len(verts)

    def box(self, centre, half_sizes, yaw: float = 0.0, rotation=None, uv=None) -> None:
        """A box with ``half_sizes`` (3,) m about ``centre`` (3,), turned by ``yaw``
        rad about z or by a ``rotation`` matrix (3, 3)."""
        rotation = _yaw_matrix(yaw) if rotation is None else rotation
        self._add(_CUBE_VERTS * np.asarray(half_sizes, dtype=float), _CUBE_FACES, rotation, centre, uv)

    def cylinder(self, centre, radius: float, half_height: float, sides: int = 10,
                 rotation=None, uv=None) -> None:
        """A prism of ``sides`` faces approximating a cylinder along z (or along the
        third column of ``rotation``)."""
        angle = 2 * np.pi * np.arange(sides) / sides
        ring = np.c_[radius * np.cos(angle), radius * np.sin(angle)]
        verts = np.concatenate([np.c_[ring, np.full(sides, -half_height)],
                                np.c_[ring, np.full(sides, half_height)],
                                [[0, 0, -half_height], [0, 0, half_height]]])
        i = np.arange(sides)
        j = (i + 1) % sides
        bottom, top = 2 * sides, 2 * sides + 1
        faces = np.concatenate([
            np.c_[i, j, j + sides], np.c_[i, j + sides, i + sides],  # sides
            np.c_[np.full(sides, bottom), j, i],                    # bottom cap (facing down)
            np.c_[np.full(sides, top), i + sides, j + sides],       # top cap
        ])
        self._add(verts, faces, rotation, centre, uv)

    def sphere(self, centre, radius: float, rings: int = 5, sides: int = 10) -> None:
        """A UV sphere of ``rings`` latitude bands and ``sides`` longitudes."""
        polar = np.pi * np.arange(1, rings) / rings
        azimuth = 2 * np.pi * np.arange(sides) / sides
        p, a = np.meshgrid(polar, azimuth, indexing="ij")
        body = np.c_[(np.sin(p) * np.cos(a)).ravel(), (np.sin(p) * np.sin(a)).ravel(), np.cos(p).ravel()]
        verts = np.concatenate([body, [[0, 0, 1], [0, 0, -1]]]) * radius
        north, south = len(body), len(body) + 1
        faces = []
        j = (np.arange(sides) + 1) % sides
        i = np.arange(sides)
        faces.append(np.c_[np.full(sides, north), i, j])
        for ring in range(rings - 2):
            a0, a1 = ring * sides, (ring + 1) * sides
            faces.append(np.c_[a0 + i, a1 + i, a1 + j])
            faces.append(np.c_[a0 + i, a1 + j, a0 + j])
        last = (rings - 2) * sides
        faces.append(np.c_[np.full(sides, south), last + j, last + i])
        self._add(verts, np.concatenate(faces), None, centre)

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """All vertices (V, 3) float and faces (F, 3) int of the merged mesh."""
        if not self._verts:
            return np.zeros((0, 3)), np.zeros((0, 3), dtype=int)
        return np.concatenate(self._verts), np.concatenate(self._faces)

    def texcoords(self) -> np.ndarray:
        """Texture coordinate of every vertex, (V, 2)."""
        return np.concatenate(self._uv) if self._uv else np.zeros((0, 2))
