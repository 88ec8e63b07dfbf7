"""`python -m verifsa.perception <command>`: run, calibrate, train-cnn, draw, examples, synth-data.

Exit status: 0 success, 2 a user error (bad task, data, thresholds; the message quotes it).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Sequence

from verifsa.core.errors import VerifsaError

from .backend import BACKENDS
from .errors import CalibrationError

DEFAULT_URL = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"


def _common(p: argparse.ArgumentParser, data: bool = False) -> None:
    p.add_argument("--task", required=True, type=Path, help="task package folder, e.g. tasks/red_blocks")
    p.add_argument("--backend", choices=BACKENDS, default=None, help="scoring backend (default: the task's perception.backend)")
    p.add_argument("--weights", type=Path, default=None,
                   help="cnn: ONNX folder (default perception/weights); owlvit: local model folder (required)")
    if data:
        p.add_argument("--data", required=True, type=Path, help="dataset folder (labels.jsonl + PNG frames) from the sim's dataset mode")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m verifsa.perception", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)

    r = sub.add_parser("run", help="subscribe to VF_CAM_*, publish props_t on VF_PROPS")
    _common(r)
    r.add_argument("--lcm-url", default=DEFAULT_URL, help="LCM provider URL (default: %(default)s)")
    r.add_argument("--calibration", type=Path, default=None, help="calibration file (default: the task's, for this backend)")
    r.add_argument("--t", type=float, default=None,
                   help="true threshold instead of the calibrated one (what-if replays: p_t no longer applies)")
    r.add_argument("--f", type=float, default=None,
                   help="false threshold instead of the calibrated one (what-if replays: p_f no longer applies)")
    r.add_argument("--draw", type=Path, default=None, metavar="DIR", help="write annotated frames (fig: arm-obs) into DIR")
    r.add_argument("--draw-every", type=int, default=10, help="draw every N-th published message (default %(default)s)")
    r.add_argument("--stale-ms", type=float, default=1000.0,
                   help="publish nothing once a needed camera has been silent this long (default %(default)s)")
    r.add_argument("--max-skew-ms", type=float, default=500.0,
                   help="drop a frame older than the newest frame of another camera by more than this (default %(default)s)")
    r.add_argument("--max-age-ms", type=float, default=0.0,
                   help="drop a frame captured longer ago than this by the wall clock; 0 (default) off: "
                        "only for sources that stamp wall-clock capture times (a paced vf-sim, real cameras)")
    r.add_argument("--log-s", type=float, default=5.0, help="log the counters every N seconds (default %(default)s)")
    r.add_argument("--duration", type=float, default=0.0, help="stop after N seconds (0: run until SIGTERM)")
    r.add_argument("--key", type=Path, default=None, metavar="FILE",
                   help="tag every props_t with the deployment key in FILE (core/authkey.py); without: UNAUTHENTICATED")
    r.add_argument("--sender-id", type=int, default=100, metavar="N",
                   help="this publisher's id in props_t, 1..2**31-1 (default %(default)s; docs/runtime.md)")

    c = sub.add_parser("calibrate", help="score a labelled dataset, choose t and f, write calibration.json and its plot")
    _common(c, data=True)
    g = c.add_mutually_exclusive_group()
    g.add_argument("--target-accuracy", type=float, default=None, help="choose t, f so that p_t, p_f >= this")
    g.add_argument("--t", type=float, default=None, help="true threshold (with --f)")
    g.add_argument("--thresholds-from", type=Path, default=None, metavar="FILE",
                   help="the t and f of this calibration file (default with --level: the task's for the backend)")
    c.add_argument("--f", type=float, default=None, help="false threshold (with --t)")
    c.add_argument("--level", type=int, default=None, choices=range(4),
                   help="difficulty level of --data (vf-sim --level, checked against its meta.json): writes "
                        "calibration[.<backend>].L<k>.json beside the task's, at the task's thresholds by default")
    c.add_argument("--min-band", type=float, default=0.1, help="smallest t - f when choosing (default %(default)s)")
    c.add_argument("--on-lower", action="store_true", help="apply the target to the Clopper-Pearson lower bounds")
    c.add_argument("--out", type=Path, default=None, help="calibration file (default: the task's, for this backend)")
    c.add_argument("--plot", type=Path, default=None, help="PNG (default: beside --out, .png)")

    t = sub.add_parser("train-cnn", help="train the cnn backend's networks (torch), export ONNX")
    _common(t, data=True)
    t.add_argument("--epochs", type=int, default=20, help="default %(default)s")
    t.add_argument("--seed", type=int, default=7, help="default %(default)s")
    t.add_argument("--out", type=Path, default=None, help="weights folder (default perception/weights)")
    t.add_argument("--recipe", default="", help="how the data was made (stored in the weights' metadata)")

    d = sub.add_parser("draw", help="draw dataset frames with detections and values (fig: arm-obs)")
    _common(d, data=True)
    d.add_argument("--out", type=Path, required=True, help="output folder for PNGs")
    d.add_argument("--n", type=int, default=8, help="samples to draw (default %(default)s)")
    d.add_argument("--calibration", type=Path, default=None, help="calibration file for t and f")

    e = sub.add_parser("examples", help="draw one labelled sim frame per situation (certain, uncertain and why) for the docs")
    e.add_argument("--task", required=True, type=Path, help="task package folder")
    e.add_argument("--data", required=True, type=Path, help="sim dataset folder")
    e.add_argument("--out", type=Path, default=Path("docs/img"), help="output folder (default %(default)s)")

    lv = sub.add_parser("levels", help="print the per-level calibrations (calibration.L<k>.json) as a table, draw their curves")
    lv.add_argument("--task", required=True, type=Path, help="task package folder")
    lv.add_argument("--backends", default="color,cnn", help="comma-separated (default %(default)s)")
    lv.add_argument("--plot-dir", type=Path, default=None,
                    help="write calibration_levels_<task>_<backend>.png there (accuracy vs threshold, one curve per level)")
    lv.add_argument("--frames", type=Path, default=None, metavar="PNG",
                    help="also render example frames: the same rest states (seed 42) at every level, one row each")
    lv.add_argument("--sim", type=Path, default=Path("build/sim/vf-sim"), help="vf-sim for --frames (default %(default)s)")

    s = sub.add_parser("synth-data", help="write a synthetic labelled dataset (drawn frames, for tests and docs)")
    s.add_argument("--task", required=True, type=Path, help="task package folder")
    s.add_argument("--n", type=int, default=100, help="samples (default %(default)s)")
    s.add_argument("--seed", type=int, default=0, help="default %(default)s")
    s.add_argument("--out", type=Path, required=True, help="output folder")
    return ap


def _cmd_run(a: argparse.Namespace) -> int:
    from . import node, task_io
    from .backend import make_backend
    from .perceiver import Perceiver

    task, scene = task_io.load(a.task)
    name = a.backend or task.perception.backend
    th = task_io.thresholds(task, name, a.calibration)
    if a.t is not None or a.f is not None:
        try:
            new = task_io.overridden(th, a.t, a.f)
        except ValueError as e:
            print(f"perception: error: {e}", file=sys.stderr)
            return 2
        print(f"perception: warning: thresholds t={new.t} f={new.f} given on the command line; the calibration's "
              f"p_t and p_f (measured at t={th.t} f={th.f}) do not apply, and an executor refuses these props "
              f"unless started with --calib-digest", file=sys.stderr)
        th = new
    from verifsa.core.authkey import KeyFileError, key_arg
    if not 1 <= a.sender_id < 2**31:
        print(f"perception: error: --sender-id {a.sender_id} is not in 1..2147483647", file=sys.stderr)
        return 2
    try:
        key = key_arg(a.key)
    except KeyFileError as e:
        print(f"perception: error: --key: {e}", file=sys.stderr)
        return 2
    if key is None:
        print("perception: WARNING: running UNAUTHENTICATED (no --key): props are not tagged", file=sys.stderr)
    backend = make_backend(name, scene, task.prop_names, a.weights, {p.name: p.query for p in task.props})
    per = Perceiver(task.prop_names, backend, th.t, th.f, stale_s=a.stale_ms / 1000.0,
                    max_skew_us=int(a.max_skew_ms * 1000), max_age_us=int(a.max_age_ms * 1000),
                    calib_digest=th.digest)
    print(f"perception: thresholds from {th.source}; calibration digest 0x{th.digest & (2**64 - 1):016x}",
          file=sys.stderr)
    return node.run(per, a.lcm_url, a.draw, a.draw_every, a.log_s, a.duration, task.name, key, a.sender_id)


def _cmd_calibrate(a: argparse.Namespace) -> int:
    from . import dataset, task_io
    from .backend import make_backend
    from .calibration import calibrate, write_calibration
    from .evaluate import score_samples
    from .plot import plot_calibration

    task, scene = task_io.load(a.task)
    name = a.backend or task.perception.backend
    sim_meta = dataset.meta(a.data)
    if a.level is not None:
        from .levels import level_path
        if sim_meta.get("level", 0) != a.level:
            raise CalibrationError(f"--level {a.level}, but {a.data}/meta.json says level "
                                   f"{str(sim_meta.get('level', 'none (0)'))[:40]}")
        if a.target_accuracy is None and a.t is None and a.thresholds_from is None:
            a.thresholds_from = task_io.calibration_path(task, name)
    if a.thresholds_from is not None:
        from verifsa.core.calibration import load_calibration
        cal = load_calibration(a.thresholds_from)
        if cal.backend != name:
            raise CalibrationError(f"{a.thresholds_from}: thresholds of backend {cal.backend!r}, not {name!r}")
        a.t, a.f = cal.t, cal.f
    backend = make_backend(name, scene, task.prop_names, a.weights, {p.name: p.query for p in task.props})
    t0 = time.perf_counter()
    samples = dataset.load(a.data, backend.cameras)
    table = score_samples(backend, samples)
    if a.target_accuracy is None and a.t is None and a.f is None:
        a.t, a.f = task.perception.t, task.perception.f
    doc = calibrate(table, name, a.t, a.f, a.target_accuracy, a.min_band, a.on_lower)
    if a.thresholds_from is not None:
        doc["thresholds_file"] = str(a.thresholds_from)
    out = a.out or (level_path(task, name, a.level) if a.level is not None else task_io.calibration_path(task, name))
    png = a.plot or out.with_suffix(".png")
    doc["plot"] = png.name if png.parent == out.parent else str(png)
    doc["dataset"] = {"path": str(a.data), "n_frames": len(samples), "scene": scene.name,
                      "props": list(task.prop_names)}
    if sim_meta:
        doc["dataset"]["sim"] = {k: sim_meta[k] for k in ("seed", "n", "variation", "level", "poses", "cameras")
                                 if k in sim_meta}
    if a.level is not None:
        doc["level"] = a.level
    lvl = f", level {a.level}" if a.level is not None else ""
    plot_calibration(doc, png, f"{task.name}: {name} backend{lvl}, {len(samples)} frames")
    write_calibration(doc, out)
    print(f"perception: {out}: t={doc['t']} f={doc['f']} p_t={doc['p_t']:.4f} (lower {doc['p_t_lower']:.4f}) "
          f"p_f={doc['p_f']:.4f} (lower {doc['p_f_lower']:.4f}) uncertain={doc['n_uncertain']}/{doc['n_samples']} "
          f"in {time.perf_counter() - t0:.1f} s; plot {png}")
    return 0


def _cmd_levels(a: argparse.Namespace) -> int:
    from . import task_io
    from .levels import LEVELS, level_path, markdown, plot_levels, read, table

    task, scene = task_io.load(a.task)
    backends = [b for b in a.backends.split(",") if b]
    if a.frames:
        from .levels import example_frames
        print(f"perception: wrote {example_frames(a.sim, scene.name, a.frames)}")
    print(markdown(table(task, backends)))
    for b in backends if a.plot_dir else []:
        docs = {k: read(level_path(task, b, k)) for k in LEVELS if level_path(task, b, k).is_file()}
        if docs:
            png = plot_levels(docs, a.plot_dir / f"calibration_levels_{task.name}_{b}.png",
                              f"{task.name}: {b} backend, rest poses, per level")
            print(f"perception: wrote {png}")
    return 0


def _cmd_train(a: argparse.Namespace) -> int:
    from . import dataset, task_io
    from .cnn import WEIGHTS
    from .train_cnn import data_info, train

    task, scene = task_io.load(a.task)
    samples = dataset.load(a.data, scene.cameras_for(task.prop_names))
    meta = train(scene, task.prop_names, samples, a.out or WEIGHTS, a.epochs, a.seed, a.recipe or f"--data {a.data}",
                 data_info(a.data))
    for cam, m in meta["cameras"].items():
        print(f"perception: {cam}: {m['onnx']} loss {m['loss'][-1]} train accuracy {m['train_accuracy_at_0.5']} "
              f"({m['n_train']} frames, {m['seconds']} s)")
    return 0


def _cmd_draw(a: argparse.Namespace) -> int:
    import cv2

    from . import dataset, task_io
    from .backend import make_backend
    from .draw import compose
    from .evalprop import eval_scores

    task, scene = task_io.load(a.task)
    name = a.backend or task.perception.backend
    th = task_io.thresholds(task, name, a.calibration)
    backend = make_backend(name, scene, task.prop_names, a.weights, {p.name: p.query for p in task.props})
    a.out.mkdir(parents=True, exist_ok=True)
    for i, s in enumerate(dataset.load(a.data, backend.cameras, a.n)):
        res = {c: backend.score(c, s.frames[c]) for c in backend.cameras if c in s.frames}
        scores = [next(r.scores[p] for r in res.values() if p in r.scores) for p in task.prop_names]
        values = eval_scores(scores, th.t, th.f).tolist()
        truth = " ".join(f"{p}={'T' if s.truth.get(p) else 'F'}" for p in task.prop_names)
        img = compose({c: s.frames[c] for c in res}, res, task.prop_names, scores, values,
                      f"truth: {truth}" + (f"  [{', '.join(s.tags)}]" if s.tags else ""))
        cv2.imwrite(str(a.out / f"sample_{i:04d}.png"), img)
    print(f"perception: wrote {a.out}")
    return 0


def _cmd_examples(a: argparse.Namespace) -> int:
    from .examples import write_examples

    for p in write_examples(a.task, a.data, a.out):
        print(f"perception: wrote {p}")
    return 0


def _cmd_synth(a: argparse.Namespace) -> int:
    from . import dataset, task_io
    from .synthetic import SCENE_SETS

    task, scene = task_io.load(a.task)
    dataset.write(a.out, SCENE_SETS[scene.name](a.seed, a.n))
    print(f"perception: wrote {a.n} samples to {a.out}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    a = _parser().parse_args(argv)
    cmds = {"run": _cmd_run, "calibrate": _cmd_calibrate, "train-cnn": _cmd_train, "draw": _cmd_draw,
            "synth-data": _cmd_synth, "examples": _cmd_examples, "levels": _cmd_levels}
    try:
        return cmds[a.cmd](a)
    except VerifsaError as e:
        print(f"perception: error: {e}", file=sys.stderr)
        return 2
