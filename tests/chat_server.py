"""A small OpenAI-compatible chat-completions server for tests, on 127.0.0.1.

It answers POST /v1/chat/completions from a prompt -> completion table (e.g. a task's
transcript), the way vLLM, llama.cpp or Ollama answer: the real HTTP protocol the openai
client speaks. It records every request body, can fail the first N requests with HTTP 500
(to exercise retries) and answers 404 for a model it does not serve.

A script makes it a model that reacts: `respond(prompt)` is asked first and may return the
answer (e.g. revised steps for a repair prompt, a fixed answer for a re-ask); `None` falls back
to the table. With `die_after=N` it answers N requests and then, like a crashed server, closes
every later connection without a response.
"""

from __future__ import annotations

import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any, Callable


class ChatServer:
    def __init__(self, answers: dict[str, str], model: str = "tiny-test-model", fail_first: int = 0,
                 respond: Callable[[str], str | None] | None = None, die_after: int | None = None) -> None:
        self.answers = answers
        self.model = model
        self.fail_first = fail_first
        self.respond = respond
        self.die_after = die_after
        self.answered = 0
        self.requests: list[dict[str, Any]] = []
        self.lock = threading.Lock()
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args: Any) -> None:  # keep test output quiet
                pass

            def _send(self, code: int, body: dict[str, Any]) -> None:
                data = json.dumps(body).encode()
                self.send_response(code)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def do_POST(self) -> None:  # noqa: N802 (http.server's name)
                n = int(self.headers.get("Content-Length", "0"))
                body = json.loads(self.rfile.read(n) or b"{}")
                with outer.lock:
                    outer.requests.append(body)
                    dead = outer.die_after is not None and outer.answered >= outer.die_after
                    if not dead:
                        outer.answered += 1
                if dead:  # a crashed server: the connection closes without any response
                    self.close_connection = True
                    return
                if self.path.rstrip("/") != "/v1/chat/completions":
                    return self._send(404, {"error": {"message": f"no route {self.path}"}})
                if outer.fail_first > 0:
                    outer.fail_first -= 1
                    return self._send(500, {"error": {"message": "temporarily overloaded"}})
                if body.get("model") != outer.model:
                    return self._send(404, {"error": {"message": f"model {body.get('model')!r} not found"}})
                prompt = body["messages"][-1]["content"]
                scripted = outer.respond(prompt) if outer.respond is not None else None
                text = scripted if scripted is not None else outer.answers.get(prompt, "I do not know.")
                self._send(200, {
                    "id": f"chatcmpl-{len(outer.requests)}", "object": "chat.completion",
                    "created": int(time.time()), "model": outer.model,
                    "choices": [{"index": 0, "finish_reason": "stop",
                                 "message": {"role": "assistant", "content": text}}],
                    "usage": {"prompt_tokens": len(prompt.split()), "completion_tokens": len(text.split()),
                              "total_tokens": len(prompt.split()) + len(text.split())},
                })

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)

    @property
    def prompts(self) -> list[str]:
        """The prompt of every request, in order."""
        return [str(r["messages"][-1]["content"]) for r in self.requests if r.get("messages")]

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.httpd.server_address[1]}/v1"

    def __enter__(self) -> "ChatServer":
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
