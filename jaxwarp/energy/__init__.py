"""The spatio-temporal mesh energy (Sec. "Spatial Energy Function", "Temporal Consistency")."""

from ._data import (
    Block,
    CompactFrame,
    FrameData,
    as_frame_data,
    bucket,
    compact,
    compact_frame,
    expand,
    face_weight,
    frame_data,
    region_centre,
    rows_bucket,
    stack_block,
    validate_boxes,
)
from ._lines import bilinear_weights, split_segments
from ._weights import (
    LENGTH_CELLS,
    accel_weight,
    anchor_weight,
    face_scale_weights,
    face_vertex_weights,
    length_unit,
    line_piece_weights,
    line_taper,
    piece_lengths,
    region_moments,
    temporal_weight,
)
from ._terms import (
    accel_residual,
    anchor_residual,
    boundary_residual,
    coherence_residual,
    edge_bending_residual,
    face_residual,
    line_residual,
    quad_corners,
    residuals,
    scale_residual,
    similarity_target,
    smoothness_residual,
    temporal_residual,
)
