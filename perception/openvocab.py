"""The open-vocabulary backend: OWL-ViT through `transformers`, as the paper's grounding uses an
open-vocabulary detector (the adapter for that one external tool; nothing else imports
transformers).

Weights come from a local folder the user gives (`--weights DIR`, e.g. a saved
google/owlvit-base-patch32); nothing is downloaded (local_files_only). Each prop is asked as
its task.yaml `query` ("a red block") on the frames of the camera that grounds it. A prop's
score is the detector's highest box confidence for its query (sigmoid of the logit), 0 when
it finds nothing, as the paper's VLM; its box is kept for drawing.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

from .backend import Backend, CameraScores, Detection
from .errors import BackendError
from .frames import Image
from .scenes import Scene


class OpenVocabBackend(Backend):
    name = "owlvit"

    def __init__(self, scene: Scene, props: Sequence[str], model_dir: Path,
                 queries: Mapping[str, str] | None = None) -> None:
        super().__init__(scene, props)
        self.queries = {p: (queries or {}).get(p, p.replace("_", " ")) for p in self.props}
        if not Path(model_dir).is_dir():
            raise BackendError(f"owlvit: model folder {str(model_dir)!r} does not exist")
        try:
            import torch
            from transformers import AutoModelForZeroShotObjectDetection, AutoProcessor
        except ImportError as e:
            raise BackendError(f"owlvit: needs torch and transformers ({e})") from None
        try:
            self.processor: Any = AutoProcessor.from_pretrained(  # type: ignore[no-untyped-call]
                str(model_dir), local_files_only=True)
            self.model: Any = AutoModelForZeroShotObjectDetection.from_pretrained(
                str(model_dir), local_files_only=True).eval()
        except (OSError, ValueError, KeyError) as e:
            raise BackendError(f"owlvit: cannot load a model from {str(model_dir)!r}: {e}") from None
        self._torch = torch

    def detect(self, camera: str, rgb: Image) -> tuple[Any, Any]:
        """The detector's raw output for the camera's queries: logits (boxes x queries) and
        boxes (boxes x 4: cx, cy, w, h in [0, 1])."""
        texts = [self.queries[p] for p in self.props_of(camera)]
        inputs = self.processor(text=[texts], images=rgb, return_tensors="pt", truncation=True)
        with self._torch.no_grad():
            out = self.model(**inputs)
        return out.logits[0], out.pred_boxes[0]

    def score(self, camera: str, rgb: Image) -> CameraScores:
        props = self.props_of(camera)
        texts = [self.queries[p] for p in props]
        h, w = rgb.shape[:2]
        logits, boxes = self.detect(camera, rgb)
        conf = self._torch.sigmoid(logits)
        scores: dict[str, float] = {}
        dets: list[Detection] = []
        for j, p in enumerate(props):
            k = int(conf[:, j].argmax())
            s = float(conf[k, j])
            cx, cy, bw, bh = (float(v) for v in boxes[k])
            xs = sorted(min(w - 1, max(0, int(v * w))) for v in (cx - bw / 2, cx + bw / 2))
            ys = sorted(min(h - 1, max(0, int(v * h))) for v in (cy - bh / 2, cy + bh / 2))
            box = (xs[0], ys[0], xs[1], ys[1])
            scores[p] = min(1.0, max(0.0, s))
            dets.append(Detection(p, texts[j], box, scores[p]))
        return CameraScores(scores, dets)
