"""JSON-lines files (one JSON object a line, blank lines allowed): the one reader behind the
language-model transcripts and perception's labelled datasets. Errors name the file and line
and quote the line."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterator

from .errors import VerifsaError, read_text


def read_objects(path: Path, error: type[VerifsaError], hint: str = "") -> Iterator[tuple[int, dict[str, Any]]]:
    """(line number, object) for each non-blank line of path; `error` is raised, quoting the
    line, for a line that is not a JSON object, and for an unreadable file (with `hint`)."""
    lines = read_text(path, error, hint).splitlines()
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError as e:
            raise error(f"{path}:{n}: not valid JSON ({e.msg}): {line[:120]!r}") from None
        except (ValueError, RecursionError) as e:  # an integer of > 4300 digits; nesting too deep
            why = "nested too deeply" if isinstance(e, RecursionError) else str(e)[:80]
            raise error(f"{path}:{n}: not valid JSON ({why}): {line[:120]!r}") from None
        if not isinstance(rec, dict):
            raise error(f"{path}:{n}: each line must be a JSON object, got {line[:120]!r}")
        yield n, rec
