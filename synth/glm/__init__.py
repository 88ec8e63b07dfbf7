"""Language-model backends, one adapter module each: replay (transcripts) and openai."""

from __future__ import annotations

from .base import Backend, Exchange
from .replay import ReplayBackend
from .transcript import Transcript

__all__ = ["Backend", "Exchange", "ReplayBackend", "Transcript"]
