"""Calibrations per difficulty level (vf-sim `--level K`, docs/sim.md; docs/perception.md).

`tasks/<t>/calibration.L<k>.json` (the task's backend) and `calibration.<backend>.L<k>.json`
(another backend) sit beside the task's calibration file and have its format. Each is made from
`vf-sim dataset --poses rest --level K` frames (the arm at rest after an action's DONE, both
cameras: where the executor decides) at the thresholds of the task's calibration for that
backend, so they say how accurate the deployed thresholds are at that level. `make
calibrate-levels` writes them; this module finds them, tabulates them and draws their curves
in one figure.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Sequence

from verifsa.core.task import Task

from .errors import CalibrationError
from .task_io import calibration_path

LEVELS = (0, 1, 2, 3)
# Seeds of the calibration datasets (vf-sim dataset --seed): SEED_BASE + level. Campaign
# episodes use seeds below SEED_BASE, so no calibration frame is ever a campaign frame.
SEED_BASE = 10000


def level_path(task: Task, backend: str, level: int) -> Path:
    """calibration.L<k>.json beside the task's calibration file of `backend`."""
    if level not in LEVELS:
        raise CalibrationError(f"level must be one of {list(LEVELS)}, got {level!r}")
    base = calibration_path(task, backend)
    return base.with_name(f"{base.stem}.L{level}{base.suffix}")


def read(path: Path) -> dict[str, Any]:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise CalibrationError(f"{path}: {str(e)[:200]}") from None
    if not isinstance(doc, dict) or doc.get("format") != "verifsa.calibration/1":
        raise CalibrationError(f"{path}: not a verifsa.calibration/1 document: {str(doc)[:200]}")
    return doc


def row(level: int, doc: dict[str, Any]) -> dict[str, Any]:
    """One line of the per-level table from a calibration document."""
    n = int(doc["n_samples"])
    wrong = int(doc["n_pred_true"] - doc["n_correct_true"] + doc["n_pred_false"] - doc["n_correct_false"])
    return {"level": level, "backend": doc["backend"], "t": doc["t"], "f": doc["f"], "n": n,
            "p_t": doc["p_t"], "p_t_lower": doc["p_t_lower"], "p_f": doc["p_f"], "p_f_lower": doc["p_f_lower"],
            "u_rate": doc["n_uncertain"] / n if n else 0.0, "wrong": wrong,
            "frames": doc.get("dataset", {}).get("n_frames")}


def table(task: Task, backends: Sequence[str]) -> list[dict[str, Any]]:
    """The rows of every level calibration present for the backends, level by level."""
    rows = []
    for b in backends:
        for k in LEVELS:
            p = level_path(task, b, k)
            if p.is_file():
                rows.append(row(k, read(p)))
    if not rows:
        raise CalibrationError(f"no calibration.L<k>.json for backends {list(backends)} in {task.root}; "
                               f"run `make calibrate-levels TASK={task.root}`")
    return rows


def markdown(rows: Sequence[dict[str, Any]]) -> str:
    out = ["| level | backend | t / f | evaluations | p_t (95 % lower) | p_f (95 % lower) | U rate | wrong certain |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['level']} | {r['backend']} | {r['t']:.2f} / {r['f']:.2f} | {r['n']} | "
                   f"{r['p_t']:.4f} ({r['p_t_lower']:.4f}) | {r['p_f']:.4f} ({r['p_f_lower']:.4f}) | "
                   f"{100 * r['u_rate']:.1f} % | {r['wrong']} |")
    return "\n".join(out)


def plot_levels(docs: dict[int, dict[str, Any]], out: Path, title: str = "") -> Path:
    """The accuracy-vs-threshold curves (the paper's fig: stats) of several levels in one PNG:
    left p_false against the false threshold, right p_true against the true threshold."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plot import _series, frame_axes

    colors = ["#1b9e77", "#7570b3", "#d95f02", "#e7298a"]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4), dpi=100)
    for k, doc in sorted(docs.items()):
        c = doc["curves"]
        for ax, key in ((axes[0], "p_false"), (axes[1], "p_true")):
            ax.plot(c["threshold"], _series(c[key]), color=colors[k % len(colors)], linewidth=1.2,
                    marker="o", markersize=2, label=f"level {k}")
    any_doc = next(iter(docs.values()))
    for ax, side, thr in ((axes[0], "false", any_doc["f"]), (axes[1], "true", any_doc["t"])):
        ax.axvline(thr, color="k", linestyle="--", linewidth=0.8)
        ax.set_title(f"Accuracy vs. {side.capitalize()} Threshold ({side[0]} = {thr:.2f})", fontsize=9)
        frame_axes(ax, side)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    tmp.replace(out)
    return out


def example_frames(sim: Path, scene: str, out: Path, seed: int = 42, nstates: int = 3,
                   size: tuple[int, int] = (160, 120)) -> Path:
    """A contact sheet of the same rest states at every level (rows: level 0..3; columns: each
    state's frames, cameras in turn), rendered by `sim dataset --poses rest`, size per frame.
    red_blocks shows states with a targeted block (where colour decisions are made). The PNG
    has a 256-colour palette (octree, no dither): sensor noise makes full-colour PNGs large."""
    import subprocess
    import tempfile

    import cv2
    import numpy as np
    from PIL import Image

    rows, states = [], None
    with tempfile.TemporaryDirectory() as tmp:
        for k in LEVELS:
            d = Path(tmp) / f"L{k}"
            cmd = [str(sim), "dataset", "--scene", scene, "--n", "60", "--seed", str(seed), "--level", str(k),
                   "--variation", "on", "--poses", "rest", "--out", str(d)]
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
            if r.returncode != 0:
                raise CalibrationError(f"{' '.join(cmd)}: rc {r.returncode}: {r.stderr.strip()[:200]}")
            labels = [json.loads(x) for x in (d / "labels.jsonl").read_text().splitlines()]
            if states is None:       # the truth is the same at every level: pick once
                keep = [x["state"] for x in labels if x["props"].get("block_targeted", True)]
                states = sorted(set(keep))[:nstates]
            tiles = []
            for x in (x for x in labels if x["state"] in states):
                frame = cv2.imread(str(d / x["file"]))
                if frame is None:
                    raise CalibrationError(f"cannot read {d / x['file']}")
                img = cv2.resize(frame, size, interpolation=cv2.INTER_AREA)
                cv2.putText(img, f"L{k} {x['camera']}", (3, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (255, 255, 255), 1,
                            cv2.LINE_AA)
                tiles.append(img)
            rows.append(np.hstack(tiles))
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet = Image.fromarray(cv2.cvtColor(np.vstack(rows), cv2.COLOR_BGR2RGB))
    tmp_png = out.with_name(out.name + ".tmp.png")
    sheet.quantize(colors=256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE).save(tmp_png, optimize=True)
    tmp_png.replace(out)
    return out
