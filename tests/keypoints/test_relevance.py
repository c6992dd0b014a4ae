"""Relevance heatmaps: upsampling, planted features, and the ClearCLIP rewrite on a random open_clip ViT."""

from __future__ import annotations

import numpy as np
import pytest

from hybridgen.errors import ConfigError, KeypointError
from hybridgen.keypoints.relevance import parse_clip_spec, relevance_heatmap, upsample_bilinear


class PlantedEncoder:
    """Patch features are noise except one planted patch that carries the text's direction."""

    def __init__(self, grid: tuple[int, int], planted: tuple[int, int], dim: int = 16, seed: int = 0):
        rng = np.random.default_rng(seed)
        self.text = rng.normal(size=dim)
        self.text /= np.linalg.norm(self.text)
        noise = rng.normal(size=grid + (dim,))
        noise -= (noise @ self.text)[..., None] * self.text  # orthogonal to the text: cosine 0
        self.patches = noise
        self.patches[planted] = 3.0 * self.text
        self.seen: list[tuple[int, ...]] = []

    def encode_text(self, text: str) -> np.ndarray:
        return self.text

    def encode_image(self, rgb: np.ndarray) -> np.ndarray:
        self.seen.append(rgb.shape)
        return self.patches


def test_upsample_bilinear_shape_and_values():
    grid = np.arange(6, dtype=float).reshape(2, 3)
    up = upsample_bilinear(grid, 4, 6)
    assert up.shape == (4, 6)
    assert up[0, 0] == pytest.approx(0.0) and up[-1, -1] == pytest.approx(5.0)
    assert up.min() >= 0.0 and up.max() <= 5.0
    assert np.allclose(upsample_bilinear(np.full((3, 3), 2.5), 7, 5), 2.5)
    # the same grid is returned unchanged at its own size
    assert np.allclose(upsample_bilinear(grid, 2, 3), grid)


@pytest.mark.parametrize("planted", [(1, 5), (6, 0), (3, 3)])
def test_heatmap_peaks_where_features_were_planted(planted):
    enc = PlantedEncoder((7, 7), planted)
    rgb = np.zeros((140, 210, 3), np.uint8)
    hm = relevance_heatmap(enc, rgb, "pick up the nut")
    assert hm.shape == (140, 210) and enc.seen == [(140, 210, 3)]
    row, col = np.unravel_index(hm.argmax(), hm.shape)
    # each patch covers 20 x 30 image pixels; the peak lies inside the planted one
    assert row // 20 == planted[0] and col // 30 == planted[1]
    assert 0.9 < hm.max() <= 1.0 + 1e-9
    far = hm[(np.arange(140)[:, None] // 20 != planted[0]) | (np.arange(210)[None] // 30 != planted[1])]
    assert np.abs(far).min() < 0.05


def test_heatmap_rejects_mismatched_features():
    enc = PlantedEncoder((4, 4), (0, 0))
    enc.text = np.ones(5)
    with pytest.raises(KeypointError, match="do not match"):
        relevance_heatmap(enc, np.zeros((8, 8, 3), np.uint8), "x")


def test_parse_clip_spec():
    assert parse_clip_spec("ViT-B-32") == ("ViT-B-32", None)
    assert parse_clip_spec("ViT-B-32:random") == ("ViT-B-32", None)
    assert parse_clip_spec("ViT-B-16:laion2b_s34b_b88k") == ("ViT-B-16", "laion2b_s34b_b88k")
    assert parse_clip_spec("ViT-B-32:/ckpt/clip.bin") == ("ViT-B-32", "/ckpt/clip.bin")
    with pytest.raises(ConfigError):
        parse_clip_spec(" ")
    with pytest.raises(ConfigError):
        parse_clip_spec(":weights")


@pytest.fixture(scope="module")
def random_clip():
    pytest.importorskip("torch")
    pytest.importorskip("open_clip")
    import torch

    from hybridgen.keypoints.relevance import OpenClipDense

    torch.manual_seed(0)
    return OpenClipDense("ViT-B-32", None)


def test_random_open_clip_dense_shapes_and_determinism(random_clip):
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, size=(96, 128, 3), dtype=np.uint8)
    feats = random_clip.encode_image(rgb)
    assert feats.shape == (7, 7, 512) and np.isfinite(feats).all()
    assert np.array_equal(feats, random_clip.encode_image(rgb))
    text = random_clip.encode_text("pick up the square nut")
    assert text.shape == (512,) and np.linalg.norm(text) == pytest.approx(1.0)
    hm = relevance_heatmap(random_clip, rgb, "pick up the square nut")
    assert hm.shape == (96, 128) and np.all(np.abs(hm) <= 1.0 + 1e-9)
    # different images give different maps: the features depend on the pixels
    assert not np.allclose(feats, random_clip.encode_image(255 - rgb))


def test_clearclip_rewrite_matches_open_clip_where_it_should(random_clip):
    """With the stock last block the hand-written path equals open_clip's forward; ClearCLIP differs."""
    import torch

    rng = np.random.default_rng(1)
    x = random_clip._preprocess(rng.integers(0, 255, size=(64, 64, 3), dtype=np.uint8))
    visual = random_clip._m.model.visual
    with torch.no_grad():
        visual.output_tokens = True
        pooled, ref_tokens = visual(x)
        visual.output_tokens = False
        mine = random_clip.tokens(x, clear=False)
        clear = random_clip.tokens(x, clear=True)
    assert torch.allclose(mine[:, 1:], ref_tokens, atol=1e-4)
    assert torch.allclose(mine[:, 0] @ visual.proj, pooled, atol=1e-4)
    assert clear.shape == mine.shape and not torch.allclose(clear, mine, atol=1e-3)


def test_larger_input_interpolates_positions(random_clip):
    from hybridgen.keypoints.relevance import OpenClipDense

    m = random_clip._m
    enc = OpenClipDense.from_open_clip(m.model, m.tokenizer, "ViT-B-32", input_size=320)
    assert enc.encode_image(np.zeros((50, 50, 3), np.uint8)).shape == (10, 10, 512)
    with pytest.raises(ConfigError, match="multiple of the patch size"):
        OpenClipDense.from_open_clip(m.model, m.tokenizer, "ViT-B-32", input_size=300)
