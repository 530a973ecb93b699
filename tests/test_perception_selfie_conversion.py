"""The converted selfie-segmentation ONNX models reproduce MediaPipe's TFLite originals.

The reference outputs in tests/data were made by MediaPipe 0.10.21 itself
(tests/data/make_selfie_reference.py) on images derived from skimage's astronaut portrait.
"""

from pathlib import Path

import numpy as np
import pytest

from jaxwarp.perception import SubjectSegmenter, session

REF = np.load(Path(__file__).parent / "data" / "selfie_segmentation_reference.npz")


@pytest.mark.parametrize(
    "model, key",
    [("selfie_segmentation.onnx", "square"), ("selfie_segmentation_landscape.onnx", "landscape")],
)
def test_network_output_matches_mediapipe(model, key):
    x = REF[f"{key}_input"].astype(np.float32)[None] / 255.0
    y = session(model).run(None, {"input_1": x})[0][0, :, :, 0]
    ref = REF[f"{key}_output"].astype(np.float32)
    assert y.shape == ref.shape
    assert np.abs(y - ref).max() < 2e-3  # float16 storage of the reference
    assert 0.2 < ref.mean() < 0.8  # the image really contains a person


@pytest.mark.parametrize("model, key", [("square", "astronaut_output"), ("landscape", "astronaut_landscape_output")])
def test_full_frame_probability_matches_mediapipe_pipeline(model, key):
    from skimage import data

    img = data.astronaut()
    seg = SubjectSegmenter(model=model, mediapipe_resize=True, min_weight=1.0, max_crops=0)
    mask = seg.update(img)
    ref = REF[key] > 127
    iou = (mask & ref).sum() / (mask | ref).sum()
    assert iou > 0.99
