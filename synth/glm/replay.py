"""The replay backend (the default): answers come from a transcript file, exactly."""

from __future__ import annotations

import difflib
from pathlib import Path

from verifsa.core.errors import GlmError
from .base import Exchange, Tag
from .transcript import Transcript


class ReplayBackend:
    name = "replay"

    def __init__(self, path: Path) -> None:
        self.transcript = Transcript.load(path)

    @property
    def rounds(self) -> int:
        """How many repair rounds the transcript records; a replay repairs exactly that many."""
        return self.transcript.rounds

    def has(self, prompt: str) -> bool:
        return prompt in self.transcript.by_prompt

    def complete(self, prompt: str, tag: Tag = Tag()) -> Exchange:
        ex = self.transcript.by_prompt.get(prompt)
        if ex is not None:
            return ex
        close = difflib.get_close_matches(prompt, list(self.transcript.by_prompt), n=1, cutoff=0.6)
        hint = f"; the closest recorded prompt is {close[0][:200]!r}" if close else ""
        raise GlmError(f"prompt {prompt[:200]!r} is not in the transcript {self.transcript.path}{hint}. "
                       "Record it with a live model: verifsa gen TASK --backend openai --record FILE")
