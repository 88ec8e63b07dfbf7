"""The exception hierarchy. Every message quotes the input that caused it, and at most about
200 characters of it: VerifsaError shortens, in the middle, every quoted string (a Python repr,
'...' or "...") over QUOTE_MAX characters, and, for input quoted raw, every line over LINE_MAX,
so a 50 MB answer quoted in an error gives an error of a few hundred characters (docs/tasks.md).
"""

from __future__ import annotations

import re
from pathlib import Path

QUOTE_MAX = 200     # a quoted string keeps its first 150 and last 40 characters beyond this
LINE_MAX = 1000     # a line (input quoted raw, e.g. `42 | <the line>`) keeps 600 + 200 beyond this
MAX_LINES = 60      # a message keeps its last MAX_LINES lines
# a quote opens after a non-word character (not the apostrophe of "model's") and runs to the
# first unescaped quote of its kind: what repr() writes
_QUOTED = re.compile(r"""(?<![\w'"\\])(?:'[^'\\]*(?:\\.[^'\\]*)*'|"[^"\\]*(?:\\.[^"\\]*)*")""")


def _cut(text: str, head: int, tail: int) -> str:
    return f"{text[:head]}…[{len(text) - head - tail} characters left out]…{text[len(text) - tail:]}"


def clip(text: str, limit: int = QUOTE_MAX) -> str:
    """text, cut in the middle when longer than limit: for input quoted raw (a file's line)."""
    return text if len(text) <= limit else _cut(text, limit * 3 // 4, limit // 5)


def cap(message: str) -> str:
    """message with every quoted string over QUOTE_MAX characters and every line over LINE_MAX
    cut in the middle, and at most MAX_LINES lines; each cut says how much it left out."""
    def short(m: re.Match[str]) -> str:
        q = m.group(0)
        return q if len(q) <= QUOTE_MAX else q[0] + _cut(q[1:-1], 150, 40) + q[-1]
    lines = _QUOTED.sub(short, message).split("\n")
    if len(lines) > MAX_LINES:
        lines = [f"[{len(lines) - MAX_LINES + 1} lines left out]"] + lines[-(MAX_LINES - 1):]
    return "\n".join(_cut(ln, 600, 200) if len(ln) > LINE_MAX else ln for ln in lines)


class VerifsaError(Exception):
    """Base of every error the pipeline reports to a user (exit code 2 on the command line).
    Its message is capped (`cap`): a quote of the input is at most about 200 characters."""

    def __init__(self, message: str = "", *args: object) -> None:
        super().__init__(cap(str(message)), *args)


class TaskError(VerifsaError):
    """A task package (task.yaml and the files it names) is missing or malformed."""


class FormulaError(VerifsaError):
    """A guard or LTL formula does not parse, or names an unknown proposition."""


class GlmError(VerifsaError):
    """A language-model backend failed, or a prompt is not in the replay transcript."""


class StepsError(VerifsaError):
    """The model's list of steps cannot be split into numbered steps."""


class GrammarError(VerifsaError):
    """A step does not fit the keyword grammar of the paper's Table 1."""


class PddlError(VerifsaError):
    """A PDDL answer has no usable precondition/effect, or is ambiguous."""


class MatchError(VerifsaError):
    """A condition or action phrase matches no proposition/action, or several equally well."""


class ControllerError(VerifsaError):
    """A controller (IR) is inconsistent: unknown states, props or actions, bad format."""


class ModelError(VerifsaError):
    """An environment model file is malformed."""


class CheckerError(VerifsaError):
    """The model checker failed to run, or its result could not be trusted."""


def is_file(path: Path) -> bool:
    """path names a regular file; a name the system cannot even look up (too long, say) names none."""
    try:
        return path.is_file()
    except OSError:
        return False


def read_file(path: Path, error: type[VerifsaError], hint: str = "") -> tuple[bytes, str]:
    """The bytes of a UTF-8 file a loader reads and its text (newlines as `\\n`, as Python's text
    mode gives them), or `error` saying why it cannot be read: missing, unreadable, or not UTF-8
    text (a binary file is not a traceback). One read: what is hashed is what is parsed."""
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise error(f"cannot read {path}: {e.strerror}{f' ({hint})' if hint else ''}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise error(f"{path}: not UTF-8 text (byte 0x{raw[e.start]:02x} at offset {e.start}); "
                    "is it a binary file?") from None
    return raw, text.replace("\r\n", "\n").replace("\r", "\n")


def read_text(path: Path, error: type[VerifsaError], hint: str = "") -> str:
    """read_file's text."""
    return read_file(path, error, hint)[1]
