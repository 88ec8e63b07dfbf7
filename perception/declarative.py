"""Perception of a declarative scene (issue 26): the `color` backend's rules derived from the
task's scene.yaml (core/scene.py) instead of written per scene, so a task package that carries
its world needs no perception code either.

Every prop is scored from pixels of one camera frame, never from the simulator's truth (the
backend sees only the frame: Backend.score(camera, rgb)). A prop's predicate is scored term by
term, with the scene's own colours and the camera's geometry:

- `any CLASS in region R` (or `OBJECT in region R`): the pixels of the class's colour inside R's
  mask (R's box projected through the camera's calibration, from its surface to the top of the
  tallest object, so an object resting in R is inside), over half the projected top face of one
  object, clipped to [0, 1]; the other half is left to the attribute geoms on top of it.
- `... with ATTR >= v` (or >) where ATTR is shown as a geom (`show`): the smaller of the object's
  score and that of the geom's colour inside R (its pixels over 60 % of its projected area);
  with <= or <, the object's score with one minus the geom's (the geom must be absent).
- `... with ATTR OP v` where ATTR is a level (`level`): the level is estimated as the height of
  the geom colour's tallest blob over the geom's projected height at full (a camera that sees it
  from the side; from above, where that height is under 4 px, its pixels over its projected
  area), and scored 0.5 at v, rising 1 per 0.4 above it (for >=, >; falling for <=, <),
  clipped; `OBJECT.ATTR OP v` the same over the whole frame. (The area over the hull of the
  geom's projected bounding box read a full cylinder as 0.75 full from the side.)
- `not` 1 - s, `and` the smallest, `or` the largest.

A colour is an HSV box around the scene's RGB: hue within 20 degrees, saturation at least
60 % of the colour's (renders are lighter than the RGB; at 40 % a level-1 white balance made
the table a parcel), value at least 30 % of it. Colours too
grey to tell from the table and the regions (saturation below 0.3) are refused when the backend
is built, as are attributes shown by a tint (perception of a tint is not implemented): the
scene must be seeable, or perception says why not.
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass, field
from typing import Any, Sequence

import cv2
import numpy as np
import numpy.typing as npt

from verifsa.core import scene as ds

from .backend import Backend, CameraScores, Detection
from .errors import SceneError
from .frames import Image
from .color import color_mask
from .scenes import Camera, Scene

Mask = npt.NDArray[Any]
HUE_TOL = 10           # OpenCV hue units (2 degrees each): the lights' tint and the variation move hues
HIDDEN_SCORE = 0.3     # the most a glare spot over a region scores: uncertain with the task's thresholds
SAT_MIN = 0.3          # the least saturation of a colour perception can find
SAT_FLOOR = 0.6        # a pixel's saturation must be at least this share of its colour's
OBJ_FRACTION = 0.5     # of an object's top face that must show its colour for a score of 1
GEOM_FRACTION = 0.6    # of an attribute geom's area, the same
LEVEL_SLOPE = 0.4      # a level estimate this far above the threshold scores 1 (0.5 at it)


@dataclass(frozen=True)
class DeclScene(Scene):
    """A perception Scene whose rules are a declarative scene's (rules stays empty)."""

    decl: ds.Scene | None = field(default=None, compare=False)


def perception_scene(decl: ds.Scene) -> DeclScene:
    cams = {c.name: Camera(c.channel) for c in decl.cameras.values()}
    return DeclScene(name=decl.task, cameras=cams, grounding={p.name: p.camera for p in decl.props}, decl=decl)


def hsv_box(rgb: Sequence[float], what: str) -> tuple[tuple[int, int, int], tuple[int, int, int]]:
    """The OpenCV HSV box of a scene colour; SceneError for a colour too grey to find."""
    h, s, v = colorsys.rgb_to_hsv(*rgb)
    if s < SAT_MIN or v < 0.15:
        raise SceneError(f"{what}: colour {list(rgb)} is too grey or dark for perception to find "
                         f"(saturation {s:.2f} < {SAT_MIN} or value {v:.2f} < 0.15); give it a stronger colour")
    hue = int(round(h * 180)) % 180
    return (hue, int(s * 255 * SAT_FLOOR), int(v * 255 * 0.3)), (hue, 255, 255)


def hue_mask(hsv: Image, box: tuple[tuple[int, int, int], tuple[int, int, int]]) -> Mask:
    (hue, smin, vmin), _ = box
    lo, hi = hue - HUE_TOL, hue + HUE_TOL
    ranges = [(max(lo, 0), min(hi, 179))]
    if lo < 0:
        ranges.append((180 + lo, 179))
    if hi > 179:
        ranges.append((0, hi - 180))
    m: Mask = np.zeros(hsv.shape[:2], np.uint8)
    for a, b in ranges:
        m = cv2.bitwise_or(m, cv2.inRange(hsv, np.array((a, smin, vmin), np.uint8), np.array((b, 255, 255), np.uint8)))
    return m


def _poly_area(pts: list[tuple[float, float]]) -> float:
    if len(pts) < 3:
        return 0.0
    hull = cv2.convexHull(np.array(pts, np.float32))
    return float(cv2.contourArea(hull))


class DeclarativeBackend(Backend):
    """The color backend of a declarative scene (see the module's docstring)."""

    name = "color"

    def __init__(self, scene: Scene, props: Sequence[str]) -> None:
        super().__init__(scene, props)
        if not isinstance(scene, DeclScene) or scene.decl is None:
            raise SceneError(f"scene {scene.name!r} is not a declarative scene")
        self.decl: ds.Scene = scene.decl
        self.colours: dict[str, tuple[tuple[int, int, int], tuple[int, int, int]]] = {}
        self._masks: dict[tuple[str, int, int], Mask] = {}
        self._areas: dict[tuple[str, str, str, int, int], float] = {}
        for p in self.props:
            self._check(self.decl.prop(p).pred, p)

    # --- checks at start: every term must be seeable ------------------------------------------

    def _check(self, p: ds.Pred, prop: str) -> None:
        if isinstance(p, ds.Not):
            self._check(p.arg, prop)
        elif isinstance(p, (ds.And, ds.Or)):
            for a in p.args:
                self._check(a, prop)
        elif isinstance(p, ds.Name):
            raise SceneError(f"prop {prop!r}: {p.name!r} is not a scene predicate")
        elif isinstance(p, (ds.In, ds.Attr)):
            cls = self._class(p)
            self.colours.setdefault(cls.name, hsv_box(cls.colour, f"prop {prop!r}: class {cls.name!r}"))
            cmp = p.cond if isinstance(p, ds.In) else p.cmp
            if cmp is not None:
                at = cls.attributes[cls.attr_index(cmp.attr)]
                if at.visual is None or at.visual.kind == "tint":
                    raise SceneError(f"prop {prop!r}: attribute {cls.name}.{at.name} has no geom a camera sees "
                                     f"(show or level; a tint is not perceived)")
                if cmp.op in ("==", "!="):
                    raise SceneError(f"prop {prop!r}: {cmp.attr} {cmp.op} {cmp.value}: perception scores "
                                     f">=, >, <= or < of an attribute")
                self.colours.setdefault(f"{cls.name}.{at.name}", hsv_box(at.visual.colour,
                                                                          f"prop {prop!r}: {cls.name}.{at.name}"))

    def _class(self, p: ds.In | ds.Attr) -> ds.ObjClass:
        if isinstance(p, ds.In) and p.kind == "any":
            return self.decl.classes[p.target]
        name = p.target if isinstance(p, ds.In) else p.obj
        return self.decl.classes[next(o.cls for o in self.decl.objects if o.name == name)]

    # --- geometry from the camera's calibration ------------------------------------------------

    def _tallest(self) -> float:
        return max(2 * c.half[2] for c in self.decl.classes.values())

    def region_mask(self, camera: str, region: str, w: int, h: int) -> Mask:
        key = (f"{camera}/{region}", w, h)
        if key not in self._masks:
            cam = self.decl.cameras[camera]
            reg = self.decl.regions[region]
            x0, y0, x1, y1 = reg.box
            pts = []
            for z in (reg.z, reg.z + self._tallest()):
                for x, y in ((x0, y0), (x0, y1), (x1, y0), (x1, y1)):
                    q = cam.project((x, y, z), w, h)
                    if q is not None:
                        pts.append(q)
            m: Mask = np.zeros((h, w), np.uint8)
            if len(pts) >= 3:
                hull = cv2.convexHull(np.array(pts, np.float32)).astype(np.int32)
                cv2.fillConvexPoly(m, hull, 255)
            self._masks[key] = m
        return self._masks[key]

    def _area(self, camera: str, region: str, cls: ds.ObjClass, attr: str, w: int, h: int) -> float:
        """Pixels of one object's top face (attr "") or of its attribute geom (at full level),
        resting at the centre of region (the whole table's centre for region "")."""
        key = (camera, region, f"{cls.name}.{attr}", w, h)
        if key in self._areas:
            return self._areas[key]
        cam = self.decl.cameras[camera]
        if region:
            reg = self.decl.regions[region]
            cx, cy, z0 = (reg.box[0] + reg.box[2]) / 2, (reg.box[1] + reg.box[3]) / 2, reg.z
        else:
            reg0 = next(iter(self.decl.regions.values()))
            cx, cy, z0 = (reg0.box[0] + reg0.box[2]) / 2, (reg0.box[1] + reg0.box[3]) / 2, reg0.z
        zc = z0 + cls.half[2]
        if attr:
            vis = cls.attributes[cls.attr_index(attr)].visual
            assert vis is not None
            hx, hy = (vis.size[0], vis.size[1]) if vis.shape == "box" else (vis.size[0], vis.size[0])
            hz = vis.size[2] if vis.shape == "box" else (vis.size[1] if vis.shape in ("cylinder", "capsule") else vis.size[0])
            cx, cy, zc = cx + vis.pos[0], cy + vis.pos[1], zc + vis.pos[2]
        else:
            hx, hy, hz = cls.half
        pts = []
        for sx in (-1, 1):
            for sy in (-1, 1):
                for sz in (-1, 1):
                    q = cam.project((cx + sx * hx, cy + sy * hy, zc + sz * hz), w, h)
                    if q is not None:
                        pts.append(q)
        area = max(1.0, _poly_area(pts))
        self._areas[key] = area
        return area

    # --- scoring ------------------------------------------------------------------------------

    def score(self, camera: str, rgb: Image) -> CameraScores:
        h, w = rgb.shape[:2]
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
        masks: dict[str, Mask] = {}
        scores: dict[str, float] = {}
        dets: list[Detection] = []
        for p in self.props_of(camera):
            scores[p] = float(min(1.0, max(0.0, self._score(self.decl.prop(p).pred, camera, hsv, masks, w, h, p, dets))))
        return CameraScores(scores, dets)

    def _count(self, hsv: Image, masks: dict[str, Mask], colour: str, region: Mask | None) -> tuple[float, Mask]:
        if colour not in masks:
            masks[colour] = hue_mask(hsv, self.colours[colour])
        m = masks[colour] if region is None else cv2.bitwise_and(masks[colour], region)
        return float(cv2.countNonZero(m)), m

    def _score(self, p: ds.Pred, camera: str, hsv: Image, masks: dict[str, Mask], w: int, h: int, prop: str,
               dets: list[Detection]) -> float:
        if isinstance(p, ds.Const):
            return 1.0 if p.value else 0.0
        if isinstance(p, ds.Not):
            return 1.0 - self._score(p.arg, camera, hsv, masks, w, h, prop, dets)
        if isinstance(p, ds.And):
            return min(self._score(a, camera, hsv, masks, w, h, prop, dets) for a in p.args)
        if isinstance(p, ds.Or):
            return max(self._score(a, camera, hsv, masks, w, h, prop, dets) for a in p.args)
        assert isinstance(p, (ds.In, ds.Attr))
        cls = self._class(p)
        region = p.region if isinstance(p, ds.In) else ""
        rmask = self.region_mask(camera, region, w, h) if region else None
        cmp = p.cond if isinstance(p, ds.In) else p.cmp
        n, m = self._count(hsv, masks, cls.name, rmask)
        if cmp is not None:   # a level or a geom in front of the object shows the object too
            vis = cls.attributes[cls.attr_index(cmp.attr)].visual
            if vis is not None and vis.kind == "level":
                _, mv = self._count(hsv, masks, f"{cls.name}.{cmp.attr}", rmask)
                m = cv2.bitwise_or(m, mv)
                n = float(cv2.countNonZero(m))
        obj_px = OBJ_FRACTION * self._area(camera, region, cls, "", w, h)
        s_obj = min(1.0, n / obj_px)
        self._detect(m, prop, cls.name, s_obj, dets)
        if cmp is None:
            return self._unhide(s_obj, hsv, masks, rmask, obj_px)
        at = cls.attributes[cls.attr_index(cmp.attr)]
        assert at.visual is not None
        nf, mf = self._count(hsv, masks, f"{cls.name}.{at.name}", rmask)
        full = self._area(camera, region, cls, at.name, w, h)
        up = cmp.op in (">=", ">")
        if at.visual.kind == "show":
            s_geom = min(1.0, nf / (GEOM_FRACTION * full))
            s = s_geom if up else 1.0 - s_geom
        else:  # level
            est = self._level(mf, camera, region, cls, at.name, w, h, nf / full)
            s = 0.5 + ((est - cmp.value) if up else (cmp.value - est)) / LEVEL_SLOPE
        self._detect(mf, prop, f"{cls.name}.{at.name}", s, dets)
        return self._unhide(min(s_obj, s), hsv, masks, rmask, obj_px)

    def _level(self, m: Mask, camera: str, region: str, cls: ds.ObjClass, attr: str, w: int, h: int,
               by_area: float) -> float:
        """A level's estimate: the height of its largest blob over the projected height of the
        geom at full (a camera that sees it from the side), else by_area (from above)."""
        cam = self.decl.cameras[camera]
        vis = cls.attributes[cls.attr_index(attr)].visual
        assert vis is not None
        reg = self.decl.regions[region] if region else next(iter(self.decl.regions.values()))
        cx, cy = (reg.box[0] + reg.box[2]) / 2 + vis.pos[0], (reg.box[1] + reg.box[3]) / 2 + vis.pos[1]
        zc = reg.z + cls.half[2] + vis.pos[2]
        hz = vis.size[2] if vis.shape == "box" else vis.size[1]
        lo, hi = cam.project((cx, cy, zc - hz), w, h), cam.project((cx, cy, zc + hz), w, h)
        if lo is None or hi is None or abs(lo[1] - hi[1]) < 4.0:
            return by_area
        n, _, stats, _ = cv2.connectedComponentsWithStats(m)
        if n <= 1:
            return 0.0
        tallest = max(int(stats[i, cv2.CC_STAT_HEIGHT]) for i in range(1, n))
        return float(tallest) / abs(lo[1] - hi[1])

    @staticmethod
    def _unhide(s: float, hsv: Image, masks: dict[str, Mask], rmask: Mask | None, obj_px: float) -> float:
        """A score below HIDDEN_SCORE raised towards it by glare where the object would be: a
        washed-out object is uncertain, not absent (as the color backend's `hide`)."""
        if s >= HIDDEN_SCORE:
            return s
        if "glare" not in masks:
            masks["glare"] = color_mask(hsv, "glare")
        g = masks["glare"] if rmask is None else cv2.bitwise_and(masks["glare"], rmask)
        return max(s, HIDDEN_SCORE * min(1.0, cv2.countNonZero(g) / obj_px))

    @staticmethod
    def _detect(m: Mask, prop: str, label: str, s: float, dets: list[Detection]) -> None:
        if cv2.countNonZero(m) == 0:
            return
        x, y, bw, bh = cv2.boundingRect(m)
        dets.append(Detection(prop, label, (x, y, x + bw, y + bh), float(min(1.0, max(0.0, s)))))
