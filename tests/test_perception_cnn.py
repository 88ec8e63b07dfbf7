"""The cnn backend: a short training run on a tiny dataset, ONNX through OpenCV DNN equal to
torch, training reproducible, the committed weights loadable."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from verifsa.perception import synthetic as S
from verifsa.perception.cnn import INPUT_SIZE, WEIGHTS, CnnBackend, preprocess
from verifsa.perception.frames import Sample
from verifsa.perception.scenes import CROSS_ROAD, RED_BLOCKS

torch = pytest.importorskip("torch")
from verifsa.perception.train_cnn import predict_torch, tensors, train, train_camera  # noqa: E402

# tests/README.md "Tests in parallel": the training run (module fixture) is made once, in one worker
pytestmark = pytest.mark.xdist_group("perception_cnn")

PROPS = ["block_on_table", "block_targeted", "block_red", "block_yellow"]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, object], list[Sample]]:
    out = tmp_path_factory.mktemp("w")
    samples = S.red_blocks_set(seed=4, n=24)
    meta = train(RED_BLOCKS, PROPS, samples, out, epochs=2, seed=3, recipe="synthetic seed 4 n 24")
    return out, meta, samples


def test_short_training_run_writes_onnx_and_meta(tiny: tuple[Path, dict[str, object], list[Sample]]) -> None:
    out, meta, _ = tiny
    assert (out / "red_blocks.json").is_file()
    cams = meta["cameras"]
    assert isinstance(cams, dict) and set(cams) == {"overhead", "wrist"}
    assert cams["wrist"]["props"] == ["block_targeted", "block_red", "block_yellow"]
    for c in cams.values():
        assert (out / c["onnx"]).stat().st_size < 200_000          # small weights
        assert len(c["loss"]) == 2 and all(np.isfinite(c["loss"]))


def test_onnx_through_opencv_equals_torch(tiny: tuple[Path, dict[str, object], list[Sample]]) -> None:
    out, _, samples = tiny
    backend = CnnBackend(RED_BLOCKS, PROPS, out)
    for cam in ("overhead", "wrist"):
        props = RED_BLOCKS.props_of(cam, PROPS)
        x, _ = tensors(samples[:6], cam, props)
        # the exported file against the torch net it came from (training is deterministic)
        ref, _ = train_camera(*tensors(samples, cam, props), epochs=2, seed=3)
        want = predict_torch(ref, x)
        got = np.stack([backend.raw(cam, s.frames[cam]) for s in samples[:6]])
        assert got.shape == want.shape
        np.testing.assert_allclose(got, want, atol=1e-5)
        scores = backend.score(cam, samples[0].frames[cam]).scores
        assert set(scores) == set(props) and all(0.0 <= v <= 1.0 for v in scores.values())


def test_training_reproduces_its_weights(tiny: tuple[Path, dict[str, object], list[Sample]], tmp_path: Path) -> None:
    out, meta, samples = tiny
    again = train(RED_BLOCKS, PROPS, samples, tmp_path, epochs=2, seed=3, recipe="synthetic seed 4 n 24")
    for cam, c in again["cameras"].items():
        assert c["sha256"] == meta["cameras"][cam]["sha256"]     # type: ignore[index]
        assert (tmp_path / c["onnx"]).read_bytes() == (out / c["onnx"]).read_bytes()


def test_preprocess_shape_and_range() -> None:
    x = preprocess(np.full((240, 320, 3), 255, np.uint8), INPUT_SIZE["overhead"])
    assert x.shape == (1, 3, 128, 160) and x.dtype == np.float32 and float(x.max()) == 1.0


@pytest.mark.parametrize("scene,props", [(RED_BLOCKS, PROPS),
                                          (CROSS_ROAD, ["at_pedestrian_crossing", "traffic_light_is_green", "at_other_side"])])
def test_committed_weights_load_and_score(scene: object, props: list[str]) -> None:
    from verifsa.perception.scenes import Scene
    assert isinstance(scene, Scene)
    if not (WEIGHTS / f"{scene.name}.json").is_file():
        pytest.skip(f"no committed cnn weights for {scene.name}")
    b = CnnBackend(scene, props)
    rng = np.random.default_rng(0)
    sample = S.red_blocks_set(0, 1)[0] if scene.name == "red_blocks" else S.street(rng, "near", True)
    for cam in b.cameras:
        s = b.score(cam, sample.frames[cam]).scores
        assert set(s) == set(scene.props_of(cam, props))
