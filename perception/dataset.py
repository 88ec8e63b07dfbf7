"""Labelled frames: the simulator's dataset mode output (docs/sim.md), read into Samples.

A dataset folder holds labels.jsonl, one JSON object per sample, and the PNG frames it names.
The simulator writes one camera frame per line (`vf-sim dataset`, cameras in turn):
    {"file": "000000_overhead.png", "frame": 0, "camera": "overhead", "variation": true,
     "props": {"block_on_table": true, ...}, "value": [1, ...], "objects": [{"id": 3, "kind": "red",
     "box": [...], "in_view": true, "pixels": 96, "occluded": false, "glare": true}, ...], "cam": {...}}
`write()` (synthetic sets) writes several cameras per line:
    {"frames": {"overhead": "000000_overhead.png", "wrist": "000000_wrist.png"}, "props": {...}}
Frame paths are relative to the folder; every line's props are the truth of all props. Other keys (objects, boxes, occlusion and glare flags)
are kept in Sample.tags where they say why a frame is hard. `write()` writes the same format
(for synthetic sets and tests).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterator, Sequence

import cv2
import numpy as np

from verifsa.core.jsonl import read_objects

from .errors import DatasetError
from .frames import Image, Sample

LABELS = "labels.jsonl"


def _read_png(path: Path) -> Image:
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise DatasetError(f"cannot read image {path}")
    return np.ascontiguousarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))


def _tags(rec: dict[str, Any]) -> list[str]:
    """Why a frame may be hard: the sim's per-object occluded / glare flags (objects in view)."""
    tags = [str(t) for t in rec.get("tags", [])]
    objs = rec.get("objects")
    for o in objs if isinstance(objs, list) else []:
        if not isinstance(o, dict) or o.get("in_view") is False:
            continue
        for flag in ("occluded", "glare"):
            if o.get(flag):
                tags.append(f"{o.get('kind', 'object')} {o.get('id', '')} {flag}".replace("  ", " "))
    return tags


def _props(rec: dict[str, Any], where: str) -> dict[str, bool]:
    p = rec.get("props", rec.get("truth"))
    if not isinstance(p, dict):
        raise DatasetError(f"{where}: 'props' must map prop names to 0/1, got {p!r}")
    out = {}
    for k, v in p.items():
        if v not in (0, 1, True, False):
            raise DatasetError(f"{where}: prop {k!r} has value {v!r}, not 0 or 1")
        out[str(k)] = bool(v)
    return out


def line_of(rec: dict[str, Any]) -> str:
    return json.dumps(rec)[:160]


def meta(folder: str | Path) -> dict[str, Any]:
    """The sim's meta.json of a dataset folder (seed, level, poses, ...); {} when there is none."""
    path = Path(folder) / "meta.json"
    if not path.is_file():
        return {}
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise DatasetError(f"{path}: {str(e)[:200]}") from None
    if not isinstance(doc, dict):
        raise DatasetError(f"{path}: not a JSON object: {str(doc)[:200]}")
    return doc


def records(folder: Path) -> Iterator[tuple[int, dict[str, Any]]]:
    return read_objects(folder / LABELS, DatasetError, "make one with the sim's dataset mode")


def load(folder: str | Path, cameras: Sequence[str] | None = None, limit: int = 0) -> list[Sample]:
    """Read a dataset; cameras limits which frames are loaded (None: all)."""
    root = Path(folder)
    out: list[Sample] = []
    for n, rec in records(root):
        where = f"{root / LABELS}:{n}"
        fr = rec.get("frames")
        if fr is None and isinstance(rec.get("file"), str) and isinstance(rec.get("camera"), str):
            fr = {rec["camera"]: rec["file"]}       # the sim's format: one camera frame per line
        if not isinstance(fr, dict) or not fr:
            raise DatasetError(f"{where}: need 'frames' (camera -> PNG) or 'file' and 'camera', got {line_of(rec)}")
        if cameras is not None and not any(c in cameras for c in fr):
            continue
        frames = {str(c): _read_png(root / str(f)) for c, f in fr.items() if cameras is None or c in cameras}
        out.append(Sample(frames, _props(rec, where), _tags(rec)))
        if limit and len(out) >= limit:
            break
    if not out:
        raise DatasetError(f"{root / LABELS}: no samples")
    return out


def write(folder: str | Path, samples: Sequence[Sample]) -> Path:
    """Write samples as a dataset folder (PNG frames + labels.jsonl)."""
    root = Path(folder)
    root.mkdir(parents=True, exist_ok=True)
    with open(root / LABELS, "w", encoding="utf-8") as fh:
        for i, s in enumerate(samples):
            names = {}
            for cam, img in s.frames.items():
                name = f"{i:06d}_{cam}.png"
                cv2.imwrite(str(root / name), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
                names[cam] = name
            fh.write(json.dumps({"frames": names, "props": {k: int(v) for k, v in s.truth.items()},
                                 "tags": s.tags}) + "\n")
    return root
