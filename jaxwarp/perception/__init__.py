"""Perception: face tracking, subject segmentation and line tracking (the paper's Algorithm section).

``FaceTracker`` detects faces with CenterFace on key frames and carries them with Lucas-Kanade
flow in between; ``SubjectSegmenter`` runs MediaPipe's selfie segmentation (converted to ONNX)
and stabilises it with the previous frame; ``LineTracker`` finds LSD segments outside the face
regions, tracks their end points with forward-backward pyramidal LK and merges collinear
fragments into long lines with stable ids (``merge_fragments``, ``line_segments``).
``FaceBackfill`` follows each new face track back in time over frames held back (full mode).
``Perception`` runs the three on a stream, ``perceive`` on a whole clip. The ONNX models ship in
``jaxwarp/models``.
"""

from ._backfill import FaceBackfill
from ._faces import FaceDetector, box_iou, nms
from ._frames import as_rgb
from ._lines import LineTracker, split_outside
from ._merge import LineFit, fit_lines, line_segments, merge_fragments
from ._models import MODELS_DIR, ModelFileError, model_path, num_threads, session
from ._pipeline import Observation, Perception, enlarge_box, face_region, perceive
from ._segment import SEGMENTATION_MODELS, SubjectSegmenter
from ._track import FaceTrack, FaceTracker

__all__ = [
    "FaceTracker",
    "FaceBackfill",
    "SubjectSegmenter",
    "LineTracker",
    "LineFit",
    "fit_lines",
    "merge_fragments",
    "line_segments",
    "Perception",
    "perceive",
    "Observation",
    "FaceDetector",
    "FaceTrack",
    "ModelFileError",
    "MODELS_DIR",
    "SEGMENTATION_MODELS",
    "as_rgb",
    "box_iou",
    "enlarge_box",
    "face_region",
    "model_path",
    "nms",
    "num_threads",
    "session",
    "split_outside",
]
