"""Frames in, proposition messages out: the process's logic without its transport.

on_image() takes one raw VF_CAM_* message and returns the props_t to publish, or None. Each
frame is checked (decodes, size field, dimensions of its camera), checked for lateness
(not newer than the last frame of its camera, or older than the newest frame of any fresh
camera by more than max_skew_us, or, with max_age_us > 0, captured longer ago than that by
the wall clock: for a paced sim or real cameras, whose utime is the wall clock at capture),
scored by the backend for the props its camera grounds,
and the task's props are evaluated by Algorithm 1 with the calibrated thresholds.

Missing means U, always: a prop no camera's backend scored, a NaN score, and every prop of a
frame whose backend raised (a broken score, an engine error: counted in backend_errors, the
message kept in last_error) are U, never F; they are counted in `unscored` and published with
score 0 (props_t carries scores in [0, 1]; its value says U).

A message is published only when every camera the task needs has delivered a valid frame
within stale_s (receive time): a silent camera makes the process publish nothing, and the
executor then sees stale props and halts. **One message per capture** (issue 24 item 1;
docs/design.md section 5): a message is published only when every camera has delivered a frame
that no earlier message used, so no frame's values are published (and decided on) twice; with
several cameras the message comes with the capture's last frame, and a camera's frame that
arrives while another camera has nothing new is held (counted in `withheld`) until it does. utime is the oldest capture time among the frames
the values come from, so `props.utime > done.utime` in the executor means every value was
captured after the action finished.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from verifsa.core.schema import calib_digest_signed, schema_hash_signed
from verifsa.core.wire import MAX_PROPS

from .backend import Backend, CameraScores
from .evalprop import eval_scores
from .frames import Frame, WrongSize, frame_from_image_t


@dataclass
class Counters:
    received: int = 0       # VF_CAM_* messages seen
    valid: int = 0          # frames scored
    late: int = 0           # dropped: out of order, repeated, or too old against the others
    malformed: int = 0      # dropped: does not decode, size field or data length wrong, bad format
    wrong_size: int = 0     # dropped: dimensions are not the camera's
    unknown: int = 0        # dropped: a channel of a camera this task does not use
    published: int = 0      # props_t messages sent
    withheld: int = 0       # valid frames after which nothing was sent (a needed camera silent, or
                            # another camera has no frame newer than the last message's yet)
    unscored: int = 0       # published prop values that are U for want of a score (missing, NaN, backend error)
    backend_errors: int = 0 # frames whose backend raised (their camera's props published as U)

    def line(self) -> str:
        return " ".join(f"{k}={v}" for k, v in asdict(self).items())


@dataclass
class _Cam:
    seq: int = 0
    utime: int = 0
    rx: float = float("-inf")    # receive time of the last valid frame [s, monotonic]
    result: CameraScores | None = None
    frame: Frame | None = None
    used: bool = False           # this frame's values went into a published message already


@dataclass
class Published:
    """What on_image() decided, for publishing, drawing and tests."""

    utime: int
    seq: int
    values: list[int]
    scores: list[float]
    frames: dict[str, Frame] = field(default_factory=dict)
    results: dict[str, CameraScores] = field(default_factory=dict)


class Perceiver:
    def __init__(self, props: Sequence[str], backend: Backend, t: float, f: float,
                 stale_s: float = 1.0, max_skew_us: int = 500_000, max_age_us: int = 0,
                 decode: Callable[[bytes], Any] | None = None,
                 wall_us: Callable[[], int] = lambda: time.time_ns() // 1000,
                 calib_digest: int | None = None) -> None:
        """calib_digest: what every props_t carries (perception/task_io.py Thresholds.digest);
        None: that of t, f without a calibration file."""
        if not 1 <= len(props) <= MAX_PROPS:
            raise ValueError(f"props_t carries 1..{MAX_PROPS} props, got {len(props)}")
        self.props = list(props)
        self.backend = backend
        self.t, self.f = t, f
        self.stale_s = stale_s
        self.max_skew_us = max_skew_us
        self.max_age_us = max_age_us   # > 0: also drop frames captured longer ago (wall clock)
        self._wall_us = wall_us
        self.schema = schema_hash_signed(self.props)
        self.calib_digest = calib_digest_signed(t, f, "") if calib_digest is None else calib_digest
        self.index = {p: i for i, p in enumerate(self.props)}
        self.last_error = ""       # the last backend error, one line (also counted)
        self.counters = Counters()
        self.seq = 0
        self.cams: dict[str, _Cam] = {c: _Cam() for c in backend.cameras}
        if decode is None:
            from vf import image_t
            decode = image_t.decode
        self._decode = decode

    def _fresh(self, c: _Cam, now: float) -> bool:
        return now - c.rx <= self.stale_s

    def on_image(self, channel: str, data: bytes, now: float) -> Published | None:
        k = self.counters
        k.received += 1
        cam = self.backend.scene.camera_by_channel(channel)
        if cam is None or cam not in self.cams:
            k.unknown += 1
            return None
        spec = self.backend.scene.cameras[cam]
        try:
            msg = self._decode(data)
            frame = frame_from_image_t(cam, msg, spec.width, spec.height)
        except WrongSize:
            k.wrong_size += 1
            return None
        except Exception:  # noqa: BLE001 (FrameError, and lcm's decoders raise struct.error, ValueError)
            k.malformed += 1
            return None
        st = self.cams[cam]
        # out of order or repeated within its own camera (a camera silent for stale_s may have
        # restarted: its next frame starts it afresh), or too old against the other cameras
        own = self._fresh(st, now) and (frame.seq <= st.seq or frame.utime <= st.utime)
        others = [c.utime for n, c in self.cams.items() if n != cam and self._fresh(c, now)]
        old = self.max_age_us > 0 and frame.utime < self._wall_us() - self.max_age_us
        if own or old or (others and frame.utime < max(others) - self.max_skew_us):
            k.late += 1
            return None
        try:
            result = self.backend.score(cam, frame.rgb)
        except Exception as e:  # noqa: BLE001 (a broken backend must not stop perception: its props are U)
            k.backend_errors += 1
            self.last_error = f"backend {self.backend.name} on {cam}: {type(e).__name__}: {str(e)[:200]}"
            result = CameraScores({})
        k.valid += 1
        st.seq, st.utime, st.rx, st.result, st.frame = frame.seq, frame.utime, now, result, frame
        st.used = False
        # one message per capture: every camera fresh, with a frame no earlier message used
        if not all(self._fresh(c, now) and c.result is not None and not c.used for c in self.cams.values()):
            k.withheld += 1
            return None
        scores = [math.nan] * len(self.props)  # missing means U: NaN is U under Algorithm 1
        for c in self.cams.values():
            assert c.result is not None
            for p, s in c.result.scores.items():
                if p in self.index:  # a score for a prop the task does not have is not published
                    scores[self.index[p]] = s
        values = eval_scores(np.asarray(scores), self.t, self.f).tolist()
        k.unscored += sum(1 for s in scores if math.isnan(s))
        self.seq += 1
        k.published += 1
        for c in self.cams.values():
            c.used = True
        frames = {n: c.frame for n, c in self.cams.items() if c.frame is not None}
        results = {n: c.result for n, c in self.cams.items() if c.result is not None}
        return Published(min(c.utime for c in self.cams.values()), self.seq, values, scores, frames, results)

    def props_t(self, p: Published) -> Any:
        """The vf.props_t message of a decision (fixed arrays padded with F / 0.0; a prop without
        a score is U with score 0.0)."""
        from vf import props_t
        m = props_t()
        m.utime, m.seq, m.schema, m.nprops = p.utime, p.seq, self.schema, len(self.props)
        m.calib_digest = self.calib_digest
        m.value = p.values + [0] * (MAX_PROPS - len(p.values))
        m.score = [0.0 if math.isnan(s) else float(s) for s in p.scores] + [0.0] * (MAX_PROPS - len(p.scores))
        m.sender, m.mac = 100, bytes(32)  # node.run seals it (core/authkey.py): its sender and tag
        return m
