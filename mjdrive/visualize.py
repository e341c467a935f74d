"""Pictures of what the sensors and perception see, as RGB uint8 images.

Colourised segmentation, a depth colour map, the obstacle masks, and a tile
of these beside the chase view for ``mjdrive rollout --sensors``.
"""

from __future__ import annotations

import cv2
import numpy as np

from mjdrive.perception import Percept
from mjdrive.semantics import SemanticClass, color_table

_CLASS_COLORS = color_table()


def segmentation_image(classes: np.ndarray) -> np.ndarray:
    """Class ids (H, W) -> CARLA-like colours (H, W, 3) uint8."""
    return _CLASS_COLORS[classes]


def depth_image(distance: np.ndarray, max_range: float) -> np.ndarray:
    """Distances (H, W) m -> turbo colour map (near red, far blue) (H, W, 3) uint8; sky black."""
    scaled = np.clip(1.0 - distance / max_range, 0.0, 1.0)
    rgb = cv2.applyColorMap((255 * scaled).astype(np.uint8), cv2.COLORMAP_TURBO)[..., ::-1]
    rgb = np.ascontiguousarray(rgb)
    rgb[distance >= max_range] = 0
    return rgb


def mask_image(percept: Percept) -> np.ndarray:
    """Obstacle masks (H, W, 3) uint8: vehicles blue, pedestrians red, opposing-lane
    pixels dropped by perception dark grey, pixels that made d_obs white."""
    shape = percept.distance_map.shape
    rgb = np.zeros((*shape, 3), dtype=np.uint8)
    palette = {SemanticClass.VEHICLE: (40, 90, 255), SemanticClass.PEDESTRIAN: (230, 40, 60)}
    for cls, mask in percept.masks.items():
        rgb[mask] = palette.get(cls, (200, 200, 0))
    rgb[percept.opposing] = (70, 70, 70)
    rgb[percept.used] = (255, 255, 255)
    return rgb


def label(image: np.ndarray, text: str, row: int = 0) -> np.ndarray:
    """Write ``text`` in white with a black outline at the top-left (in place)."""
    scale = max(0.35, image.shape[0] / 720)
    origin = (int(8 * scale) + 2, int((26 + 30 * row) * scale) + 4)
    cv2.putText(image, text, origin, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(image, text, origin, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return image


def sensor_tile(chase: np.ndarray, classes: np.ndarray, percept: Percept, max_range: float,
                truth: float | None = None) -> np.ndarray:
    """The chase view (H, W, 3) with a 2 x 2 grid of sensor panels to its right.

    Panels: segmentation, depth, masks, and a panel with d_obs, each class's
    distance and, if given, the ground-truth d_obs. Returns (H, W + H', 3)
    uint8 where H' is H rounded down to even.
    """
    height = chase.shape[0]
    side = height // 2
    panels = [
        label(_fit(segmentation_image(classes), side), "segmentation"),
        label(_fit(depth_image(percept.distance_map, max_range), side), "depth"),
        label(_fit(mask_image(percept), side), "masks"),
        _summary(percept, side, truth),
    ]
    grid = np.vstack([np.hstack(panels[:2]), np.hstack(panels[2:])])
    if grid.shape[0] < height:
        grid = np.vstack([grid, np.zeros((height - grid.shape[0], grid.shape[1], 3), np.uint8)])
    return np.hstack([chase, grid])


def _fit(image: np.ndarray, side: int) -> np.ndarray:
    return cv2.resize(image, (side, side), interpolation=cv2.INTER_NEAREST)


def _summary(percept: Percept, side: int, truth: float | None) -> np.ndarray:
    panel = np.full((side, side, 3), 24, dtype=np.uint8)
    lines = [f"d_obs {percept.d_obs:5.1f} m"]
    if truth is not None:
        lines.append(f"truth {truth:5.1f} m")
    names = {SemanticClass.VEHICLE: "vehicle", SemanticClass.PEDESTRIAN: "pedestrian"}
    lines += [f"{names.get(cls, cls)} {distance:5.1f} m" for cls, distance in sorted(percept.per_class.items())]
    for row, text in enumerate(lines):
        label(panel, text, row=row)
    return panel


def image_panel(gray: np.ndarray, side: int, title: str = "network input") -> np.ndarray:
    """A grayscale image (h, w) uint8 shown as a (side, side, 3) panel, pixels kept sharp."""
    return label(_fit(np.repeat(gray[..., None], 3, axis=-1), side), title)


_MASK_COLOURS = {"road": SemanticClass.ROAD, "lane_marking": SemanticClass.LANE_MARKING,
                 "obstacle": SemanticClass.VEHICLE}


def camera_input_panel(image: np.ndarray, channels: tuple[str, ...], side: int) -> np.ndarray:
    """The newest frame of a pixel policy's input (C x stack, h, w) uint8 as a (side, side, 3) panel:
    a grayscale frame as it is; masks drawn in their classes' colours over the depth channel
    (where there is one) in gray. ``channels`` names one frame's channels, in order."""
    frame = image[-len(channels):]
    if channels == ("gray",):
        return image_panel(frame[0], side)
    named = dict(zip(channels, frame))
    base = named.get("depth", np.zeros_like(frame[0])) // 3
    rgb = np.repeat(base[..., None], 3, axis=-1)
    colours = color_table()
    for name, cls in _MASK_COLOURS.items():
        if name in named:
            rgb[named[name] > 127] = colours[cls]
    return label(_fit(rgb, side), "network input (newest frame)")


def rays_panel(ranges: np.ndarray, angles, max_range: float, bearing: float, distance: float,
               side: int, target: str = "goal", memory: tuple | None = None) -> np.ndarray:
    """A top-down sketch (side, side, 3) of what the ray policy reads: the car at the bottom
    centre facing up, its beams ``ranges`` (m) at ``angles`` (rad, + = left) out of
    ``max_range``, and an arrow at ``bearing`` (rad, + = left) towards the ``target`` (the
    label of the point ``distance`` m away: the goal, or the route ahead). ``memory``,
    (ranges (m), angles (rad), how far (m) behind the bumper they are measured from), draws
    the scan memory's ring as violet dots."""
    panel = np.full((side, side, 3), 24, dtype=np.uint8)
    origin = np.array([side / 2, side * 0.85])
    scale = 0.75 * side / max_range  # pixels per metre
    cv2.rectangle(panel, tuple((origin + (-6, -4)).astype(int)), tuple((origin + (6, 18)).astype(int)),
                  (200, 40, 40), -1)
    fine = len(ranges) > 16  # a scan: thin lines and small dots, so that neighbouring beams stay apart
    for r, a in zip(ranges, angles):
        end = origin + scale * r * np.array([-np.sin(a), -np.cos(a)])
        hit = r < max_range - 1e-3
        cv2.line(panel, tuple(origin.astype(int)), tuple(end.astype(int)),
                 (255, 200, 0) if hit else (120, 120, 120), 1 if fine else 2, cv2.LINE_AA)
        if hit:
            cv2.circle(panel, tuple(end.astype(int)), 2 if fine else 4, (255, 80, 0), -1, cv2.LINE_AA)
    if memory is not None:
        ring, sectors, behind = memory
        centre = origin + scale * np.array([0.0, behind])
        for r, a in zip(ring, sectors):
            if r < max_range - 1e-3:
                dot = centre + scale * r * np.array([-np.sin(a), -np.cos(a)])
                cv2.circle(panel, tuple(dot.astype(int)), 2, (200, 90, 255), -1, cv2.LINE_AA)
    tip = origin + 0.35 * side * np.array([-np.sin(bearing), -np.cos(bearing)])
    cv2.arrowedLine(panel, tuple(origin.astype(int)), tuple(tip.astype(int)), (60, 220, 60), 2, cv2.LINE_AA,
                    tipLength=0.15)
    label(panel, "network input: rays")
    label(panel, f"{target} {distance:5.1f} m at {np.degrees(bearing):+4.0f} deg", row=1)
    return panel
