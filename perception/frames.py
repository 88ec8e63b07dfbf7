"""Camera frames: image_t messages decoded and checked (docs/design.md section 9)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from .errors import FrameError

RGB8, GRAY8 = 0, 1
CHANNELS = {RGB8: 3, GRAY8: 1}
Image = npt.NDArray[Any]   # H x W x 3 uint8, RGB, row-major, top row first (cv2 stubs return loose types)


@dataclass(frozen=True)
class Frame:
    camera: str
    utime: int      # capture time [us]
    seq: int
    rgb: Image


@dataclass
class Sample:
    """One labelled scene state: frames by camera name, the true value of props, and tags that
    say why it may be hard (occluded, glare)."""

    frames: dict[str, Image]
    truth: dict[str, bool]
    tags: list[str] = field(default_factory=list)


class WrongSize(FrameError):
    """A well-formed frame whose dimensions are not the camera's."""


def frame_from_image_t(camera: str, msg: object, width: int, height: int) -> Frame:
    """Check a decoded vf.image_t and turn it into a Frame. Raises FrameError (malformed) or
    WrongSize (well-formed, other dimensions than width x height)."""
    fmt = getattr(msg, "format")
    w, h, size = getattr(msg, "width"), getattr(msg, "height"), getattr(msg, "size")
    data = getattr(msg, "data")
    if fmt not in CHANNELS:
        raise FrameError(f"{camera}: image format {fmt!r} is not RGB8 ({RGB8}) or GRAY8 ({GRAY8})")
    ch = CHANNELS[fmt]
    if w <= 0 or h <= 0 or size != w * h * ch or len(data) != size:
        raise FrameError(f"{camera}: image {w}x{h} format {fmt} needs {max(w, 0) * max(h, 0) * ch} bytes, "
                         f"size field says {size}, data has {len(data)}")
    if (w, h) != (width, height):
        raise WrongSize(f"{camera}: frame is {w}x{h}, the camera's frames are {width}x{height}")
    arr = np.frombuffer(bytes(data), dtype=np.uint8).reshape(h, w, ch)
    rgb = np.ascontiguousarray(np.repeat(arr, 3, axis=2)) if ch == 1 else arr
    return Frame(camera, int(getattr(msg, "utime")), int(getattr(msg, "seq")), rgb)


def image_t_bytes(rgb: Image, utime: int, seq: int) -> bytes:
    """The inverse of frame_from_image_t: an H x W x 3 RGB array as an encoded vf.image_t, for
    what feeds perception without a camera (tests, the benchmark)."""
    from vf import image_t
    m = image_t()
    m.utime, m.seq, m.height, m.width, m.format = utime, seq, rgb.shape[0], rgb.shape[1], RGB8
    m.data = np.ascontiguousarray(rgb, dtype=np.uint8).tobytes()
    m.size = len(m.data)
    return bytes(m.encode())
