"""The openai backend: any OpenAI-compatible chat endpoint (GPT-4, vLLM, llama.cpp, Ollama).

Temperature 0, a timeout and retries per request; the key comes from an environment variable
(never from a file in the repository). With a record path, every exchange is appended to a
transcript, which the replay backend then reproduces exactly.
"""

from __future__ import annotations

import os
from pathlib import Path

import openai

from ..errors import GlmError
from .base import Exchange
from .transcript import Transcript


class OpenAIBackend:
    name = "openai"

    def __init__(self, base_url: str, model: str, *, api_key_env: str = "OPENAI_API_KEY",
                 timeout_s: float = 60.0, retries: int = 3, record: Path | None = None) -> None:
        if not model:
            raise GlmError("the openai backend needs a model name (--model or glm.model in task.yaml)")
        key = os.environ.get(api_key_env, "")
        if not key and not base_url:
            raise GlmError(f"the openai backend needs an API key in ${api_key_env}, or a --base-url "
                           "of a local OpenAI-compatible server")
        self.model = model
        self.base_url = base_url
        self.client = openai.OpenAI(base_url=base_url or None, api_key=key or "not-needed",
                                    timeout=timeout_s, max_retries=retries)
        self.record = Transcript(record) if record is not None else None

    def complete(self, prompt: str) -> Exchange:
        try:
            r = self.client.chat.completions.create(
                model=self.model, temperature=0,
                messages=[{"role": "user", "content": prompt}])
        except openai.OpenAIError as e:
            where = self.base_url or "the OpenAI API"
            raise GlmError(f"{where} failed on prompt {prompt!r}: {type(e).__name__}: {e}") from None
        if not r.choices or r.choices[0].message.content is None:
            raise GlmError(f"{self.base_url or 'the OpenAI API'} returned no text for prompt {prompt!r}")
        ex = Exchange(prompt, r.choices[0].message.content.strip(), r.model or self.model,
                      f"OpenAI-compatible endpoint {self.base_url or '(the OpenAI API)'}, temperature 0")
        if self.record is not None:
            self.record.add(ex)
            self.record.save()
        return ex
