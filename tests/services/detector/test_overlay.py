"""The overlay tints masks, outlines boxes and labels them, and leaves the rest of the picture alone."""

from __future__ import annotations

import numpy as np
import pytest

from sage.services.detector.core import DetectionResult, Detections2D
from sage.services.detector.lifting import DetectionNode
from sage.services.detector.overlay import overlay


def result_with_one_box() -> DetectionResult:
    masks = np.zeros((1, 60, 80), dtype=bool)
    masks[0, 20:40, 30:60] = True
    detections = Detections2D(
        boxes=np.array([[30, 20, 60, 40]], dtype=np.float32),
        scores=np.array([0.87], dtype=np.float32),
        masks=masks,
        labels=("chair",),
    )
    return DetectionResult(detections, (DetectionNode(1, np.zeros(3), 0.87, 600),))


def test_masks_are_tinted_and_far_pixels_untouched() -> None:
    rgb = np.full((60, 80, 3), 100, dtype=np.uint8)
    picture = overlay(rgb, result_with_one_box())
    assert picture.shape == rgb.shape and picture.dtype == np.uint8
    assert not np.array_equal(picture[30, 45], rgb[30, 45])
    np.testing.assert_array_equal(picture[55:, :10], rgb[55:, :10])
    np.testing.assert_array_equal(rgb, 100)  # the input is not modified


def test_an_empty_result_returns_the_image_unchanged() -> None:
    rgb = np.random.default_rng(0).integers(0, 256, (60, 80, 3), dtype=np.uint8)
    empty = DetectionResult(Detections2D.empty(60, 80, with_truth=False), ())
    np.testing.assert_array_equal(overlay(rgb, empty), rgb)


def test_mismatched_image_is_rejected() -> None:
    with pytest.raises(ValueError, match=r"masks are \(60, 80\) but the image is \(30, 40\)"):
        overlay(np.zeros((30, 40, 3), np.uint8), result_with_one_box())
    with pytest.raises(ValueError, match="rgb must be uint8 HxWx3"):
        overlay(np.zeros((60, 80), np.uint8), result_with_one_box())
