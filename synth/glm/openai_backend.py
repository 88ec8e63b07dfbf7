"""The openai backend: any OpenAI-compatible chat endpoint (GPT-4, vLLM, llama.cpp, Ollama).

Temperature 0, a timeout and retries per request; the key comes from an environment variable
(never from a file in the repository, never into a transcript). With a Recording, every exchange
is added to a transcript, which the replay backend then reproduces exactly.

The client's HTTP retries are never silent: each answer that needed some says so in a line on
stderr (with the status codes that caused them), and carries the count (`http_retries`) into the
transcript and report.md.
"""

from __future__ import annotations

import os
import sys
from datetime import datetime, timezone
from typing import Any, Callable
from urllib.parse import urlsplit, urlunsplit

import openai

from verifsa.core.errors import GlmError
from .base import Exchange, Tag
from ..prompts import clip as _clip
from .transcript import Recording

TEMPERATURE = 0


def _public(url: str) -> str:
    """The endpoint as a transcript may hold it: without user name or password in it."""
    u = urlsplit(url)
    if u.username is None and u.password is None:
        return url
    host = (u.hostname or "") + (f":{u.port}" if u.port else "")
    return urlunsplit((u.scheme, host, u.path, u.query, u.fragment))


def _stderr(msg: str) -> None:
    print(f"verifsa: {msg}", file=sys.stderr, flush=True)


class OpenAIBackend:
    name = "openai"

    def __init__(self, base_url: str, model: str, *, api_key_env: str = "OPENAI_API_KEY",
                 timeout_s: float = 60.0, retries: int = 3, record: Recording | None = None,
                 say: Callable[[str], None] = _stderr) -> None:
        if not model:
            raise GlmError("the openai backend needs a model name (--model or glm.model in task.yaml)")
        key = os.environ.get(api_key_env, "")
        if not key and not base_url:
            raise GlmError(f"the openai backend needs an API key in ${api_key_env}, or a --base-url "
                           "of a local OpenAI-compatible server")
        self.model = model
        self.base_url = base_url
        self.say = say
        self._attempts = 0
        self._statuses: list[str] = []
        hooks: dict[str, list[Callable[[Any], None]]] = {"request": [self._on_request], "response": [self._on_response]}
        self.client = openai.OpenAI(base_url=base_url or None, api_key=key or "not-needed",
                                    timeout=timeout_s, max_retries=retries,
                                    http_client=openai.DefaultHttpxClient(timeout=timeout_s, event_hooks=hooks))
        self.endpoint = _public(str(self.client.base_url).rstrip("/"))
        self.record = record

    def _on_request(self, request: Any) -> None:
        self._attempts += 1

    def _on_response(self, response: Any) -> None:
        if response.status_code >= 400:
            self._statuses.append(f"HTTP {response.status_code}")

    def _retried(self, prompt: str) -> int:
        n = max(self._attempts - 1, 0)
        if n:
            why = ", ".join(self._statuses) or "no response (connection failed or timed out)"
            self.say(f"warning: {self.endpoint} needed {n} HTTP retr{'y' if n == 1 else 'ies'} ({why}) "
                     f"for prompt {_clip(prompt, 80)!r}")
        return n

    def complete(self, prompt: str, tag: Tag = Tag()) -> Exchange:
        self._attempts, self._statuses = 0, []
        try:
            r = self.client.chat.completions.create(
                model=self.model, temperature=TEMPERATURE,
                messages=[{"role": "user", "content": prompt}])
        except openai.OpenAIError as e:
            n = self._retried(prompt)
            where = self.base_url or "the OpenAI API"
            after = f" after {n} HTTP retr{'y' if n == 1 else 'ies'}" if n else ""
            raise GlmError(f"{where} failed{after} on prompt {_clip(prompt)!r}: {type(e).__name__}: "
                           f"{_clip(str(e))}") from None
        n = self._retried(prompt)
        if not r.choices or r.choices[0].message.content is None:
            raise GlmError(f"{self.base_url or 'the OpenAI API'} returned no text for prompt {_clip(prompt)!r}")
        ex = Exchange(prompt, r.choices[0].message.content.strip(), r.model or self.model,
                      f"OpenAI-compatible endpoint {self.base_url or '(the OpenAI API)'}, temperature {TEMPERATURE}",
                      backend=self.name, base_url=self.endpoint, temperature=TEMPERATURE,
                      time=datetime.now(timezone.utc).isoformat(timespec="seconds"),
                      kind=tag.kind, round=tag.round, attempt=tag.attempt, http_retries=n)
        if self.record is not None:
            self.record.add(ex)
        return ex
