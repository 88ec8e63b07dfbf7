"""The `color` backend: OpenCV HSV segmentation, connected components, regions of interest.

Per frame: one RGB->HSV conversion, one mask per colour class (cached across the camera's
props), connected components inside each prop's ROI. A prop's score is the area of its largest
blob over the area of a fully visible object (scenes.ColorRule), clipped to [0, 1]: an absent
object scores 0, a fully visible one 1, a partly occluded or glare-washed one in between.
"""

from __future__ import annotations

from typing import Sequence

import cv2
import numpy as np
import numpy.typing as npt

from .backend import Backend, CameraScores, Detection
from .errors import BackendError
from .frames import Image
from .scenes import COLORS, REF_H, REF_W, ColorRule, Scene

Mask = npt.NDArray[np.uint8]


def color_mask(hsv: Image, color: str) -> Mask:
    """255 where the HSV pixel falls in the colour class, else 0."""
    ranges = COLORS[color]
    m: Mask = cv2.inRange(hsv, np.array(ranges[0].lo, np.uint8), np.array(ranges[0].hi, np.uint8))
    for r in ranges[1:]:
        m = cv2.bitwise_or(m, cv2.inRange(hsv, np.array(r.lo, np.uint8), np.array(r.hi, np.uint8)))
    return m


def roi_px(rule: ColorRule, w: int, h: int) -> tuple[int, int, int, int]:
    x0, y0, x1, y1 = rule.roi
    return int(round(x0 * w)), int(round(y0 * h)), int(round(x1 * w)), int(round(y1 * h))


def score_rule(masks: dict[str, Mask], rule: ColorRule, prop: str, w: int, h: int) -> tuple[float, list[Detection]]:
    """Score one prop from the frame's colour masks; the detections are its blobs."""
    x0, y0, x1, y1 = roi_px(rule, w, h)
    m = masks[rule.colors[0]][y0:y1, x0:x1]
    for c in rule.colors[1:]:
        m = cv2.bitwise_or(m, masks[c][y0:y1, x0:x1])
    scale = (w * h) / float(REF_W * REF_H)
    full, min_px = rule.full_px * scale, rule.min_px * scale
    n, _, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    best, dets = 0.0, []
    for i in range(1, n):  # label 0 is the background; n <= ROI pixels
        area = float(stats[i, cv2.CC_STAT_AREA])
        if area < min_px:
            continue
        s = min(1.0, area / full)
        bx, by, bw, bh = (int(v) for v in stats[i, :4])
        dets.append(Detection(prop, rule.label or prop, (x0 + bx, y0 + by, x0 + bx + bw, y0 + by + bh), s))
        best = max(best, s)
    return best, dets


class ColorBackend(Backend):
    name = "color"

    def __init__(self, scene: Scene, props: Sequence[str]) -> None:
        super().__init__(scene, props)
        missing = [p for p in self.props if p not in scene.rules]
        if missing:
            raise BackendError(f"scene {scene.name!r} has no colour rule for {missing}")

    def score(self, camera: str, rgb: Image) -> CameraScores:
        h, w = rgb.shape[:2]
        props = self.props_of(camera)
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
        needed = {c for p in props for c in self.scene.rules[p].colors}
        masks = {c: color_mask(hsv, c) for c in needed}
        scores: dict[str, float] = {}
        dets: list[Detection] = []
        for p in props:
            s, d = score_rule(masks, self.scene.rules[p], p, w, h)
            scores[p] = s
            dets.extend(d)
        return CameraScores(scores, dets)
