"""The replay backend (the default): answers come from a transcript file, exactly."""

from __future__ import annotations

import difflib
from pathlib import Path

from ..errors import GlmError
from .base import Exchange
from .transcript import Transcript


class ReplayBackend:
    name = "replay"

    def __init__(self, path: Path) -> None:
        self.transcript = Transcript.load(path)

    def complete(self, prompt: str) -> Exchange:
        ex = self.transcript.by_prompt.get(prompt)
        if ex is not None:
            return ex
        close = difflib.get_close_matches(prompt, list(self.transcript.by_prompt), n=1, cutoff=0.6)
        hint = f"; the closest recorded prompt is {close[0]!r}" if close else ""
        raise GlmError(f"prompt {prompt!r} is not in the transcript {self.transcript.path}{hint}. "
                       "Record it with a live model: verifsa gen TASK --backend openai --record FILE")
