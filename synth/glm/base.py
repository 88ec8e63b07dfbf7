"""What every language-model backend provides."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

@dataclass(frozen=True)
class Tag:
    """Where in a synthesis a prompt is asked: its kind ("steps", "pddl", or "repair": revised
    steps after a failed verification), the repair round (0: the first steps) and the re-ask
    attempt (0: the first asking; n: the n-th re-ask with a format reminder)."""

    kind: str = ""
    round: int = 0
    attempt: int = 0


@dataclass(frozen=True)
class Exchange:
    """One prompt and the model's answer: the provenance of a controller.

    backend, base_url (never a key), temperature and time say how the answer was obtained;
    kind, round and attempt where in the synthesis it was asked; http_retries how many times
    the HTTP client had to resend the request. Transcripts recorded before these fields existed
    read with their defaults."""

    prompt: str
    completion: str
    model: str = ""
    source: str = ""
    backend: str = ""
    base_url: str = ""
    temperature: float | None = None
    time: str = ""
    kind: str = ""
    round: int = 0
    attempt: int = 0
    http_retries: int = 0


class Backend(Protocol):
    name: str

    def complete(self, prompt: str, tag: Tag = Tag()) -> Exchange:
        """The model's answer to prompt; raises GlmError when there is none."""
        ...
