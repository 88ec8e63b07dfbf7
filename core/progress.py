"""Progress for long work: counted steps with the elapsed time and an ETA, on one line of
stderr that is rewritten in place, and cleared when the work is done. Only when stderr is a
terminal: in pipes, logs and tests nothing is written, so output stays byte-identical.

    for spec in track(task.specs, "verifying", lambda s: s.name):
        ...                                   # [2/5] verifying: place_only_red  3.1 s, ~4.6 s left

    with Progress(len(runs), "campaign") as p:    # when the loop is not a plain for
        for r in runs:
            p.step(r.name)
            ...

VERIFSA_PROGRESS=0 turns it off on a terminal too; =1 turns it on without one.
"""

from __future__ import annotations

import os
import sys
import time
from typing import Callable, Iterable, Iterator, TextIO, TypeVar

T = TypeVar("T")


def enabled(stream: TextIO) -> bool:
    env = os.environ.get("VERIFSA_PROGRESS", "")
    if env in ("0", "1"):
        return env == "1"
    try:
        return stream.isatty() and os.environ.get("TERM", "") != "dumb"
    except (AttributeError, ValueError):
        return False


def _secs(s: float) -> str:
    return f"{s:.1f} s" if s < 60 else f"{int(s // 60)} min {int(s % 60):02d} s"


class Progress:
    def __init__(self, total: int, label: str, stream: TextIO | None = None) -> None:
        self.total, self.label = total, label
        self.stream = stream if stream is not None else sys.stderr
        self.on = enabled(self.stream) and total > 0
        self.k = 0
        self.t0 = time.monotonic()
        self.shown = False

    def step(self, what: str = "") -> None:
        """Step k+1 of total begins; the ETA is the mean time of the steps done so far."""
        if not self.on:
            self.k += 1
            return
        elapsed = time.monotonic() - self.t0
        eta = f", ~{_secs(elapsed / self.k * (self.total - self.k))} left" if self.k else ""
        self.k += 1
        line = f"[{self.k}/{self.total}] {self.label}" + (f": {what}" if what else "") + f"  {_secs(elapsed)}{eta}"
        self.stream.write("\r" + line[:150] + "\x1b[K")
        self.stream.flush()
        self.shown = True

    def done(self) -> None:
        if self.on and self.shown:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
            self.shown = False

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc: object) -> None:
        self.done()


def track(items: Iterable[T], label: str, name: Callable[[T], str] = lambda x: "",
          stream: TextIO | None = None) -> Iterator[T]:
    """The items, one progress step each (a list is made of them to know the total)."""
    xs = list(items)
    with Progress(len(xs), label, stream) as p:
        for x in xs:
            p.step(name(x))
            yield x
