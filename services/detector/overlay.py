"""The detector's overlay picture: instance masks tinted, boxes outlined, label and confidence written.

It is for people (a dashboard, a search capture), so it favours legibility over fidelity; the adapter
encodes it as JPEG at a low rate.
"""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from .core import DetectionResult

MASK_ALPHA = 0.45
PALETTE = np.array(
    [
        (230, 25, 75),
        (60, 180, 75),
        (255, 225, 25),
        (0, 130, 200),
        (245, 130, 48),
        (145, 30, 180),
        (70, 240, 240),
        (240, 50, 230),
    ],
    dtype=np.float32,
)


def overlay(rgb: np.ndarray, result: DetectionResult) -> np.ndarray:
    """A uint8 HxWx3 copy of ``rgb`` annotated with ``result``'s masks, boxes, labels and confidences."""
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"rgb must be uint8 HxWx3, got {rgb.dtype} {rgb.shape}")
    detections = result.detections
    if detections.masks.shape[1:] != rgb.shape[:2]:
        raise ValueError(f"masks are {detections.masks.shape[1:]} but the image is {rgb.shape[:2]}")
    canvas = rgb.astype(np.float32)
    for k in range(len(detections)):
        colour = PALETTE[k % len(PALETTE)]
        mask = detections.masks[k]
        canvas[mask] = (1.0 - MASK_ALPHA) * canvas[mask] + MASK_ALPHA * colour
    image = Image.fromarray(canvas.round().astype(np.uint8))
    draw = ImageDraw.Draw(image)
    font = ImageFont.load_default()
    lifted = {node.instance_id for node in result.nodes}
    for k in range(len(detections)):
        colour_tuple = tuple(int(c) for c in PALETTE[k % len(PALETTE)])
        x0, y0, x1, y1 = (float(c) for c in detections.boxes[k])
        draw.rectangle((x0, y0, max(x0, x1 - 1), max(y0, y1 - 1)), outline=colour_tuple, width=2)
        marker = "" if (k + 1) in lifted else " (no 3D)"
        text = f"{detections.labels[k]} {detections.scores[k]:.2f}{marker}"
        left, top, right, bottom = draw.textbbox((x0, y0), text, font=font)
        text_y = y0 - (bottom - top) - 2 if y0 - (bottom - top) - 2 >= 0 else y0
        draw.rectangle((x0, text_y, x0 + (right - left) + 2, text_y + (bottom - top) + 2), fill=colour_tuple)
        draw.text((x0 + 1, text_y), text, fill=(0, 0, 0), font=font)
    return np.asarray(image)
