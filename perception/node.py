"""The perception process: VF_CAM_* frames in, VF_PROPS out, over LCM (docs/design.md section 9).

Ends cleanly on SIGTERM or SIGINT (a flag checked between handle_timeout calls), logs its
counters every log_s seconds and once at the end, on stderr.
"""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path
from types import FrameType
from typing import Any

from .draw import draw_published
from .perceiver import Perceiver

PROPS_CHANNEL = "VF_PROPS"
CAM_PATTERN = "VF_CAM_.*"

_running = True


def _stop(signum: int, frame: FrameType | None) -> None:
    global _running
    _running = False


def run(perceiver: Perceiver, url: str, draw_dir: Path | None = None, draw_every: int = 10,
        log_s: float = 5.0, duration_s: float = 0.0, task_name: str = "", key: bytes | None = None,
        sender: int = 100) -> int:
    """Serve until SIGTERM/SIGINT (or duration_s > 0 elapsed). Returns the exit status. key: tag
    every props_t with it (core/authkey.py seal), sent as sender."""
    import lcm

    from verifsa.core.authkey import seal

    global _running
    _running = True
    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    lc = lcm.LCM(url)
    if draw_dir is not None:
        draw_dir.mkdir(parents=True, exist_ok=True)

    said = [""]

    def on_frame(channel: str, data: bytes) -> None:
        got = perceiver.on_image(channel, data, time.monotonic())
        if got is None:
            return
        lc.publish(PROPS_CHANNEL, seal(perceiver.props_t(got), PROPS_CHANNEL, key, sender))
        if perceiver.last_error != said[0]:  # a broken backend: said once per distinct message
            said[0] = perceiver.last_error
            print(f"perception: error: {said[0]} (its camera's props published as U)", file=sys.stderr, flush=True)
        if draw_dir is not None and draw_every > 0 and got.seq % draw_every == 1 % draw_every:
            draw_published(got, perceiver, draw_dir / f"props_{got.seq:06d}.png", task_name)

    sub: Any = lc.subscribe(CAM_PATTERN, on_frame)
    print(f"perception: backend={perceiver.backend.name} t={perceiver.t} f={perceiver.f} "
          f"cameras={','.join(perceiver.backend.cameras)} props={','.join(perceiver.props)} url={url}",
          file=sys.stderr, flush=True)
    start = last_log = time.monotonic()
    logged = ""
    errors = 0
    while _running:
        try:
            lc.handle_timeout(100)
            errors = 0
        except OSError:
            # select() interrupted by SIGTERM/SIGINT returns -1 before Python has run the handler;
            # the loop test runs it. A persistent failure is re-raised (bounded at 50 in a row).
            errors += 1
            if errors >= 50:
                raise
            continue
        now = time.monotonic()
        if now - last_log >= log_s:
            line = perceiver.counters.line()
            if line != logged:  # only when something changed
                print(f"perception: {line}", file=sys.stderr, flush=True)
                logged = line
            last_log = now
        if duration_s > 0 and now - start >= duration_s:
            break
    lc.unsubscribe(sub)
    print(f"perception: stopped: {perceiver.counters.line()}", file=sys.stderr, flush=True)
    return 0
