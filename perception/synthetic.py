"""Synthetic frames with known truth, drawn with OpenCV in the simulator's camera geometry.

For unit tests and documentation examples that must not depend on the MuJoCo build (fast and
deterministic), and to show ambiguity in isolation: `occlude` hides part of a block behind the
arm, `glare` washes part of it out with a specular highlight. Calibration and the cnn's
training data come from the simulator's dataset mode (dataset.py), not from here.
"""

from __future__ import annotations

import cv2
import numpy as np

from .frames import Image, Sample
from .scenes import CROSS_ROAD, RED_BLOCKS, TABLE_ROI, WRIST_ROI

W, H = 320, 240
RGB = tuple[int, int, int]
RED: RGB = (200, 30, 30)
YELLOW: RGB = (225, 200, 35)
TABLE: RGB = (150, 120, 88)


def _background(rng: np.random.Generator, color: RGB, gain: float) -> Image:
    img = np.empty((H, W, 3), np.float32)
    img[:] = color
    img += rng.normal(0.0, 4.0, img.shape)
    out: Image = np.clip(img * gain, 0, 255).astype(np.uint8)
    return out


def _shade(color: RGB, gain: float) -> RGB:
    return (int(min(255, color[0] * gain)), int(min(255, color[1] * gain)), int(min(255, color[2] * gain)))


def _block(img: Image, cx: float, cy: float, side: float, angle: float, color: RGB) -> None:
    box = cv2.boxPoints(((cx, cy), (side, side), angle)).astype(np.int32)
    cv2.fillConvexPoly(img, box, color, lineType=cv2.LINE_AA)


def _glare(img: Image, cx: float, cy: float, r: float) -> None:
    cv2.ellipse(img, (int(cx), int(cy)), (int(r), int(r * 0.8)), 30, 0, 360, (250, 250, 245), -1, cv2.LINE_AA)


def _occlude(img: Image, x: float, y0: float, y1: float, width: float) -> None:
    cv2.rectangle(img, (int(x), int(y0)), (int(x + width), int(y1)), (70, 72, 78), -1)


def overhead(rng: np.random.Generator, n_red: int, n_yellow: int, occlude: float = 0.0,
             glare: float = 0.0, gain: float = 1.0) -> Sample:
    """Table seen from above, blocks of side 13 px; bin B (blue) at the right edge. occlude/glare:
    the fraction of the first block hidden behind the arm / washed out by a highlight."""
    img = _background(rng, (78, 80, 84), gain)
    tx0, ty0, tx1, ty1 = (int(TABLE_ROI[0] * W), int(TABLE_ROI[1] * H), int(TABLE_ROI[2] * W), int(TABLE_ROI[3] * H))
    cv2.rectangle(img, (tx0, ty0), (tx1, ty1), _shade(TABLE, gain), -1)
    cv2.rectangle(img, (307, 160), (W, 215), _shade((50, 75, 150), gain), -1)   # bin B at the edge
    side = 13.0
    colors = [RED] * n_red + [YELLOW] * n_yellow
    rng.shuffle(colors)
    placed: list[tuple[float, float]] = []
    for c in colors:
        for _ in range(50):  # rejection sampling for non-overlapping blocks, bounded
            cx, cy = rng.uniform(tx0 + 10, tx1 - 10), rng.uniform(ty0 + 10, ty1 - 10)
            if all((cx - px) ** 2 + (cy - py) ** 2 > 25 ** 2 for px, py in placed):
                break
        placed.append((cx, cy))
        _block(img, cx, cy, side, float(rng.uniform(0, 90)), _shade(c, gain * rng.uniform(0.85, 1.1)))
    tags = []
    if placed and occlude > 0:
        cx, cy = placed[0]
        _occlude(img, cx + side / 2 - occlude * side, cy - 40, cy + 40, 60)
        tags.append(f"occluded {occlude:.0%}")
    if placed and glare > 0:
        cx, cy = placed[0]
        _glare(img, cx, cy, side * 0.6 * np.sqrt(glare) + 1)
        tags.append(f"glare {glare:.0%}")
    return Sample({"overhead": img}, {"block_on_table": bool(colors)}, tags)


def wrist(rng: np.random.Generator, color: str | None, offset: float = 0.0, occlude: float = 0.0,
          glare: float = 0.0, gain: float = 1.0) -> Sample:
    """Wrist camera over a targeted block of side 60 px (color None: nothing under the gripper).
    offset: how far (in block sides) the block sits from the centre."""
    img = _background(rng, TABLE, gain)
    truth = {"block_targeted": False, "block_red": False, "block_yellow": False}
    tags = []
    cx = W / 2 + offset * 60 * np.cos(rng.uniform(0, 2 * np.pi))
    cy = H / 2 + offset * 60 * np.sin(rng.uniform(0, 2 * np.pi))
    if color is not None:
        c = RED if color == "red" else YELLOW
        _block(img, cx, cy, 60.0, float(rng.uniform(-8, 8)), _shade(c, gain * rng.uniform(0.85, 1.1)))
        truth["block_targeted"] = offset < 0.5
        truth["block_red"] = truth["block_targeted"] and color == "red"
        truth["block_yellow"] = truth["block_targeted"] and color == "yellow"
        if occlude > 0:
            _occlude(img, cx + 30 - occlude * 60, 0, H, 200)
            tags.append(f"occluded {occlude:.0%}")
        if glare > 0:
            _glare(img, cx, cy, 34 * np.sqrt(glare))
            tags.append(f"glare {glare:.0%}")
    # gripper fingers at the image edges, as the wrist camera sees them
    cv2.rectangle(img, (0, 100), (18, 140), (60, 60, 60), -1)
    cv2.rectangle(img, (W - 18, 100), (W, 140), (60, 60, 60), -1)
    x0, y0, x1, y1 = WRIST_ROI
    assert 0 <= x0 < x1 <= 1 and 0 <= y0 < y1 <= 1
    return Sample({"wrist": img}, truth, tags)


def street(rng: np.random.Generator, where: str, green: bool, gain: float = 1.0) -> Sample:
    """Street camera: road with crosswalk, traffic light top right, pedestrian near/far/away."""
    img = _background(rng, (95, 95, 100), gain)
    for x in range(60, 260, 24):
        cv2.rectangle(img, (x, 100), (x + 12, 150), _shade((230, 230, 230), gain), -1)
    cv2.rectangle(img, (270, 10), (300, 90), (30, 30, 30), -1)
    cv2.circle(img, (285, 30), 9, (220, 30, 30) if not green else (60, 60, 60), -1)
    cv2.circle(img, (285, 65), 9, _shade((40, 220, 80), gain) if green else (60, 60, 60), -1)
    blue = _shade((30, 60, 200), gain)
    if where == "near":
        cv2.rectangle(img, (150, 170), (172, 215), blue, -1)
    elif where == "far":
        cv2.rectangle(img, (152, 60), (164, 85), blue, -1)
    truth = {"at_pedestrian_crossing": where == "near", "traffic_light_is_green": green,
             "at_other_side": where == "far"}
    return Sample({"street": img}, truth, [])


def red_blocks_set(seed: int, n: int) -> list[Sample]:
    """n wrist+overhead samples with the visual variation on (lighting, count, ambiguity)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        gain = float(rng.uniform(0.75, 1.2))
        amb = rng.random()
        occ = float(rng.uniform(0.3, 0.7)) if amb < 0.1 else 0.0
        gl = float(rng.uniform(0.3, 0.8)) if 0.1 <= amb < 0.2 else 0.0
        o = overhead(rng, int(rng.integers(0, 3)), int(rng.integers(0, 2)), occ, gl, gain)
        col = [None, "red", "yellow"][int(rng.integers(0, 3))]
        wr = wrist(rng, col, float(rng.uniform(0, 0.3)) if rng.random() < 0.9 else 1.2, occ, gl, gain)
        out.append(Sample({**o.frames, **wr.frames}, {**o.truth, **wr.truth}, o.tags + wr.tags))
    return out


def cross_road_set(seed: int, n: int) -> list[Sample]:
    rng = np.random.default_rng(seed)
    return [street(rng, ["near", "far", "away"][int(rng.integers(0, 3))], bool(rng.random() < 0.5),
                   float(rng.uniform(0.75, 1.2))) for _ in range(n)]


SCENE_SETS = {RED_BLOCKS.name: red_blocks_set, CROSS_ROAD.name: cross_road_set}
