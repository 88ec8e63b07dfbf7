"""The `color` backend: OpenCV HSV segmentation, connected components, regions of interest.

Per frame: one RGB->HSV conversion, one mask per colour class (cached across the camera's
props), connected components inside each prop's ROI. A prop's score is the area of its largest
blob over the area of a fully visible object (scenes.ColorRule), clipped to [0, 1]: an absent
object scores 0, a fully visible one 1, a partly occluded or glare-washed one in between.
"""

from __future__ import annotations

from typing import Any, Sequence

import cv2
import numpy as np
import numpy.typing as npt

from .backend import Backend, CameraScores, Detection
from .errors import BackendError
from .frames import Image
from .scenes import COLORS, REF_H, REF_W, ColorRule, Scene

Mask = npt.NDArray[Any]   # H x W uint8, 255 where set
SOLID_LO, SOLID_HI = 0.6, 0.9   # solidity ramp of "centered" rules: <= 0.6 halves the score, >= 0.9 full
HIDDEN_SCORE = 0.5              # the most a glare spot that could hide an object scores
GLARE_CORE_PX = 13              # smallest glare core kept [px at 320x240]


def color_mask(hsv: Image, color: str) -> Mask:
    """255 where the HSV pixel falls in the colour class, else 0."""
    ranges = COLORS[color]
    m: Mask = cv2.inRange(hsv, np.array(ranges[0].lo, np.uint8), np.array(ranges[0].hi, np.uint8))
    for r in ranges[1:]:
        m = cv2.bitwise_or(m, cv2.inRange(hsv, np.array(r.lo, np.uint8), np.array(r.hi, np.uint8)))
    return m


def px_area(contour: npt.NDArray[Any]) -> float:
    """Pixels a filled contour covers: its polygon area plus half its perimeter (the polygon runs
    through pixel centres), plus one; exact for axis-aligned rectangles."""
    return float(cv2.contourArea(contour) + 0.5 * cv2.arcLength(contour, True) + 1.0)


def roi_px(rule: ColorRule, w: int, h: int) -> tuple[int, int, int, int]:
    x0, y0, x1, y1 = rule.roi
    return int(round(x0 * w)), int(round(y0 * h)), int(round(x1 * w)), int(round(y1 * h))


def score_rule(masks: dict[str, Mask], rule: ColorRule, prop: str, w: int, h: int) -> tuple[float, list[Detection]]:
    """Score one prop from the frame's colour masks; the detections are its blobs."""
    rx0, ry0, rx1, ry1 = roi_px(rule, w, h)
    # "feet" looks for blobs anywhere and scores where they stand; the others look inside roi
    x0, y0, x1, y1 = (0, 0, w, h) if rule.kind == "feet" else (rx0, ry0, rx1, ry1)
    m = masks[rule.colors[0]][y0:y1, x0:x1]
    for name in rule.colors[1:]:
        m = cv2.bitwise_or(m, masks[name][y0:y1, x0:x1])
    scale = (w * h) / float(REF_W * REF_H)
    full, min_px = rule.full_px * scale, rule.min_px * scale
    cnts, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    best, dets = 0.0, []
    cx, cy = w / 2.0 - x0, h / 2.0 - y0     # the optical axis, in ROI coordinates
    for c in cnts:  # one outer contour per blob; at most (ROI pixels / 2) of them
        area = px_area(c)
        if area < min_px:
            continue
        bx, by, bw, bh = cv2.boundingRect(c)
        if rule.kind == "area":
            s = min(1.0, area / full)
        elif rule.kind == "feet":
            fx, fy = x0 + bx + bw / 2.0, y0 + by + bh   # in frame coordinates
            dx = max(rx0 - fx, 0.0, fx - rx1)
            dy = max(ry0 - fy, 0.0, fy - ry1)
            s = min(1.0, area / full) * max(0.0, 1.0 - float(np.hypot(dx, dy)) / (rule.margin * np.sqrt(scale)))
            if s <= 0.0:
                continue
        else:
            mo = cv2.moments(c)
            mx, my = (mo["m10"] / mo["m00"], mo["m01"] / mo["m00"]) if mo["m00"] > 0 else (bx + bw / 2, by + bh / 2)
            r = float(np.hypot(mx - cx, my - cy)) / np.sqrt(area)
            s_pos = min(1.0, max(0.0, (rule.r_hi - r) / (rule.r_hi - rule.r_lo)))
            if s_pos <= 0.0:
                continue
            filled = np.zeros((bh, bw), np.uint8)
            cv2.drawContours(filled, [c - np.array([bx, by], np.int32)], -1, 255, -1)
            pix = float(cv2.countNonZero(cv2.bitwise_and(filled, m[by:by + bh, bx:bx + bw])))
            solidity = min(1.0, pix / px_area(cv2.convexHull(c)))   # holes (glare) and bites lower it
            s = s_pos * (0.5 + 0.5 * min(1.0, max(0.0, (solidity - SOLID_LO) / (SOLID_HI - SOLID_LO))))
        s = float(s)
        dets.append(Detection(prop, rule.label or prop, (x0 + bx, y0 + by, x0 + bx + bw, y0 + by + bh), s))
        best = max(best, s)
    if best < HIDDEN_SCORE and rule.hide:
        # nothing (whole) seen, but a glare spot or the arm could hide an object: at most
        # HIDDEN_SCORE, i.e. uncertain rather than false
        if rule.kind == "feet":   # where a figure standing in roi would be seen
            x0, y0, x1, y1 = rx0, max(0, int(ry0 - rule.body_up * np.sqrt(scale))), rx1, ry1
        g = masks[rule.hide[0]][y0:y1, x0:x1]
        for name in rule.hide[1:]:
            g = cv2.bitwise_or(g, masks[name][y0:y1, x0:x1])
        if rule.kind in ("area", "feet"):
            hidden = float(cv2.countNonZero(g)) / full
        else:
            r = max(2, int(0.04 * h))
            disk = g[max(0, int(cy) - r):int(cy) + r, max(0, int(cx) - r):int(cx) + r]
            hidden = 2.0 * cv2.countNonZero(disk) / max(1, disk.size)
        best = max(best, HIDDEN_SCORE * min(1.0, hidden))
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
        needed = {c for p in props for c in self.scene.rules[p].colors + self.scene.rules[p].hide}
        masks = {c: color_mask(hsv, c) for c in needed if c != "glare_core"}
        if "glare_core" in needed:
            # a glare spot has a round saturated core >= 13 px across; thin white things (zebra
            # stripes) do not: an opening of the glare mask keeps only the cores
            k = max(3, int(round(GLARE_CORE_PX * np.sqrt(w * h / float(REF_W * REF_H)))) | 1)
            raw = masks["glare"] if "glare" in masks else color_mask(hsv, "glare")
            masks["glare_core"] = cv2.morphologyEx(raw, cv2.MORPH_OPEN,
                                                   cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
        scores: dict[str, float] = {}
        dets: list[Detection] = []
        for p in props:
            s, d = score_rule(masks, self.scene.rules[p], p, w, h)
            scores[p] = s
            dets.extend(d)
        return CameraScores(scores, dets)
