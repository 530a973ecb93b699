"""One solver core (optimistix Gauss-Newton + a lineax PCG), one block driver, and the modes as
schedules of blocks over it.

`MeshSolver` is the streaming object every mode runs through (`push` frames, `finish`, each
frame comes out as an `Emitted`); `solve_meshes` is a loop over it.
"""

from ._cache import cache_dir, enable_compilation_cache
from ._core import (
    BlockSolution,
    HeldAfter,
    compile_count,
    held_after,
    held_after_residuals,
    identity_start,
    lower_solve_block,
    solve_block,
)
from ._driver import BlockDriver, BlockResult, Held, SlotAssigner, time_bucket
from ._fold import FOLD_MARGIN, corner_jacobians, prevent_folds, relax, unfold
from ._gaps import FaceRow, extrapolate, face_row, fill_frame
from ._modes import SolveResult, collect, solve_meshes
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
from ._schedule import (
    FULL_BLOCK,
    FULL_CYCLES,
    FULL_OVERLAP,
    FULL_WINDOW,
    Emitted,
    paper_similarity,
    stream_length,
)
from ._solver import MODES, MeshSolver, SolverStats, check_stride, check_window
