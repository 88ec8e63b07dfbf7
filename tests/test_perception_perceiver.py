"""The process's logic without the network: checks, lateness, staleness, props_t contents."""

from __future__ import annotations

import numpy as np
import pytest

from verifsa.perception.backend import CameraScores
from verifsa.perception.color import ColorBackend
from verifsa.perception.frames import RGB8, image_t_bytes
from verifsa.perception.perceiver import Perceiver
from verifsa.perception.scenes import RED_BLOCKS
from verifsa.perception import synthetic as S
from verifsa.core.schema import schema_hash_signed
from verifsa.core.task import load_task
from vf import image_t, props_t

PROPS = ["block_on_table", "block_targeted", "block_red", "block_yellow"]


@pytest.fixture()
def frames() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(5)
    return {"overhead": S.overhead(rng, 1, 1).frames["overhead"], "wrist": S.wrist(rng, "red").frames["wrist"]}


def make() -> Perceiver:
    return Perceiver(PROPS, ColorBackend(RED_BLOCKS, PROPS), t=0.7, f=0.3, stale_s=1.0, max_skew_us=200_000)


def test_task_props_are_grounded_in_task_order() -> None:
    task = load_task("tasks/red_blocks")
    assert task.prop_names == PROPS
    assert schema_hash_signed(PROPS) & 0xFFFFFFFFFFFFFFFF == 0xC0E106501BC3E320   # docs/sim.md's value
    assert [RED_BLOCKS.camera_of(p) for p in PROPS] == ["overhead", "wrist", "wrist", "wrist"]


def test_publishes_once_every_camera_has_a_frame(frames: dict[str, np.ndarray]) -> None:
    p = make()
    assert p.on_image("VF_CAM_OVERHEAD", image_t_bytes(frames["overhead"], 1_000_000, 1), now=0.0) is None
    got = p.on_image("VF_CAM_WRIST", image_t_bytes(frames["wrist"], 1_010_000, 1), now=0.01)
    assert got is not None
    assert got.values == [1, 1, 1, 0] and got.scores[0] == 1.0 and got.scores[3] == 0.0
    assert got.utime == 1_000_000 and got.seq == 1          # the oldest capture time it used
    m = props_t.decode(p.props_t(got).encode())
    assert m.schema == schema_hash_signed(PROPS) and m.nprops == 4 and list(m.value[:4]) == [1, 1, 1, 0]
    assert m.seq == 1 and m.utime == 1_000_000
    # one message per capture (issue 24 item 1): a new overhead frame alone is not published with
    # the wrist frame the last message used; the next wrist frame completes the capture
    assert p.on_image("VF_CAM_OVERHEAD", image_t_bytes(frames["overhead"], 1_040_000, 2), now=0.04) is None
    got2 = p.on_image("VF_CAM_WRIST", image_t_bytes(frames["wrist"], 1_050_000, 2), now=0.05)
    assert got2 is not None and got2.seq == 2 and got2.utime == 1_040_000
    assert p.counters.published == 2 and p.counters.withheld == 2


def test_no_frame_is_published_twice(frames: dict[str, np.ndarray]) -> None:
    """Issue 24 item 1: captures as a paced sim sends them (one stamp for both cameras): exactly
    one message per capture, stamped with it; a camera sending two frames while the other sends
    none gives one message, with its newer frame."""
    p = make()
    got = []
    for k in range(1, 6):
        for cam in ("VF_CAM_OVERHEAD", "VF_CAM_WRIST"):
            m = p.on_image(cam, image_t_bytes(frames[cam[7:].lower()], 1_000_000 + k * 33_000, k), now=k * 0.033)
            if m is not None:
                got.append(m.utime)
    assert got == [1_000_000 + k * 33_000 for k in range(1, 6)]
    assert p.on_image("VF_CAM_OVERHEAD", image_t_bytes(frames["overhead"], 1_200_000, 6), now=0.2) is None
    assert p.on_image("VF_CAM_OVERHEAD", image_t_bytes(frames["overhead"], 1_233_000, 7), now=0.23) is None
    last = p.on_image("VF_CAM_WRIST", image_t_bytes(frames["wrist"], 1_233_000, 6), now=0.24)
    assert last is not None and last.utime == 1_233_000 and p.counters.published == 6


def test_drops_and_counts_bad_frames(frames: dict[str, np.ndarray]) -> None:
    p = make()
    p.on_image("VF_CAM_OVERHEAD", image_t_bytes(frames["overhead"], 1_000_000, 5), now=0.0)
    assert p.on_image("VF_CAM_OVERHEAD", image_t_bytes(frames["overhead"], 1_000_000, 5), now=0.01) is None  # repeated
    assert p.on_image("VF_CAM_OVERHEAD", image_t_bytes(frames["overhead"], 990_000, 6), now=0.01) is None    # older
    assert p.on_image("VF_CAM_OVERHEAD", b"\x00garbage", now=0.01) is None                            # malformed
    m = image_t()
    m.utime, m.seq, m.width, m.height, m.format, m.data = 2_000_000, 9, 320, 240, RGB8, b"\x01" * 100
    m.size = 100
    assert p.on_image("VF_CAM_OVERHEAD", m.encode(), now=0.01) is None                               # size field wrong
    small = np.zeros((120, 160, 3), np.uint8)
    assert p.on_image("VF_CAM_WRIST", image_t_bytes(small, 1_000_100, 1), now=0.01) is None                   # wrong size
    assert p.on_image("VF_CAM_STREET", image_t_bytes(frames["wrist"], 1_000_100, 1), now=0.01) is None        # not this task's
    # a wrist frame 300 ms older than the newest overhead frame is late (max skew 200 ms)
    assert p.on_image("VF_CAM_WRIST", image_t_bytes(frames["wrist"], 700_000, 1), now=0.02) is None
    k = p.counters
    assert (k.received, k.valid, k.late, k.malformed, k.wrong_size, k.unknown, k.published) == (8, 1, 3, 2, 1, 1, 0)


def test_frames_older_than_max_age_are_late(frames: dict[str, np.ndarray]) -> None:
    p = Perceiver(PROPS, ColorBackend(RED_BLOCKS, PROPS), t=0.7, f=0.3, max_age_us=300_000,
                  wall_us=lambda: 10_000_000)
    assert p.on_image("VF_CAM_OVERHEAD", image_t_bytes(frames["overhead"], 9_600_000, 1), now=0.0) is None
    assert p.counters.late == 1                      # 400 ms old by the wall clock
    p.on_image("VF_CAM_OVERHEAD", image_t_bytes(frames["overhead"], 9_800_000, 2), now=0.0)
    assert p.on_image("VF_CAM_WRIST", image_t_bytes(frames["wrist"], 9_900_000, 1), now=0.0) is not None


def test_silent_camera_means_nothing_published(frames: dict[str, np.ndarray]) -> None:
    p = make()
    p.on_image("VF_CAM_OVERHEAD", image_t_bytes(frames["overhead"], 1_000_000, 1), now=0.0)
    assert p.on_image("VF_CAM_WRIST", image_t_bytes(frames["wrist"], 1_000_000, 1), now=0.0) is not None
    # the wrist camera goes silent: overhead frames keep coming, nothing is published after 1 s
    # (at 0.5 s the wrist is fresh but its frame was used: held, one message per capture)
    assert p.on_image("VF_CAM_OVERHEAD", image_t_bytes(frames["overhead"], 1_500_000, 2), now=0.5) is None
    assert p.on_image("VF_CAM_OVERHEAD", image_t_bytes(frames["overhead"], 2_100_000, 3), now=1.1) is None
    assert p.counters.withheld == 3
    # it comes back (a restarted camera may start its seq again): publishing resumes
    assert p.on_image("VF_CAM_WRIST", image_t_bytes(frames["wrist"], 2_110_000, 1), now=1.2) is not None


def test_uncertain_frames_give_u(frames: dict[str, np.ndarray]) -> None:
    rng = np.random.default_rng(1)
    p = make()
    occluded = S.overhead(rng, 1, 0, occlude=0.7).frames["overhead"]
    glare = S.wrist(rng, "red", glare=0.7).frames["wrist"]
    p.on_image("VF_CAM_OVERHEAD", image_t_bytes(occluded, 1_000_000, 1), now=0.0)
    got = p.on_image("VF_CAM_WRIST", image_t_bytes(glare, 1_000_000, 1), now=0.0)
    assert got is not None
    # a block 70 % hidden on the table: U; a glare spot on the optical axis hides the targeted
    # block's colour, so targeted, red and yellow are all U
    assert got.values == [2, 2, 2, 2], got.scores


class _Altered(ColorBackend):
    """The real color backend with its output changed the way a broken backend changes it."""

    def __init__(self, change: str) -> None:
        super().__init__(RED_BLOCKS, PROPS)
        self.change = change

    def score(self, camera: str, rgb: np.ndarray) -> CameraScores:
        got = super().score(camera, rgb)
        if camera != "wrist":
            return got
        s = dict(got.scores)
        if self.change == "omit":
            del s["block_red"]
        elif self.change == "nan":
            s["block_red"] = float("nan")
        elif self.change == "raise":
            return CameraScores({"block_red": 7.5})  # BackendError: not a score
        return CameraScores(s, got.detections)


@pytest.mark.parametrize("change", ["omit", "nan", "raise"])
def test_a_prop_without_a_score_is_uncertain_never_false(frames: dict[str, np.ndarray], change: str) -> None:
    """Issue 11 item 2: a prop the backend leaves out, or scores NaN, is published as U (not as
    a certain F), and the process goes on; a backend that raises makes its camera's props U."""
    p = Perceiver(PROPS, _Altered(change), t=0.7, f=0.3, stale_s=1.0, max_skew_us=200_000)
    p.on_image("VF_CAM_OVERHEAD", image_t_bytes(frames["overhead"], 1_000_000, 1), now=0.0)
    got = p.on_image("VF_CAM_WRIST", image_t_bytes(frames["wrist"], 1_010_000, 1), now=0.01)
    assert got is not None
    wrist_u = [2, 2, 2] if change == "raise" else [1, 2, 0]   # targeted, red, yellow
    assert got.values == [1, *wrist_u]
    m = props_t.decode(p.props_t(got).encode())
    assert list(m.value[:4]) == [1, *wrist_u]
    assert all(0.0 <= s <= 1.0 for s in m.score[:4])          # what the executor accepts (NaN is rej_value)
    assert m.score[2] == 0.0
    assert p.counters.unscored == (3 if change == "raise" else 1)
    assert p.counters.backend_errors == (1 if change == "raise" else 0)
    if change == "raise":
        assert "7.5" in p.last_error
    # it goes on: the next frames are published too (a new capture: both cameras)
    assert p.on_image("VF_CAM_OVERHEAD", image_t_bytes(frames["overhead"], 1_040_000, 2), now=0.04) is None
    assert p.on_image("VF_CAM_WRIST", image_t_bytes(frames["wrist"], 1_040_000, 2), now=0.04) is not None


def test_props_carry_the_calibration_digest_of_the_thresholds_and_file_used(frames: dict[str, np.ndarray]) -> None:
    """Issue 11 item 3: every props_t names the thresholds and calibration file perception runs
    with (the executor refuses another table's); other thresholds give another digest."""
    from verifsa.perception import task_io
    from verifsa.core.schema import calib_digest_signed, file_sha256
    task = load_task("tasks/red_blocks")
    th = task_io.thresholds(task, "color")
    assert task.perception.calibration is not None
    want = calib_digest_signed(th.t, th.f, file_sha256(task.perception.calibration))
    assert th.digest == want and th.sha256 == file_sha256(task.perception.calibration)
    p = Perceiver(PROPS, ColorBackend(RED_BLOCKS, PROPS), th.t, th.f, calib_digest=th.digest)
    p.on_image("VF_CAM_OVERHEAD", image_t_bytes(frames["overhead"], 1_000_000, 1), now=0.0)
    got = p.on_image("VF_CAM_WRIST", image_t_bytes(frames["wrist"], 1_010_000, 1), now=0.01)
    assert got is not None and props_t.decode(p.props_t(got).encode()).calib_digest == want
    what_if = task_io.overridden(th, 0.9, None)
    assert what_if.calibration is None and what_if.digest == calib_digest_signed(0.9, th.f, "") != want
    with pytest.raises(ValueError, match="0 <= f < t <= 1"):
        task_io.overridden(th, 0.1, 0.2)
