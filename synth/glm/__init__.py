"""Language-model backends, one adapter module each: replay (transcripts) and openai."""

from __future__ import annotations

from .base import Backend, Exchange, Tag
from .replay import ReplayBackend
from .transcript import Recording, Transcript

__all__ = ["Backend", "Exchange", "Recording", "ReplayBackend", "Tag", "Transcript"]
