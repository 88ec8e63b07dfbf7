"""Transcript files: one JSON record per line, {"prompt", "completion", "model", "source"}."""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import GlmError
from ..jsonl import read_objects
from .base import Exchange


class Transcript:
    """An ordered set of exchanges keyed by prompt; the same prompt twice must agree."""

    def __init__(self, path: Path, exchanges: list[Exchange] | None = None) -> None:
        self.path = path
        self.by_prompt: dict[str, Exchange] = {}
        for ex in exchanges or []:
            self.add(ex)

    @staticmethod
    def load(path: Path) -> "Transcript":
        t = Transcript(path)
        for n, rec in read_objects(path, GlmError):
            if not isinstance(rec.get("prompt"), str) or not isinstance(rec.get("completion"), str):
                raise GlmError(f"{path}:{n}: a record needs string 'prompt' and 'completion': {json.dumps(rec)[:120]!r}")
            try:
                t.add(Exchange(rec["prompt"], rec["completion"], str(rec.get("model", "")), str(rec.get("source", ""))))
            except GlmError as e:
                raise GlmError(f"{path}:{n}: {e}") from None
        return t

    def add(self, ex: Exchange) -> None:
        old = self.by_prompt.get(ex.prompt)
        if old is not None and old.completion != ex.completion:
            raise GlmError(f"prompt {ex.prompt!r} has two different completions")
        self.by_prompt[ex.prompt] = ex

    def save(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open("w", encoding="utf-8") as f:
            for ex in self.by_prompt.values():
                f.write(json.dumps({"prompt": ex.prompt, "completion": ex.completion,
                                    "model": ex.model, "source": ex.source}, ensure_ascii=False) + "\n")
