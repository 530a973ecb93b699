"""One solver core (optimistix Gauss-Newton + a lineax PCG) and the modes built on it."""

from ._core import BlockSolution, identity_start, solve_block
from ._normal import Preconditioner, face_rel, make_preconditioner, normal_mv
from ._pcg import NormalPCG, pcg
from ._modes import (
    FULL_MARGIN,
    FULL_SEGMENT,
    MODES,
    Segment,
    SlotAssigner,
    SolveResult,
    StreamingSolver,
    full_segments,
    solve_meshes,
    time_bucket,
)
