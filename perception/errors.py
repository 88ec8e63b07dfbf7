"""Perception's errors. Every message quotes the input that caused it."""

from __future__ import annotations

from verifsa.core.calibration import CalibrationError
from verifsa.core.errors import VerifsaError

__all__ = ["PerceptionError", "FrameError", "DatasetError", "CalibrationError", "BackendError", "SceneError"]
# CalibrationError is core's, the one class for a calibration that cannot be chosen or read


class PerceptionError(VerifsaError):
    """Base of perception's errors (exit code 2 on the command line)."""


class FrameError(PerceptionError):
    """A camera frame is malformed: size, format or dimensions do not match."""


class DatasetError(PerceptionError):
    """A labelled dataset (frames + labels.jsonl) is missing, malformed or empty."""


class BackendError(PerceptionError):
    """A scoring backend cannot be built: unknown name, missing weights, bad model path."""


class SceneError(PerceptionError):
    """A task has no perception scene, or a prop has no grounding in its scene."""
