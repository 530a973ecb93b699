"""One solver core (optimistix Gauss-Newton + a lineax PCG) and the modes built on it."""

from ._core import BlockSolution, compile_count, identity_start, lower_solve_block, solve_block
from ._normal import (
    FaceGeometry,
    Preconditioner,
    Stencil,
    face_rel,
    face_window,
    make_preconditioner,
    normal_mv,
    stencil,
)
from ._pcg import NormalPCG, pcg
from ._modes import (
    FULL_MARGIN,
    FULL_SEGMENT,
    MODES,
    Segment,
    SlotAssigner,
    SolveResult,
    StreamingSolver,
    check_stride,
    full_segments,
    solve_meshes,
    time_bucket,
)
