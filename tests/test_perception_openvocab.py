"""The open-vocabulary adapter (OWL-ViT through transformers) on a randomly initialised tiny
model built from a config and saved to a local folder: nothing is downloaded."""

from __future__ import annotations

import string
from pathlib import Path

import numpy as np
import pytest

from verifsa.perception import synthetic as S
from verifsa.perception.backend import make_backend
from verifsa.perception.errors import BackendError
from verifsa.perception.scenes import RED_BLOCKS

# tests/README.md "Tests in parallel": the tiny OWL-ViT (module fixture) is built once, in one worker
pytestmark = pytest.mark.xdist_group("perception_openvocab")

transformers = pytest.importorskip("transformers")
torch = pytest.importorskip("torch")

PROPS = ["block_on_table", "block_targeted", "block_red", "block_yellow"]
QUERIES = {"block_on_table": "a block on the table", "block_targeted": "a block under the wrist camera",
           "block_red": "a red block", "block_yellow": "a yellow block"}


@pytest.fixture(scope="module")
def tiny_owlvit(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from transformers import CLIPTokenizer, OwlViTConfig, OwlViTForObjectDetection, OwlViTProcessor
    from transformers import OwlViTImageProcessor

    d = tmp_path_factory.mktemp("owlvit")
    # id 0 must not start a query: OWL-ViT treats a query whose first token is 0 as padding
    vocab = {"!": 0, "<|startoftext|>": 1, "<|endoftext|>": 2}
    for c in string.ascii_lowercase:          # a character-level BPE vocabulary, no merges
        vocab[c] = len(vocab)
        vocab[c + "</w>"] = len(vocab)
    tok = CLIPTokenizer(vocab=vocab, merges=[], model_max_length=48)
    cfg = OwlViTConfig(
        text_config=dict(vocab_size=len(vocab), hidden_size=32, intermediate_size=64, num_hidden_layers=1,
                         num_attention_heads=2, max_position_embeddings=48, bos_token_id=1, eos_token_id=2,
                         pad_token_id=2),
        vision_config=dict(hidden_size=32, intermediate_size=64, num_hidden_layers=1, num_attention_heads=2,
                           image_size=64, patch_size=16),
        projection_dim=32)
    torch.manual_seed(0)
    OwlViTForObjectDetection(cfg).eval().save_pretrained(d)  # type: ignore[no-untyped-call]
    ip = OwlViTImageProcessor(size={"height": 64, "width": 64}, crop_size={"height": 64, "width": 64})
    OwlViTProcessor(image_processor=ip, tokenizer=tok).save_pretrained(d)  # type: ignore[no-untyped-call]
    return d


def test_adapter_scores_every_prop_of_a_camera(tiny_owlvit: Path) -> None:
    b = make_backend("owlvit", RED_BLOCKS, PROPS, tiny_owlvit, QUERIES)
    sample = S.red_blocks_set(0, 1)[0]
    for cam in ("overhead", "wrist"):
        r = b.score(cam, sample.frames[cam])
        assert set(r.scores) == set(RED_BLOCKS.props_of(cam, PROPS))
        assert all(0.0 <= s <= 1.0 for s in r.scores.values())
        assert {d.label for d in r.detections} == {QUERIES[p] for p in r.scores}
        for d in r.detections:
            x0, y0, x1, y1 = d.box
            assert 0 <= x0 <= x1 < 320 and 0 <= y0 <= y1 < 240
        again = b.score(cam, sample.frames[cam])
        assert again.scores == r.scores                      # deterministic in eval mode


def test_adapter_uses_the_task_queries(tiny_owlvit: Path) -> None:
    from verifsa.perception.openvocab import OpenVocabBackend
    b = make_backend("owlvit", RED_BLOCKS, PROPS, tiny_owlvit, QUERIES)
    assert isinstance(b, OpenVocabBackend)
    img = np.zeros((240, 320, 3), np.uint8)
    red = b.detect("wrist", img)[0][:, 1]             # block_red is the wrist camera's second prop
    other = make_backend("owlvit", RED_BLOCKS, PROPS, tiny_owlvit, {**QUERIES, "block_red": "zzz"})
    assert isinstance(other, OpenVocabBackend)
    assert not torch.equal(other.detect("wrist", img)[0][:, 1], red)   # the text reaches the model


def test_adapter_errors_name_the_path(tmp_path: Path) -> None:
    with pytest.raises(BackendError, match="does not exist"):
        make_backend("owlvit", RED_BLOCKS, PROPS, tmp_path / "nope")
    with pytest.raises(BackendError, match="needs --weights"):
        make_backend("owlvit", RED_BLOCKS, PROPS, None)
    (tmp_path / "empty").mkdir()
    with pytest.raises(BackendError, match="cannot load"):
        make_backend("owlvit", RED_BLOCKS, PROPS, tmp_path / "empty")
