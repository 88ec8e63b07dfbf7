"""Transcript files: one JSON record per line.

    {"prompt", "completion", "model", "source",            (since the first version)
     "backend", "base_url", "temperature", "time",          (how the answer was obtained)
     "kind", "round", "attempt", "http_retries"}            (where in the synthesis it was asked)

Only "prompt" and "completion" are required: transcripts written before the other fields existed
(the shipped tasks/*/transcript.jsonl) read with their defaults. A key is never recorded, only
the endpoint's URL.

Recording never overwrites a good transcript while it runs: `Recording` writes the exchanges
into `<name>.partial.jsonl` beside the target after every answer, and moves that file onto the
target (one atomic rename) only when the whole command succeeded; otherwise the target stays
byte-identical and the partial file stays for inspection.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

from verifsa.core.errors import GlmError
from verifsa.core.jsonl import read_objects
from .base import Exchange

_TYPES: dict[str, tuple[type, ...]] = {"model": (str,), "source": (str,), "backend": (str,), "base_url": (str,),
                                       "temperature": (int, float, type(None)), "time": (str,), "kind": (str,),
                                       "round": (int,), "attempt": (int,), "http_retries": (int,)}


def _exchange(rec: dict[str, Any]) -> Exchange:
    if not isinstance(rec.get("prompt"), str) or not isinstance(rec.get("completion"), str):
        raise GlmError(f"a record needs string 'prompt' and 'completion': {json.dumps(rec)[:120]!r}")
    kw: dict[str, Any] = {}
    for f in fields(Exchange):
        if f.name in ("prompt", "completion") or f.name not in rec:
            continue
        v = rec[f.name]
        counts = f.name in ("round", "attempt", "http_retries")
        if isinstance(v, bool) or not isinstance(v, _TYPES[f.name]) or (counts and isinstance(v, int) and v < 0):
            raise GlmError(f"field {f.name!r} has the wrong type or value: {json.dumps(v)[:120]}")
        kw[f.name] = v
    return Exchange(rec["prompt"], rec["completion"], **kw)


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
            try:
                t.add(_exchange(rec))
            except GlmError as e:
                raise GlmError(f"{path}:{n}: {e}") from None
        if not t.by_prompt:
            raise GlmError(f"{path}: the transcript is empty (no records); record one with "
                           "verifsa gen TASK --backend openai --record FILE")
        return t

    @property
    def rounds(self) -> int:
        """The number of repair rounds the transcript records."""
        return max((ex.round for ex in self.by_prompt.values()), default=0)

    def add(self, ex: Exchange) -> None:
        old = self.by_prompt.get(ex.prompt)
        if old is not None and old.completion != ex.completion:
            raise GlmError(f"prompt {ex.prompt[:200]!r} has two different completions")
        if old is None:
            self.by_prompt[ex.prompt] = ex

    def save(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open("w", encoding="utf-8") as f:
            for ex in self.by_prompt.values():
                f.write(json.dumps(asdict(ex), ensure_ascii=False) + "\n")


def partial_path(target: Path) -> Path:
    """Where a recording into target is kept until it succeeds: transcript.partial.jsonl."""
    return target.with_name(f"{target.stem if target.suffix else target.name}.partial{target.suffix or '.jsonl'}")


class Recording:
    """A transcript being recorded for `target`; see the module's rule."""

    def __init__(self, target: Path) -> None:
        self.target = target
        self.transcript = Transcript(partial_path(target))
        self.written = False           # whether this run wrote the partial file

    def add(self, ex: Exchange) -> None:
        self.transcript.add(ex)
        self.transcript.save()
        self.written = True

    def commit(self) -> str:
        """Move the finished transcript into place; a sentence saying what was done."""
        part = self.transcript.path
        if not self.written:
            return f"nothing was asked, so {self.target} is unchanged"
        os.replace(part, self.target)
        return f"recorded {len(self.transcript.by_prompt)} exchanges into {self.target}"

    def abandon(self) -> str:
        """The run failed: keep target as it is and say where the partial transcript is."""
        part = self.transcript.path
        kept = f"{self.target} is unchanged" if self.target.exists() else f"{self.target} was not written"
        if not self.written:
            return f"the run failed before any answer; {kept}"
        return (f"the run failed, so {kept}; the {len(self.transcript.by_prompt)} exchanges of this run are in "
                f"{part}")


def _indent(text: str) -> str:
    return "\n".join(f"    {ln}" if ln else "" for ln in text.splitlines()) or "    (empty)"


def _kind(ex: Exchange) -> str:
    """The record's kind; for records written before kinds were recorded, read off the prompt."""
    if ex.kind:
        return ex.kind
    return "pddl" if ex.prompt.startswith("Define an action") else "steps"


def conversation(t: Transcript) -> str:
    """The transcript as a readable conversation, rounds and re-asks marked (`verifsa transcript show`)."""
    exs = list(t.by_prompt.values())
    reasks = sum(1 for ex in exs if ex.attempt)
    retries = sum(ex.http_retries for ex in exs)
    models = sorted({ex.model for ex in exs if ex.model}) or ["(not recorded)"]
    out = [f"transcript {t.path}: {len(exs)} exchanges, {t.rounds} repair round{'s' if t.rounds != 1 else ''}, "
           f"{reasks} re-ask{'s' if reasks != 1 else ''}, {retries} HTTP retr{'y' if retries == 1 else 'ies'}; "
           f"model {', '.join(models)}"]
    current: int | None = None
    for i, ex in enumerate(exs, 1):
        if ex.round != current:
            current = ex.round
            out += ["", f"=== round {ex.round}: {'the first steps' if ex.round == 0 else 'repair'} ==="]
        what = _kind(ex) + (f", RE-ASK {ex.attempt} (the answer before was unusable)" if ex.attempt else "")
        how = [ex.model or "model not recorded"]
        if ex.backend:
            how.append(ex.backend + (f" {ex.base_url}" if ex.base_url else ""))
        if ex.temperature is not None:
            how.append(f"temperature {ex.temperature:g}")
        if ex.time:
            how.append(ex.time)
        if ex.http_retries:
            how.append(f"{ex.http_retries} HTTP retr{'y' if ex.http_retries == 1 else 'ies'}")
        if not ex.backend and ex.source:
            how.append(ex.source)
        out += ["", f"--- {i}. {what} · {' · '.join(how)}", "prompt:", _indent(ex.prompt), "answer:",
                _indent(ex.completion)]
    return "\n".join(out) + "\n"
