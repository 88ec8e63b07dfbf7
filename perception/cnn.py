"""The `cnn` backend at run time: one small ONNX network per camera, run by OpenCV's DNN module
(the robot needs no torch). Training is in train_cnn.py; the weights are in perception/weights/:
`<scene>_<camera>.onnx` and `<scene>.json` (input sizes, prop order, how they were made).

Preprocessing (shared with training, so the two cannot drift): resize the RGB frame to the
camera's input size with INTER_AREA, scale to [0, 1], NCHW float32.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import cv2
import numpy as np
import numpy.typing as npt

from .backend import Backend, CameraScores
from .errors import BackendError
from .frames import Image
from .scenes import Scene

WEIGHTS = Path(__file__).resolve().parent / "weights"
META_FORMAT = "verifsa.cnn/1"
# Network input size (width, height) per camera, multiples of 32 (train_cnn's pooling grid): the
# overhead and street cameras keep more pixels (blocks of 12 px, a distant pedestrian of 8 px).
INPUT_SIZE: dict[str, tuple[int, int]] = {"overhead": (160, 128), "wrist": (96, 64), "street": (160, 128)}


def preprocess(rgb: Image, size: tuple[int, int]) -> npt.NDArray[np.float32]:
    """H x W x 3 uint8 RGB -> 1 x 3 x h x w float32 in [0, 1]."""
    small = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(small.transpose(2, 0, 1)[None].astype(np.float32) / 255.0)


@dataclass(frozen=True)
class CameraNet:
    camera: str
    props: tuple[str, ...]       # output order
    size: tuple[int, int]        # input (width, height)
    onnx: Path


def load_meta(scene: str, weights: Path = WEIGHTS) -> tuple[dict[str, Any], list[CameraNet]]:
    path = weights / f"{scene}.json"
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise BackendError(f"cnn: cannot read {path}: {e.strerror} (train with `python -m verifsa.perception train-cnn`)") from None
    except json.JSONDecodeError as e:
        raise BackendError(f"{path}:{e.lineno}: not valid JSON: {e.msg}") from None
    if meta.get("format") != META_FORMAT:
        raise BackendError(f"{path}: format must be {META_FORMAT!r}, got {meta.get('format')!r}")
    nets = []
    for cam, c in meta["cameras"].items():
        nets.append(CameraNet(cam, tuple(c["props"]), (int(c["input"][0]), int(c["input"][1])), weights / c["onnx"]))
    return meta, nets


class CnnBackend(Backend):
    name = "cnn"

    def __init__(self, scene: Scene, props: Sequence[str], weights: Path | None = None) -> None:
        super().__init__(scene, props)
        self.meta, nets = load_meta(scene.name, weights or WEIGHTS)
        self.nets: dict[str, tuple[CameraNet, Any]] = {}
        for n in nets:
            if not n.onnx.is_file():
                raise BackendError(f"cnn: missing weights {n.onnx}")
            net = cv2.dnn.readNetFromONNX(str(n.onnx))   # CPU, OpenCV's own engine
            self.nets[n.camera] = (n, net)
        for cam in self.cameras:
            if cam not in self.nets:
                raise BackendError(f"cnn: no network for camera {cam!r} in {weights or WEIGHTS}/{scene.name}.json")
            missing = set(self.props_of(cam)) - set(self.nets[cam][0].props)
            if missing:
                raise BackendError(f"cnn: the {cam!r} network does not score {sorted(missing)}")

    def raw(self, camera: str, rgb: Image) -> npt.NDArray[np.float32]:
        """The network's outputs (sigmoid scores in its own prop order)."""
        spec, net = self.nets[camera]
        net.setInput(preprocess(rgb, spec.size))
        out: npt.NDArray[np.float32] = np.asarray(net.forward(), dtype=np.float32).reshape(-1)
        return out

    def score(self, camera: str, rgb: Image) -> CameraScores:
        spec = self.nets[camera][0]
        out = self.raw(camera, rgb)
        s = {p: float(np.clip(out[spec.props.index(p)], 0.0, 1.0)) for p in self.props_of(camera)}
        return CameraScores(s)
