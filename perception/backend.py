"""The one interface every scoring backend implements, and the registry that builds them.

A backend scores the props one camera grounds, from one RGB frame of that camera, with
confidence scores in [0, 1] (higher: more confident the prop holds) and the detections behind
them (boxes, for drawing). Algorithm 1 and calibration sit above it and never see a backend's
internals. Backends live one module each: color.py, cnn.py, openvocab.py.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, Mapping, Sequence

from .errors import BackendError
from .frames import Image
from .scenes import Scene

BackendName = Literal["color", "cnn", "owlvit"]
BACKENDS: tuple[str, ...] = ("color", "cnn", "owlvit")


@dataclass(frozen=True)
class Detection:
    prop: str
    label: str
    box: tuple[int, int, int, int]   # x0, y0, x1, y1 [px]
    score: float


@dataclass
class CameraScores:
    """One camera frame's scores, for the props that camera grounds. A score is a float in
    [0, 1], or NaN where the backend cannot tell (Algorithm 1 makes NaN, and a prop left out,
    U). Anything else is a broken backend: BackendError (the live path makes that frame's
    props U, perception/perceiver.py)."""

    scores: dict[str, float]
    detections: list[Detection] = field(default_factory=list)

    def __post_init__(self) -> None:
        for p, s in self.scores.items():
            if not (isinstance(s, float) and (math.isnan(s) or 0.0 <= s <= 1.0)):
                raise BackendError(f"score of {p!r} is {str(s)[:200]!r}, not a float in [0, 1] or NaN")


class Backend(ABC):
    """Scores the task's props; built for one scene and the task's props (in task order)."""

    name: str = ""

    def __init__(self, scene: Scene, props: Sequence[str]) -> None:
        self.scene = scene
        self.props = list(props)
        for p in self.props:
            scene.camera_of(p)   # every prop must be grounded by some camera
        self.cameras = scene.cameras_for(self.props)

    def props_of(self, camera: str) -> list[str]:
        return self.scene.props_of(camera, self.props)

    @abstractmethod
    def score(self, camera: str, rgb: Image) -> CameraScores:
        """Scores of the props `camera` grounds, from one H x W x 3 RGB frame of it."""


def make_backend(name: str, scene: Scene, props: Sequence[str], weights: Path | None = None,
                 queries: Mapping[str, str] | None = None) -> Backend:
    """Build a backend by name. weights: cnn's ONNX folder (default perception/weights),
    owlvit's local model folder (required). queries: prop -> text (task.yaml), for owlvit."""
    if name == "color":
        from .declarative import DeclScene, DeclarativeBackend
        if isinstance(scene, DeclScene):   # a task's scene.yaml: its rules come from the file
            return DeclarativeBackend(scene, props)
        from .color import ColorBackend
        return ColorBackend(scene, props)
    if name == "cnn":
        from .cnn import CnnBackend
        return CnnBackend(scene, props, weights)
    if name == "owlvit":
        from .openvocab import OpenVocabBackend
        if weights is None:
            raise BackendError("the owlvit backend needs --weights DIR, a local OWL-ViT model folder")
        return OpenVocabBackend(scene, props, weights, queries)
    raise BackendError(f"unknown backend {name!r}; known: {', '.join(BACKENDS)}")
