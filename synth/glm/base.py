"""What every language-model backend provides."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol


@dataclass(frozen=True)
class Exchange:
    """One prompt and the model's answer: the provenance of a controller."""

    prompt: str
    completion: str
    model: str = ""
    source: str = ""


class Backend(Protocol):
    name: str

    def complete(self, prompt: str) -> Exchange:
        """The model's answer to prompt; raises GlmError when there is none."""
        ...
