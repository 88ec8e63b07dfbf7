"""Drawing like the paper's `fig: arm-obs`: each camera's frame with the detections boxed and
scored, and beneath them the propositions with their scores and values (T green, F red,
U amber). For reports, docs and video (one PNG per published message with `run --draw`)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Mapping, Sequence

import cv2
import numpy as np

from .backend import CameraScores
from .evalprop import Value
from .frames import Image

if TYPE_CHECKING:
    from .perceiver import Perceiver, Published

BGR = tuple[int, int, int]
VALUE_COLOR: dict[int, BGR] = {Value.T: (40, 170, 40), Value.F: (40, 40, 220), Value.U: (0, 160, 240)}
VALUE_TEXT = {Value.T: "T", Value.F: "F", Value.U: "U"}
FONT = cv2.FONT_HERSHEY_SIMPLEX


def _text(img: Image, s: str, org: tuple[int, int], color: BGR, scale: float = 0.4, outline: bool = True) -> None:
    if outline:
        cv2.putText(img, s, org, FONT, scale, (255, 255, 255), 2, cv2.LINE_AA)
    cv2.putText(img, s, org, FONT, scale, color, 1, cv2.LINE_AA)


def draw_camera(rgb: Image, result: CameraScores, values: Mapping[str, int], name: str) -> Image:
    """One camera's frame (BGR out) with its detections: box colour is the prop's value."""
    img = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    by_box: dict[tuple[int, int, int, int], list[tuple[str, float, BGR]]] = {}
    for d in sorted(result.detections, key=lambda d: d.score):
        col = VALUE_COLOR[Value(values.get(d.prop, Value.U))]
        by_box.setdefault(d.box, []).append((d.label, d.score, col))
    for (x0, y0, x1, y1), labels in by_box.items():
        cv2.rectangle(img, (x0, y0), (x1, y1), labels[-1][2], 1)
        for i, (label, score, col) in enumerate(labels):  # one line per prop on the same blob
            _text(img, f"{label} {score:.2f}", (x0, max(10 + 11 * i, y0 - 3 - 11 * (len(labels) - 1 - i))), col, 0.35)
    _text(img, name, (4, 12), (20, 20, 20), 0.4)
    return img


def draw_panel(props: Sequence[str], scores: Sequence[float], values: Sequence[int], width: int,
               header: str = "") -> Image:
    per_line = max(20, (width - 12) // 7)    # characters of FONT at scale 0.4 in the width
    words, lines, cur = header.split(), [], ""
    for wd in words:                          # wrap the header at word boundaries
        if cur and len(cur) + 1 + len(wd) > per_line:
            lines.append(cur)
            cur = wd
        else:
            cur = f"{cur} {wd}".strip()
    if cur:
        lines.append(cur)
    rows = len(props) + len(lines)
    panel = np.full((14 + 16 * rows, width, 3), 255, np.uint8)
    y = 14
    for line in lines:
        _text(panel, line, (6, y), (60, 60, 60), outline=False)
        y += 16
    for p, s, v in zip(props, scores, values):
        col = VALUE_COLOR[Value(v)]
        _text(panel, f"{p} = {VALUE_TEXT[Value(v)]}", (6, y), col, outline=False)
        _text(panel, f"score {s:.2f}", (width - 90, y), col, outline=False)
        y += 16
    return panel


def compose(frames: Mapping[str, Image], results: Mapping[str, CameraScores], props: Sequence[str],
            scores: Sequence[float], values: Sequence[int], header: str = "") -> Image:
    """All cameras side by side, the proposition panel below (BGR)."""
    vals = dict(zip(props, values))
    tiles = [draw_camera(frames[c], results[c], vals, c) for c in frames]
    h = max(t.shape[0] for t in tiles)
    tiles = [np.pad(t, ((0, h - t.shape[0]), (0, 0), (0, 0)), constant_values=255) for t in tiles]
    top = np.hstack(tiles)
    return np.vstack([top, draw_panel(props, scores, values, top.shape[1], header)])


def draw_published(p: "Published", perceiver: "Perceiver", out: Path, task: str = "") -> Path:
    frames = {c: f.rgb for c, f in p.frames.items()}
    header = f"{task} seq {p.seq} t={perceiver.t:.2f} f={perceiver.f:.2f} ({perceiver.backend.name})"
    img = compose(frames, p.results, perceiver.props, p.scores, p.values, header)
    cv2.imwrite(str(out), img)
    return out
