"""Training of the `cnn` backend (torch, offline only; the robot runs the ONNX export with
OpenCV DNN, see cnn.py).

Data recipe (docs/perception.md): frames from the simulator's dataset mode with the visual
variation on, e.g.

    build/sim/vf-sim dataset --scene red_blocks --n 1500 --seed 11 --out data/red_blocks_train --variation on
    .venv/bin/python -m verifsa.perception train-cnn --task tasks/red_blocks --data data/red_blocks_train

One network per camera: four 3x3 convolutions (8-16-32-32 channels, three of stride 2), a global
max pool (is the object anywhere) and a 4 x 4 mean-pool grid (where is it: the wrist props need
"under the optical axis") concatenated, one linear layer, a sigmoid per prop the camera grounds.
Input sizes are multiples of 32 so the grid pools export to ONNX as plain AveragePool.
Deterministic: one thread, fixed seeds, deterministic algorithms, a fixed batch order, so a
run on the same data reproduces the committed weights.
"""

from __future__ import annotations

import hashlib
import io
import json
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import numpy.typing as npt

from .cnn import INPUT_SIZE, META_FORMAT, preprocess
from .errors import DatasetError
from .scenes import Scene
from .frames import Sample

GRID = (4, 4)


def _torch() -> Any:
    import torch
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    return torch


def build_net(n_out: int) -> Any:
    torch = _torch()
    nn = torch.nn

    class TinyNet(nn.Module):  # type: ignore[misc,name-defined]
        def __init__(self) -> None:
            super().__init__()
            self.features = nn.Sequential(
                nn.Conv2d(3, 8, 3, 2, 1), nn.ReLU(),
                nn.Conv2d(8, 16, 3, 2, 1), nn.ReLU(),
                nn.Conv2d(16, 32, 3, 2, 1), nn.ReLU(),
                nn.Conv2d(32, 32, 3, 1, 1), nn.ReLU(),
            )
            self.max = nn.AdaptiveMaxPool2d(1)          # is it anywhere (translation-free)
            self.grid = nn.AdaptiveAvgPool2d(GRID)      # where is it (a coarse 4 x 4 map)
            self.head = nn.Linear(32 + 32 * GRID[0] * GRID[1], n_out)

        def forward(self, x: Any) -> Any:
            h = self.features(x)
            z = torch.cat([self.max(h).flatten(1), self.grid(h).flatten(1)], dim=1)
            return torch.sigmoid(self.head(z))

    return TinyNet()


def tensors(samples: Sequence[Sample], camera: str, props: Sequence[str]) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
    """Inputs (N x 3 x h x w) and 0/1 targets (N x k) of one camera's labelled frames."""
    xs, ys = [], []
    for s in samples:
        if camera not in s.frames or not all(p in s.truth for p in props):
            continue
        xs.append(preprocess(s.frames[camera], INPUT_SIZE[camera])[0])
        ys.append([1.0 if s.truth[p] else 0.0 for p in props])
    if not xs:
        raise DatasetError(f"no labelled frames of camera {camera!r} for props {list(props)}")
    return np.stack(xs), np.asarray(ys, dtype=np.float32)


def train_camera(x: npt.NDArray[np.float32], y: npt.NDArray[np.float32], epochs: int, seed: int,
                 lr: float = 3e-3, batch: int = 32) -> tuple[Any, list[float]]:
    """Adam on binary cross-entropy; returns the net (eval mode) and the loss per epoch."""
    torch = _torch()
    torch.manual_seed(seed)
    net = build_net(y.shape[1])
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    X, Y = torch.from_numpy(x), torch.from_numpy(y)
    gen = torch.Generator().manual_seed(seed)
    losses = []
    for _ in range(epochs):  # bounded: epochs x ceil(N / batch) steps
        net.train()
        order = torch.randperm(X.shape[0], generator=gen)
        total = 0.0
        for i in range(0, X.shape[0], batch):
            idx = order[i:i + batch]
            opt.zero_grad()
            p = net(X[idx]).clamp(1e-6, 1 - 1e-6)
            loss = torch.nn.functional.binary_cross_entropy(p, Y[idx])
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        losses.append(total / X.shape[0])
    return net.eval(), losses


def export_onnx(net: Any, size: tuple[int, int], path: Path) -> None:
    """Export for OpenCV DNN: legacy (TorchScript) exporter, opset 17, fixed 1 x 3 x h x w."""
    import warnings
    torch = _torch()
    w, h = size
    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(net, (torch.zeros(1, 3, h, w),), buf, dynamo=False, input_names=["image"],
                          output_names=["scores"], opset_version=17, do_constant_folding=True)
    path.write_bytes(buf.getvalue())


def predict_torch(net: Any, x: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
    torch = _torch()
    with torch.no_grad():
        out: npt.NDArray[np.float32] = net(torch.from_numpy(x)).numpy()
    return out


def data_info(folder: Path) -> dict[str, Any]:
    """What identifies a training set: its labels' sha256 and the sim's meta.json (if any)."""
    info: dict[str, Any] = {"path": str(folder)}
    labels = folder / "labels.jsonl"
    if labels.is_file():
        info["labels_sha256"] = hashlib.sha256(labels.read_bytes()).hexdigest()
    meta = folder / "meta.json"
    if meta.is_file():
        try:
            info["sim_meta"] = json.loads(meta.read_text(encoding="utf-8"))
        except json.JSONDecodeError:
            info["sim_meta"] = None
    return info


def train(scene: Scene, props: Sequence[str], samples: Sequence[Sample], out: Path, epochs: int = 20,
          seed: int = 7, recipe: str = "", data: dict[str, Any] | None = None) -> dict[str, Any]:
    """Train one net per camera of the task, export ONNX into out, write out/<scene>.json."""
    out.mkdir(parents=True, exist_ok=True)
    meta: dict[str, Any] = {"format": META_FORMAT, "scene": scene.name, "recipe": recipe, "epochs": epochs,
                            "seed": seed, "n_samples": len(samples), "data": data or {}, "cameras": {}}
    for cam in scene.cameras_for(props):
        cprops = scene.props_of(cam, props)
        x, y = tensors(samples, cam, cprops)
        t0 = time.perf_counter()
        net, losses = train_camera(x, y, epochs, seed)
        onnx = out / f"{scene.name}_{cam}.onnx"
        export_onnx(net, INPUT_SIZE[cam], onnx)
        acc = float(((predict_torch(net, x) >= 0.5) == (y >= 0.5)).mean())
        meta["cameras"][cam] = {"props": cprops, "input": list(INPUT_SIZE[cam]), "onnx": onnx.name,
                                "sha256": hashlib.sha256(onnx.read_bytes()).hexdigest(),
                                "n_train": int(x.shape[0]), "loss": [round(v, 5) for v in losses],
                                "train_accuracy_at_0.5": round(acc, 4),
                                "seconds": round(time.perf_counter() - t0, 1)}
    (out / f"{scene.name}.json").write_text(json.dumps(meta, indent=1) + "\n", encoding="utf-8")
    return meta
