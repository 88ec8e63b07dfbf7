"""Example frames for docs/perception.md: one labelled sim frame per situation, drawn like the
paper's fig: arm-obs (`python -m verifsa.perception examples`). A situation is a predicate over the
sim's labels (objects in view, occluded/glare flags, truth) and the values Algorithm 1 gave."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable

import cv2

from . import dataset, task_io
from .backend import make_backend
from .draw import compose
from .evalprop import eval_scores

Pred = Callable[[dict[str, Any], dict[str, int]], bool]


def _seen(rec: dict[str, Any]) -> list[dict[str, Any]]:
    return [o for o in rec.get("objects", []) if o.get("in_view")]


def _target(rec: dict[str, Any]) -> dict[str, Any] | None:
    return next((o for o in _seen(rec) if o["id"] == rec.get("targeted")), None)


SITUATIONS: dict[str, list[tuple[str, Pred]]] = {
    "red_blocks": [
        ("certain_overhead", lambda r, v: r["camera"] == "overhead" and len(_seen(r)) >= 3 and v["block_on_table"] == 1),
        ("certain_wrist_red", lambda r, v: r["camera"] == "wrist" and r["props"]["block_red"] and v["block_red"] == 1
         and v["block_targeted"] == 1),
        ("u_arm_hides_table", lambda r, v: r["camera"] == "overhead" and not _seen(r) and v["block_on_table"] == 2),
        ("u_occluded_block", lambda r, v: r["camera"] == "overhead" and len(_seen(r)) == 1
         and _seen(r)[0]["occluded"] and v["block_on_table"] == 2),
        ("u_glare_on_target", lambda r, v: r["camera"] == "wrist" and (_target(r) or {}).get("glare", False)
         and 2 in (v["block_red"], v["block_yellow"])),
        ("u_wrist_washed_out", lambda r, v: r["camera"] == "wrist" and v["block_targeted"] == 2
         and not (_target(r) or {}).get("glare")),
    ],
    "cross_road": [
        ("certain_street", lambda r, v: all(x != 2 for x in v.values()) and r["props"]["at_pedestrian_crossing"]),
        ("u_street", lambda r, v: 2 in v.values()),
    ],
}


def _save_small(bgr: Any, path: Path) -> None:
    """PNG with a 96-colour palette (a third of the bytes; the drawings have few colours)."""
    from PIL import Image
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    Image.fromarray(rgb).quantize(colors=96, method=Image.Quantize.MEDIANCUT,
                                  dither=Image.Dither.NONE).save(path, optimize=True)


def write_examples(task_dir: Path, data: Path, out: Path, backend_name: str = "color") -> list[Path]:
    task, scene = task_io.load(task_dir)
    th = task_io.thresholds(task, backend_name)
    backend = make_backend(backend_name, scene, task.prop_names)
    recs = [r for _, r in dataset.records(data)]
    samples = dataset.load(data)
    todo = dict(SITUATIONS.get(scene.name, []))
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for rec, s in zip(recs, samples):
        if not todo:
            break
        cam = rec["camera"]
        res = backend.score(cam, s.frames[cam])
        props = list(res.scores)
        scores = [res.scores[p] for p in props]
        values = dict(zip(props, eval_scores(scores, th.t, th.f).tolist()))
        for name, pred in list(todo.items()):
            if pred(rec, values):
                truth = " ".join(f"{p}={'T' if rec['props'][p] else 'F'}" for p in props)
                tags = ", ".join(dataset._tags(rec))
                img = compose({cam: s.frames[cam]}, {cam: res}, props, scores, [values[p] for p in props],
                              f"truth {truth}" + (f" [{tags}]" if tags else ""))
                path = out / f"perception_{scene.name}_{name}.png"
                _save_small(img, path)
                written.append(path)
                del todo[name]
                break
    (out / f"perception_{scene.name}_examples.json").write_text(
        json.dumps({"data": str(data), "backend": backend_name, "t": th.t, "f": th.f,
                    "missing": sorted(todo)}, indent=1) + "\n")
    return written
