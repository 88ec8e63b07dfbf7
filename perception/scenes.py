"""Per-scene grounding: which camera grounds which proposition, and the colour rules of the
`color` backend (regions of interest from the camera geometry, colour classes, sizes).

This is perception's knowledge of the simulator's scenes (sim/models/, docs/sim.md). A task
names its scene in `sim.scene` (or by its own name); a prop of the task that the scene does not
ground is an error that names it.

Geometry is in normalised image coordinates (x0, y0, x1, y1 in [0, 1], origin top left), so it
holds at any resolution; pixel areas are given at the reference resolution 320x240 and scale
with the frame's area.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

from .errors import SceneError

REF_W, REF_H = 320, 240
Box = tuple[float, float, float, float]


@dataclass(frozen=True)
class HsvRange:
    """An OpenCV HSV box (H in 0..179, S and V in 0..255)."""

    lo: tuple[int, int, int]
    hi: tuple[int, int, int]


# Colour classes. Red wraps around H = 0 and needs two boxes. Saturation floors keep specular
# highlights (glare: low saturation, high value) and grey surfaces out of every class.
# Measured on vf-sim frames with the variation on: table H 11..44, S 25..82; the arm (bluish
# grey) H 106..117, S 45..56; a block under a glare spot keeps S 75..116.
COLORS: dict[str, tuple[HsvRange, ...]] = {
    "red": (HsvRange((0, 90, 60), (8, 255, 255)), HsvRange((168, 90, 60), (179, 255, 255))),
    "yellow": (HsvRange((20, 95, 80), (36, 255, 255)),),
    "arm": (HsvRange((95, 35, 40), (135, 120, 230)),),
    "glare": (HsvRange((0, 0, 245), (179, 50, 255)),),
    "glare_core": (HsvRange((0, 0, 245), (179, 50, 255)),),   # glare, opened (color.py): no stripes
    "green": (HsvRange((45, 120, 80), (85, 255, 255)),),
    "lamp_green": (HsvRange((45, 120, 150), (90, 255, 255)),),   # lit lamp: brighter than the grass
    "blue": (HsvRange((100, 90, 40), (130, 255, 255)),),
}


@dataclass(frozen=True)
class ColorRule:
    """How the color backend scores one prop from the blobs of the rule's colours inside roi
    (blobs smaller than min_px at 320x240 are noise and ignored).

    kind "area" (an object somewhere in the ROI, at a known distance): the largest blob's area
    over full_px, the area of one fully visible object at 320x240, clipped to [0, 1]. A fully
    visible object scores 1; a partly occluded or glare-washed one its visible fraction.

    kind "feet" (a figure standing in a region): for each blob, its visibility min(1, area /
    full_px) times how close its foot point (bottom centre of its box) is to roi: 1 inside,
    falling linearly to 0 at `margin` px (at 320x240) outside. Its hide region is roi extended
    up by body_up px, where a figure standing in roi would be seen.

    kind "centered" (an object under the camera's optical axis, at an unknown distance): for
    the blob nearest the image centre, r = distance of its centroid from the centre over its
    side (sqrt of its area), so the score does not depend on the distance; score 1 for
    r <= r_lo, 0 for r >= r_hi, linear between; times the blob's solidity ramp (area over its
    convex hull's: a glare spot or occluder biting into the block lowers it).

    When nothing is seen, pixels of a `hide` class (a glare spot; the arm over the table) that
    could cover an object raise the score to at most color.HIDDEN_SCORE: uncertain, not false."""

    colors: tuple[str, ...]
    roi: Box
    full_px: float
    min_px: float = 12.0
    label: str = ""
    kind: str = "area"
    r_lo: float = 0.3
    r_hi: float = 0.7
    hide: tuple[str, ...] = ("glare",)   # colour classes that could hide the object (see color.py)
    margin: float = 8.0                  # "feet": soft edge of the region [px at 320x240]
    body_up: float = 0.0                 # "feet": a figure standing in roi reaches this far up [px]

    def __post_init__(self) -> None:
        for c in self.colors + self.hide:
            if c not in COLORS:
                raise SceneError(f"unknown colour class {c!r}; known: {sorted(COLORS)}")
        x0, y0, x1, y1 = self.roi
        if not (0 <= x0 < x1 <= 1 and 0 <= y0 < y1 <= 1):
            raise SceneError(f"roi {self.roi!r} is not a box inside [0, 1]^2")
        if self.kind not in ("area", "centered", "feet") or not 0 <= self.r_lo < self.r_hi:
            raise SceneError(f"rule kind {self.kind!r} (r_lo {self.r_lo}, r_hi {self.r_hi}) is not area or centered with r_lo < r_hi")
        if self.full_px <= 0 or self.min_px < 0:
            raise SceneError(f"full_px must be > 0 and min_px >= 0, got {self.full_px}, {self.min_px}")


@dataclass(frozen=True)
class Camera:
    channel: str          # LCM channel, e.g. VF_CAM_OVERHEAD
    width: int = REF_W    # expected frame size [px]; other sizes are dropped and counted
    height: int = REF_H


@dataclass(frozen=True)
class Scene:
    name: str
    cameras: Mapping[str, Camera]          # camera name -> channel and size
    grounding: Mapping[str, str]           # prop -> camera name
    rules: Mapping[str, ColorRule] = field(default_factory=dict)  # prop -> color backend rule

    def camera_of(self, prop: str) -> str:
        if prop not in self.grounding:
            raise SceneError(f"scene {self.name!r} does not ground prop {prop!r}; it grounds {sorted(self.grounding)}")
        return self.grounding[prop]

    def props_of(self, camera: str, props: Sequence[str]) -> list[str]:
        """The task's props (in task order) that this camera grounds."""
        return [p for p in props if self.camera_of(p) == camera]

    def cameras_for(self, props: Sequence[str]) -> list[str]:
        """The cameras a task needs, in a fixed order."""
        need = {self.camera_of(p) for p in props}
        return [c for c in self.cameras if c in need]

    def camera_by_channel(self, channel: str) -> str | None:
        for name, cam in self.cameras.items():
            if cam.channel == channel:
                return name
        return None


# red_blocks (sim/models/red_blocks.xml): the overhead camera at z = 1.30 looks down (fovy 50,
# focal 257 px at 320x240) on the table top (z = 0.40, 0.70 m x 0.90 m): the table spans about
# x 30..290, y 20..220 px, a 4 cm block about 12 x 12 px (its sides add a little). Bin B lies
# outside the frame. The wrist camera (fovy 60, focal 208 px) looks along the tool axis from
# 0.09 to 0.28 m above a targeted block's top: the block is 30..90 px wide, and the sim's truth
# block_targeted means "within 2 cm (half a block) horizontally", i.e. r <= 0.5.
TABLE_ROI: Box = (0.09, 0.08, 0.91, 0.92)
WRIST_ROI: Box = (0.0, 0.0, 1.0, 1.0)
RED_BLOCKS = Scene(
    name="red_blocks",
    cameras={"overhead": Camera("VF_CAM_OVERHEAD"), "wrist": Camera("VF_CAM_WRIST")},
    grounding={"block_on_table": "overhead", "block_targeted": "wrist",
               "block_red": "wrist", "block_yellow": "wrist"},
    rules={
        "block_on_table": ColorRule(("red", "yellow"), TABLE_ROI, full_px=150.0, min_px=10.0, label="block",
                                    hide=("glare", "arm")),
        "block_targeted": ColorRule(("red", "yellow"), WRIST_ROI, full_px=900.0, min_px=300.0, label="block", kind="centered"),
        "block_red": ColorRule(("red",), WRIST_ROI, full_px=900.0, min_px=300.0, label="red", kind="centered"),
        "block_yellow": ColorRule(("yellow",), WRIST_ROI, full_px=900.0, min_px=300.0, label="yellow", kind="centered"),
    },
)

# cross_road (sim/scene_road.c): the street camera looks across the road from behind the near
# sidewalk. Measured on vf-sim frames (seed 5, variation on): a pedestrian at the near kerb of
# the crosswalk (the truth at_pedestrian_crossing: |x| < 1.5 m, -4.6 < y < -2.9) has the foot of
# its blue blob at x 95..184, y 182..201 px (5..95 %), area 600..920 px; on the far side
# (y > 2.9 m) at y 118..134, area 50..200; walking on the road in between at y 141..180. The
# traffic light's lit green lamp is about 70 px at (198, 72).
CROSS_ROAD = Scene(
    name="cross_road",
    cameras={"street": Camera("VF_CAM_STREET")},
    grounding={"at_pedestrian_crossing": "street", "traffic_light_is_green": "street", "at_other_side": "street"},
    rules={
        "at_pedestrian_crossing": ColorRule(("blue",), (0.26, 0.76, 0.61, 0.86), full_px=600.0, min_px=30.0,
                                            label="pedestrian", kind="feet", margin=6.0, hide=("glare_core",),
                                            body_up=85.0),
        "traffic_light_is_green": ColorRule(("lamp_green",), (0.55, 0.15, 0.70, 0.40), full_px=40.0, min_px=6.0,
                                            label="green light", hide=("glare",)),
        "at_other_side": ColorRule(("blue",), (0.0, 0.48, 1.0, 0.565), full_px=120.0, min_px=8.0,
                                   label="pedestrian", kind="feet", margin=4.0, hide=("glare_core",),
                                   body_up=45.0),
    },
)

SCENES: dict[str, Scene] = {s.name: s for s in (RED_BLOCKS, CROSS_ROAD)}


def scene_for(task_name: str, extra: Mapping[str, object]) -> Scene:
    """The scene of a task: its `sim.scene`, else the task's name. Unknown scenes are errors."""
    sim = extra.get("sim")
    name = sim.get("scene") if isinstance(sim, Mapping) and isinstance(sim.get("scene"), str) else task_name
    assert isinstance(name, str)
    if name not in SCENES:
        raise SceneError(f"task {task_name!r}: no perception scene {name!r}; known: {sorted(SCENES)}")
    return SCENES[name]
