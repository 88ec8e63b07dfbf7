"""Perception benchmarks (issue 6): per backend, at 320x240 on one core, frames per second and
latency from frame received (encoded image_t bytes) to propositions ready to publish (decode,
checks, scores, Algorithm 1, props_t encoded); and, on the same validation set, the accuracy
p_t, p_f and the fraction uncertain at each backend's calibrated thresholds, side by side
(the cnn rows carry the color value as baseline).

Validation sets: build/perception/data/<scene>_val (make perception-data; seed 2, frames the
rules and the cnn never saw). Set VF_OWLVIT_DIR to a local OWL-ViT folder to add that backend.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, ROOT / "gen" / "lcmtypes" / "python"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from verifsa.perception import dataset, task_io  # noqa: E402
from verifsa.perception.backend import make_backend  # noqa: E402
from verifsa.perception.calibration import count  # noqa: E402
from verifsa.perception.errors import PerceptionError  # noqa: E402
from verifsa.perception.evaluate import score_samples  # noqa: E402
from verifsa.perception.frames import image_t_bytes  # noqa: E402
from verifsa.perception.perceiver import Perceiver  # noqa: E402

DATA = ROOT / "build" / "perception" / "data"
TARGET_FPS = {"color": 100.0, "cnn": 30.0}
N_TIMED = 300


def _timing(backend_name: str, task_dir: Path, samples: list[Any]) -> list[dict[str, Any]]:
    task, scene = task_io.load(task_dir)
    backend = make_backend(backend_name, scene, task.prop_names, _weights(backend_name))
    per = Perceiver(task.prop_names, backend, 0.7, 0.3, stale_s=1e9, max_skew_us=1 << 62)
    frames = [(c, s.frames[c]) for s in samples for c in s.frames if c in backend.cameras][:60]
    msgs = [(scene.cameras[c].channel, image_t_bytes(img, 1_000_000 + 10_000 * i, i + 1)) for i, (c, img) in enumerate(frames)]
    for ch, data in msgs[:10]:   # warm up (first DNN run allocates)
        per.on_image(ch, data, 0.0)
    per = Perceiver(task.prop_names, backend, 0.7, 0.3, stale_s=1e9, max_skew_us=1 << 62)
    lat = []
    for i in range(N_TIMED):
        ch, _ = msgs[i % len(msgs)]
        c, img = frames[i % len(frames)]
        data = image_t_bytes(img, 2_000_000 + 10_000 * i, 100 + i)
        t0 = time.perf_counter()
        got = per.on_image(ch, data, 0.0)
        if got is not None:
            per.props_t(got).encode()
        lat.append(time.perf_counter() - t0)
    a = np.asarray(lat) * 1e3
    fps = 1000.0 / float(a.mean())
    case = f"{backend_name} {task.name} 320x240 1 core"
    return [
        {"bench": "perception", "case": f"{case}: throughput", "value": round(fps, 1), "unit": "fps",
         "target": TARGET_FPS.get(backend_name, 0.0)},
        {"bench": "perception", "case": f"{case}: latency p50", "value": round(float(np.percentile(a, 50)), 3), "unit": "ms"},
        {"bench": "perception", "case": f"{case}: latency p99", "value": round(float(np.percentile(a, 99)), 3), "unit": "ms"},
    ]


def _memq(backend_name: str, task_dir: Path, samples: list[Any]) -> list[dict[str, Any]]:
    """The same path with LCM in it: image_t published on the in-process memq provider, the
    perceiver's handler scores it and publishes props_t, the bench's handler receives it."""
    import lcm
    from vf import props_t

    task, scene = task_io.load(task_dir)
    backend = make_backend(backend_name, scene, task.prop_names, _weights(backend_name))
    per = Perceiver(task.prop_names, backend, 0.7, 0.3, stale_s=1e9, max_skew_us=1 << 62)
    lc = lcm.LCM("memq://")
    got: list[float] = []

    def on_frame(ch: str, data: bytes) -> None:
        p = per.on_image(ch, data, 0.0)
        if p is not None:
            lc.publish("VF_PROPS", per.props_t(p).encode())

    lc.subscribe("VF_CAM_.*", on_frame)
    lc.subscribe("VF_PROPS", lambda ch, data: got.append(time.perf_counter()) if props_t.decode(data) else None)
    frames = [(c, s.frames[c]) for s in samples for c in s.frames if c in backend.cameras][:60]
    lat = []
    for i in range(N_TIMED + 10):
        c, img = frames[i % len(frames)]
        data = image_t_bytes(img, 3_000_000 + 10_000 * i, 1000 + i)
        n, held = len(got), per.counters.withheld
        t0 = time.perf_counter()
        lc.publish(scene.cameras[c].channel, data)
        # bounded: 1 s per frame; a frame that completes no capture (one message per capture,
        # perception/perceiver.py) is held and answered by none
        while len(got) == n and per.counters.withheld == held and time.perf_counter() - t0 < 1.0:
            lc.handle_timeout(100)
        if i >= 10 and len(got) > n:
            lat.append(got[-1] - t0)
    a = np.asarray(lat) * 1e3
    case = f"{backend_name} {task.name} 320x240 1 core, LCM memq"
    return [{"bench": "perception", "case": f"{case}: frame published -> props received p50", "value": round(float(np.percentile(a, 50)), 3), "unit": "ms"},
            {"bench": "perception", "case": f"{case}: frame published -> props received p99", "value": round(float(np.percentile(a, 99)), 3), "unit": "ms"}]


def _weights(name: str) -> Path | None:
    return Path(os.environ["VF_OWLVIT_DIR"]) if name == "owlvit" and os.environ.get("VF_OWLVIT_DIR") else None


def _accuracy(backend_name: str, task_dir: Path, samples: list[Any]) -> dict[str, float]:
    task, scene = task_io.load(task_dir)
    th = task_io.thresholds(task, backend_name)
    backend = make_backend(backend_name, scene, task.prop_names, _weights(backend_name),
                           {p.name: p.query for p in task.props})
    s, y = score_samples(backend, samples).column(None)
    c = count(s, y, th.t, th.f)
    return {"p_t": c.p_t, "p_f": c.p_f, "uncertain": c.n_uncertain / max(1, c.n_samples),
            "calibrated": 0.0 if th.calibration is None else 1.0}


def run() -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    old_aff = os.sched_getaffinity(0)
    old_threads = cv2.getNumThreads()
    try:
        os.sched_setaffinity(0, {min(old_aff)})   # one core
        cv2.setNumThreads(1)
        backends = ["color", "cnn"] + (["owlvit"] if os.environ.get("VF_OWLVIT_DIR") else [])
        for task in ("red_blocks", "cross_road"):
            val = DATA / f"{task}_val"
            if not (val / "labels.jsonl").is_file():
                print(f"bench_perception: no validation set {val} (make perception-data); skipping {task}", file=sys.stderr)
                continue
            samples = dataset.load(val)
            acc: dict[str, dict[str, float]] = {}
            for b in backends:
                try:
                    rows += _timing(b, ROOT / "tasks" / task, samples)
                    rows += _memq(b, ROOT / "tasks" / task, samples)
                    acc[b] = _accuracy(b, ROOT / "tasks" / task, samples)
                except PerceptionError as e:
                    print(f"bench_perception: {b} on {task}: {e}", file=sys.stderr)
            for b, a in acc.items():
                for k, unit in (("p_t", "ratio"), ("p_f", "ratio"), ("uncertain", "fraction")):
                    row: dict[str, Any] = {"bench": "perception", "case": f"{b} {task} val ({len(samples)} frames): {k}",
                                           "value": round(a[k], 4), "unit": unit}
                    if b != "color" and "color" in acc:
                        row["baseline"] = round(acc["color"][k], 4)
                    rows.append(row)
    finally:
        os.sched_setaffinity(0, old_aff)
        cv2.setNumThreads(old_threads)
    return rows


if __name__ == "__main__":
    for r in run():
        print(r)
