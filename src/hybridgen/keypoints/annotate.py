"""Numbered keypoint labels drawn on the scene image: the picture the constraint prompt sends.

Each keypoint gets a white box with a black outline and its index in red centred on its
pixel, as in ReKep, so the VLM can read the numbers that its constraint code refers to.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import KeypointError
from .binding import KeypointSet


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1 has a fixed-size bitmap default font
        return ImageFont.load_default()


def annotate(rgb: np.ndarray, kps: KeypointSet, font_size: int | None = None) -> np.ndarray:
    """Copy of ``rgb`` (HxWx3 uint8) with a white numbered box per keypoint."""
    from PIL import Image, ImageDraw

    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise KeypointError(f"annotate expects an HxWx3 uint8 image, got {rgb.shape} {rgb.dtype}")
    h, w = rgb.shape[:2]
    img = Image.fromarray(rgb)
    draw = ImageDraw.Draw(img)
    font = _font(font_size or max(9, min(h, w) // 22))
    for k in kps.detections:
        text = str(k.keypoint.index)
        left, top, right, bottom = draw.textbbox((0, 0), text, font=font)
        tw, th = right - left, bottom - top
        pad = max(2, th // 4)
        u = int(np.clip(k.pixel[0], tw // 2 + pad, w - 1 - tw // 2 - pad))
        v = int(np.clip(k.pixel[1], th // 2 + pad, h - 1 - th // 2 - pad))
        box = (u - tw // 2 - pad, v - th // 2 - pad, u + (tw + 1) // 2 + pad, v + (th + 1) // 2 + pad)
        draw.rectangle(box, fill=(255, 255, 255), outline=(0, 0, 0))
        draw.text((box[0] + pad - left, box[1] + pad - top), text, fill=(255, 0, 0), font=font)
    return np.asarray(img)


def save_png(image: np.ndarray, path: str | Path) -> Path:
    """Write an HxWx3 uint8 image as PNG, creating the parent folder."""
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.asarray(image, dtype=np.uint8)).save(path, format="PNG")
    return path


def heatmap_image(heatmap: np.ndarray) -> np.ndarray:
    """Greyscale-to-RGB rendering of a heatmap, min-max normalised (for figures and debugging)."""
    hm = np.asarray(heatmap, float)
    span = hm.max() - hm.min()
    g = ((hm - hm.min()) / span * 255).astype(np.uint8) if span > 0 else np.zeros(hm.shape, np.uint8)
    return np.stack([g, g, g], axis=-1)
