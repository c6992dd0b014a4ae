"""CLIP relevance heatmaps: dense, text-aligned patch features against the task text.

HybridGen (Sec. 3.4) scores every image patch by cosine similarity with the text
embedding of the task description. A CLIP ViT's final patch tokens projected with
``proj`` are spatially noisy, because the last block's residual stream and FFN carry
global, not local, information. We use the training-free ClearCLIP rewrite of the last
block instead: self-self (q-q) attention, no residual connection, no FFN, then the
usual ``ln_post`` and ``proj``. torch and open_clip are imported lazily so the
mask-based path works without them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..errors import ConfigError, KeypointError, require_package

_CLIP_MEAN = np.array([0.48145466, 0.4578275, 0.40821073])
_CLIP_STD = np.array([0.26862954, 0.26130258, 0.27577711])


class DenseEncoder(Protocol):
    """Anything that embeds text and image patches in one space (tests inject fakes)."""

    def encode_text(self, text: str) -> np.ndarray:
        """(D,) embedding of a text prompt."""

    def encode_image(self, rgb: np.ndarray) -> np.ndarray:
        """(h, w, D) patch embeddings of an HxWx3 uint8 image, row-major like the image."""


def upsample_bilinear(grid: np.ndarray, height: int, width: int) -> np.ndarray:
    """Bilinear resize of a (h, w) map to (height, width), half-pixel centres (align_corners=False)."""
    g = np.asarray(grid, dtype=float)
    h, w = g.shape

    def axis(n_out: int, n_in: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        src = np.clip((np.arange(n_out) + 0.5) * n_in / n_out - 0.5, 0, n_in - 1)
        lo = np.floor(src).astype(int)
        hi = np.minimum(lo + 1, n_in - 1)
        return lo, hi, src - lo

    r0, r1, fr = axis(height, h)
    c0, c1, fc = axis(width, w)
    top = g[r0][:, c0] * (1 - fc) + g[r0][:, c1] * fc
    bot = g[r1][:, c0] * (1 - fc) + g[r1][:, c1] * fc
    return top * (1 - fr[:, None]) + bot * fr[:, None]


def relevance_heatmap(encoder: DenseEncoder, rgb: np.ndarray, text: str) -> np.ndarray:
    """(H, W) cosine similarity between the text and each patch, upsampled to the image."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise KeypointError(f"expected an HxWx3 RGB image, got shape {rgb.shape}")
    patches = np.asarray(encoder.encode_image(rgb), dtype=float)
    text_emb = np.asarray(encoder.encode_text(text), dtype=float).reshape(-1)
    if patches.ndim != 3 or patches.shape[2] != text_emb.shape[0]:
        raise KeypointError(f"patch features {patches.shape} do not match text embedding {text_emb.shape}")
    pn = patches / np.maximum(np.linalg.norm(patches, axis=-1, keepdims=True), 1e-12)
    tn = text_emb / max(np.linalg.norm(text_emb), 1e-12)
    return upsample_bilinear(pn @ tn, rgb.shape[0], rgb.shape[1])


def parse_clip_spec(spec: str) -> tuple[str, str | None]:
    """``MODEL[:WEIGHTS]`` -> (model name, pretrained tag / checkpoint path / None).

    ``WEIGHTS`` of ``random`` or ``none`` (or absent) means randomly initialised weights,
    useful only for tests and timing.
    """
    if not spec or not spec.strip():
        raise ConfigError("--clip: expected MODEL[:WEIGHTS], e.g. ViT-B-32:laion2b_s34b_b79k")
    model, _, weights = spec.strip().partition(":")
    if not model:
        raise ConfigError(f"--clip {spec!r}: model name is empty")
    if weights.lower() in ("", "none", "random"):
        return model, None
    return model, weights


@dataclass
class _Loaded:
    model: object
    tokenizer: object
    torch: object


class OpenClipDense:
    """ClearCLIP-style dense features from an open_clip ViT (any ``pretrained`` tag or path)."""

    def __init__(self, model_name: str = "ViT-B-32", pretrained: str | None = None, device: str = "cpu",
                 input_size: int | None = None):
        torch = require_package("torch", extra="clip")
        open_clip = require_package("open_clip", extra="clip", pip_name="open-clip-torch")
        try:
            model = open_clip.create_model(model_name, pretrained=pretrained, device=device)
        except Exception as exc:  # open_clip raises RuntimeError / ValueError / HF errors
            raise ConfigError(
                f"could not build open_clip model {model_name!r} with pretrained={pretrained!r}: {exc}"
            ) from exc
        self._setup(model, open_clip.get_tokenizer(model_name), torch,
                    model_name if pretrained is None else f"{model_name}:{pretrained}", device, input_size)

    @classmethod
    def from_open_clip(cls, model, tokenizer, name: str = "open_clip", device: str = "cpu",
                       input_size: int | None = None) -> OpenClipDense:
        """Wrap an already built open_clip model (custom loaders, or one model at several input sizes)."""
        self = cls.__new__(cls)
        self._setup(model, tokenizer, require_package("torch", extra="clip"), name, device, input_size)
        return self

    def _setup(self, model, tokenizer, torch, name: str, device: str, input_size: int | None) -> None:
        model.eval()
        visual = model.visual
        if not hasattr(visual, "transformer") or getattr(visual, "attn_pool", None) is not None:
            raise ConfigError(f"{name!r}: only plain open_clip ViT towers (no attention pooling) are supported")
        self._m = _Loaded(model, tokenizer, torch)
        self._text_cache: dict[str, np.ndarray] = {}
        self.name = name
        self.device = device
        native = visual.image_size if isinstance(visual.image_size, int) else visual.image_size[0]
        self.patch = visual.patch_size if isinstance(visual.patch_size, int) else visual.patch_size[0]
        self.input_size = int(input_size or native)
        if self.input_size % self.patch:
            raise ConfigError(f"input_size={self.input_size}: expected a multiple of the patch size {self.patch}")
        self._native_grid = native // self.patch

    def encode_text(self, text: str) -> np.ndarray:
        """Normalised text embedding of the prompt, cached: one task text serves every scene."""
        if text not in self._text_cache:
            torch = self._m.torch
            with torch.no_grad():
                tokens = self._m.tokenizer([text]).to(self.device)
                emb = self._m.model.encode_text(tokens)[0]
            self._text_cache[text] = (emb / emb.norm()).cpu().numpy().astype(np.float64)
        return self._text_cache[text].copy()

    def encode_image(self, rgb: np.ndarray) -> np.ndarray:
        """(g, g, D) ClearCLIP patch embeddings of the (resized) image."""
        torch = self._m.torch
        visual = self._m.model.visual
        with torch.no_grad():
            out = self.tokens(self._preprocess(rgb), clear=True)
            if visual.proj is not None:
                out = out @ visual.proj
        g = self.input_size // self.patch
        return out[0, 1:].reshape(g, g, -1).cpu().numpy().astype(np.float64)

    def tokens(self, x, clear: bool = True):
        """All tokens after ``ln_post`` (before ``proj``) of a preprocessed batch.

        ``clear=False`` runs the stock last block, which must reproduce open_clip's own
        forward pass (a test checks this, guarding the hand-written embedding path).
        """
        visual = self._m.model.visual
        t = self._embed(visual, x)
        for block in visual.transformer.resblocks[:-1]:
            t = block(t)
        last = visual.transformer.resblocks[-1]
        t = last.ls_1(_qq_attention(self._m.torch, last.attn, last.ln_1(t))) if clear else last(t)
        return visual.ln_post(t)

    def _preprocess(self, rgb: np.ndarray):
        """Resize (bicubic, whole image, no crop: keypoints may sit near the border) and normalise."""
        torch = self._m.torch
        img = torch.from_numpy(np.ascontiguousarray(rgb)).permute(2, 0, 1)[None].float() / 255.0
        img = torch.nn.functional.interpolate(img, size=(self.input_size, self.input_size), mode="bicubic",
                                              align_corners=False, antialias=True).clamp(0, 1)
        mean = torch.tensor(_CLIP_MEAN, dtype=img.dtype).view(1, 3, 1, 1)
        std = torch.tensor(_CLIP_STD, dtype=img.dtype).view(1, 3, 1, 1)
        return ((img - mean) / std).to(self.device)

    def _embed(self, visual, x):
        """Patch + class tokens with positional embeddings resized to the input grid."""
        torch = self._m.torch
        t = visual.conv1(x)
        t = t.reshape(t.shape[0], t.shape[1], -1).permute(0, 2, 1)
        cls = visual.class_embedding.to(t.dtype).view(1, 1, -1).expand(t.shape[0], 1, -1)
        t = torch.cat([cls, t], dim=1)
        pos = visual.positional_embedding.to(t.dtype)
        g = self.input_size // self.patch
        if g != self._native_grid:
            n = self._native_grid
            grid = pos[1:].reshape(1, n, n, -1).permute(0, 3, 1, 2)
            grid = torch.nn.functional.interpolate(grid, size=(g, g), mode="bicubic", align_corners=False)
            pos = torch.cat([pos[:1], grid.permute(0, 2, 3, 1).reshape(g * g, -1)], dim=0)
        return visual.ln_pre(t + pos)


def _qq_attention(torch, attn, x):
    """ClearCLIP's self-self attention with the block's own weights: softmax(q q^T) v, no residual.

    Works for open_clip's ``Attention`` (fused ``in_proj_weight`` or separate q/k/v
    weights) and for ``nn.MultiheadAttention`` (older open_clip versions).
    """
    F = torch.nn.functional
    bias = attn.in_proj_bias
    bq, _, bv = bias.chunk(3) if bias is not None else (None, None, None)
    if getattr(attn, "in_proj_weight", None) is not None:
        wq, _, wv = attn.in_proj_weight.chunk(3, dim=0)
    elif getattr(attn, "q_proj_weight", None) is not None:
        wq, wv = attn.q_proj_weight, attn.v_proj_weight
    else:
        raise KeypointError(f"unsupported attention class {type(attn).__name__}: no q/v projection weights found")
    heads = attn.num_heads
    n, length, c = x.shape
    q = F.linear(x, wq, bq).reshape(n, length, heads, c // heads).transpose(1, 2)
    v = F.linear(x, wv, bv).reshape(n, length, heads, c // heads).transpose(1, 2)
    weights = torch.softmax(q @ q.transpose(-1, -2) * (c // heads) ** -0.5, dim=-1)
    out = (weights @ v).transpose(1, 2).reshape(n, length, c)
    return attn.out_proj(out)
