"""Presets: mesh size, energy weights and solver tolerances.

`paper` is the paper's Sec. "Mesh Optimization": lambda_l 64, lambda_c 4, lambda_t 16, lambda_f 4,
lambda_s 1, lambda_e 2, lambda_b 4 on a 33 x 25 mesh. `default` is ours (see `PRESETS`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Config", "make_config", "PRESETS"]


_WEIGHTS = ("face", "smooth", "edge", "boundary", "line", "coherence", "temporal", "scale",
            "accel", "anchor")


def _as_int(name: str, v) -> int:
    """v as an int (an integral float is accepted), or a ValueError naming the field."""
    if not isinstance(v, bool):
        if isinstance(v, (int, np.integer)):
            return int(v)
        if isinstance(v, (float, np.floating)) and math.isfinite(v) and v == int(v):
            return int(v)
    raise ValueError(f"Config.{name} must be an integer, got {v!r}")


@dataclass(frozen=True)
class Config:
    """Everything the solver needs besides the per-frame data. Hashable: a static jit argument.

    Attributes:
        height, width: frame size in pixels.
        rows, cols: vertices of the uniform source grid.
        face, smooth, edge, boundary: lambda_f, lambda_s, lambda_e, lambda_b of Eq. total_cost_photo.
        line, coherence, temporal: lambda_l, lambda_c, lambda_t of Eq. total_cost_video.
        scale: the weight of the face-scale term (a_k - 1)^2 inside Eq. face_term (paper: 1).
        face_expand: factor applied to detector boxes to get the face region (paper: 2).
        region_softness: 0 gives binary membership of a vertex in a face region (the paper's set
            of vertices); > 0 averages the region over each vertex's dual cell (smoother in time).
        tol_px: the solve stops when the preconditioned error estimate is below this, in px.
        max_iters: the most CG iterations per linear solve.
        normalise: weigh the face term per face, the temporal term per unit area and the line
            term per unit of line length (`jaxwarp.energy._weights`), so that the weights do not
            depend on the mesh density, the frame size or the face size (the paper: False).
        line_taper_inner, line_taper_outer: the line weight near each face, in units of the face
            region's radius from its centre (1 = the region's edge): none up to inner, all of
            it from outer on, a smooth ramp between (`energy.line_taper`; 0, 0: no taper).
        border: "exact" keeps the frame border fixed in the solve (x of the left and right
            columns, y of the top and bottom rows stay on the border: 0 px by construction);
            "soft" is the paper's Eq. boundary_cost with weight `boundary`.
        preconditioner: the CG preconditioner of the solve's vertex block: "h0" (the exact
            inverse of its line- and face-free part) or "mg" (a multigrid V-cycle with the lines
            and faces in it: fewer iterations, and faster in wall time on the default preset's
            stiff weights; bench/solve.py).
        accel: lambda_a of the second-difference (acceleration) term
            lambda_a sum_n ||v^(n) - 2 v^(n-1) + v^(n-2)||^2 (ours, not the paper's:
            `energy.accel_residual`), normalised per unit area like lambda_t. 0 (here and in
            the paper preset) leaves the energy the paper's; the default preset sets 2048.
        anchor: lambda_0 of the anchor term lambda_0 sum_i ||v_i - p_i||^2 (ours, not the
            paper's: `energy.anchor_residual`), a weak pull of every vertex toward its input
            position. The paper's terms leave a slow global shear of the mesh almost free (the
            smoothness term's softest mode costs about 4 (pi / cells)^2 per vertex), so a block
            of a few frames settles elsewhere on it than the whole clip's solve: sequential
            mode drifted 10 px from full mode and then folded quads at the border. 0 (the paper
            preset) leaves the energy the paper's.
        tail: window and sequential modes (ours): the frames after the lookahead that each
            solve predicts, from its last frames with every face moved on at constant velocity
            (`solve.extrapolate`). A stream cannot see past frame n + K, and a block that ends
            there leaves its last frames free to go where their own data puts them, so each
            newly arrived frame moves the emitted one (wobble), and a face walking toward a
            corner is corrected late. The tail stands for the frames to come: a terminal cost
            (bench/RESULTS.md section 1). It costs solve time, not latency: frame n is still
            emitted once frame n + K arrives. 0 (here and in the paper preset): no tail; the
            default preset sets 4.
    """

    height: int
    width: int
    rows: int
    cols: int
    face: float
    smooth: float
    edge: float
    boundary: float
    line: float
    coherence: float
    temporal: float
    scale: float = 1.0
    face_expand: float = 2.0
    region_softness: float = 1.0
    tol_px: float = 5e-3
    max_iters: int = 400
    normalise: bool = False
    line_taper_inner: float = 0.0
    line_taper_outer: float = 0.0
    border: str = "exact"
    preconditioner: str = "h0"
    accel: float = 0.0
    anchor: float = 0.0
    tail: int = 0

    def __post_init__(self):
        # every check names its field: a Config built by hand is checked like make_config's
        for name in ("height", "width", "rows", "cols", "max_iters", "tail"):
            object.__setattr__(self, name, _as_int(name, getattr(self, name)))
        for name in _WEIGHTS + ("face_expand", "region_softness", "tol_px"):
            v = getattr(self, name)
            try:
                f = float(v)
            except (TypeError, ValueError):
                f = math.nan
            if isinstance(v, bool) or not math.isfinite(f):
                what = f"weight {name}" if name in _WEIGHTS else f"Config.{name}"
                raise ValueError(f"{what} must be a finite number, got {v!r} (Config.{name})")
            object.__setattr__(self, name, f)
        if self.height < 2 or self.width < 2:
            raise ValueError(f"frame size must be at least 2x2, got {self.width}x{self.height} "
                             f"(Config.width x Config.height)")
        if self.rows < 2 or self.cols < 2:
            raise ValueError(f"mesh must be at least 2x2, got {self.cols}x{self.rows} "
                             f"(Config.cols x Config.rows)")
        for name in _WEIGHTS + ("region_softness",):
            if getattr(self, name) < 0:
                raise ValueError(f"weight {name} must be finite and >= 0, got "
                                 f"{getattr(self, name)!r} (Config.{name})")
        if self.boundary <= 0:
            raise ValueError("boundary weight must be > 0 (it fixes the mesh in the frame), got "
                             f"{self.boundary!r} (Config.boundary)")
        if self.face_expand <= 0:
            raise ValueError(f"Config.face_expand must be > 0, got {self.face_expand!r}")
        if self.tol_px <= 0:
            raise ValueError(f"Config.tol_px must be a finite number of px > 0, got "
                             f"{self.tol_px!r}")
        if self.tail < 0:
            raise ValueError(f"Config.tail must be an integer >= 0, got {self.tail!r}")
        if self.max_iters <= 0:
            raise ValueError(f"Config.max_iters must be an integer > 0, got {self.max_iters!r}")
        for name in ("line_taper_inner", "line_taper_outer"):
            v = getattr(self, name)
            try:
                f = float(v)
            except (TypeError, ValueError):
                f = math.nan
            if isinstance(v, bool) or not (math.isfinite(f) and f >= 0):
                raise ValueError(f"Config.{name} must be a finite number >= 0, got {v!r}")
            object.__setattr__(self, name, f)

    @property
    def cell(self) -> tuple[float, float]:
        """The source grid spacing (hx, hy) in pixels."""
        return self.width / (self.cols - 1), self.height / (self.rows - 1)

    def replace(self, **changes) -> "Config":
        return dataclasses.replace(self, **changes)


_PAPER = dict(
    face=4.0, smooth=1.0, edge=2.0, boundary=4.0, line=64.0, coherence=4.0, temporal=16.0,
    scale=1.0, region_softness=0.0, border="soft", accel=0.0,
)

# Ours. The weights are normalised (`normalise`): the face term per unit area of each face
# region, the temporal term per unit area, the line term per unit of line length, all in units of
# u = max(H, W) / 64 px, so that one preset holds from 640x480 to 4K on a mesh of 64 cells across
# the long side (65 x 49 at 4:3). The line weight tapers near each face (`line_taper_inner`,
# `line_taper_outer`, in units of the face region's radius): no line weight within the region,
# the full weight from 4.25 radii on, so that lines beside a face bend gently instead of holding
# it back. lambda_b is large: the frame border stays on the border.
#
# face, line, temporal, coherence and the taper radii were tuned by bench/tune.py on the training
# set of the scene suite only (8 scenes x 32 frames, 640x480, 90-120 deg, 1-5 heads, true inputs,
# full mode): its score is the mean face error plus a steep penalty for far-line bend p95 above
# 0.10 px, beside-face bend p95 above 0.6 px and wobble p99 above 0.06 px. On that suite the
# lines far from the faces are what limits the correction: the search gave up face correction
# (0.16 -> 0.39 face error) to bring far-line bend p95 from 0.28 to 0.13 px. Settings with
# stiffer lines stop converging on some scenes in 400 CG iterations. The held-out set is reported
# by bench/quality.py (bench/RESULTS.md section 1).
_DEFAULT = dict(
    face=128.0, smooth=1.0, edge=2.0, boundary=1024.0, line=23170.4, coherence=22.627,
    temporal=90.51, accel=2048.0, anchor=0.05, scale=1e-3, region_softness=1.0, normalise=True,
    line_taper_inner=1.0, line_taper_outer=4.25, preconditioner="mg", max_iters=800, tail=4,
)
# The streaming tail (`Config.tail`): sequential K = 8 on the training set, 32 frames, true
# inputs: face error 0.240 -> 0.229, wobble p99 0.105 -> 0.096 px, far-line bend 0.128 -> 0.128
# px with tail 4 (tail 8: 0.228, 0.095, 0.136; copies of the last frame without the faces moved
# on, tail 4: 0.238, 0.102). It makes each streaming block K + 1 + 4 frames long.
# The anchor term (ours, `Config.anchor`) and the local relaxation of folds (`solve.relax`): the
# paper's terms leave a slow global shear of the mesh nearly free, so sequential mode's short
# blocks settled up to 10 px away from the whole clip's solve on training scene 2 and then folded
# quads at the border (the frame scaled toward the grid: 2.39 px wobble p99 on that scene).
# lambda_0 = 0.05 per unit area cut that difference to 3.8 px and the training set's
# sequential wobble from 0.395 to 0.105 px; it costs face correction, which face 128 (from 96)
# more than gives back: training, full / sequential K = 8, face error 0.249 / 0.267 -> 0.226 /
# 0.240, wobble 0.059 / 0.395 -> 0.055 / 0.105 px, far-line bend 0.140 / 0.118 -> 0.142 / 0.128
# px (`python -m bench.tune --frames 32 --rounds 0 --modes full,sequential --grid anchor=...
# --grid face=...`, bench/results/tune_anchor.md; bench/RESULTS.md section 1).
# Tuned on the training scenes only (bench/tune.py grids, bench/results/tune.md). The
# second-difference term (accel, ours) holds the wobble that the first-difference term held
# before at a smaller cost to moving faces, so the face weight could rise from 32 to 96 and
# the first-difference weight fall from 181 to 91. The multigrid preconditioner holds the stiff
# line term: at the previous weights it took 66-81 CG iterations on held-out scenes at 640x480
# where H0 took 319-404, and at 1920x1080 it converged where H0 stopped at 400 with a 172 px
# error left. max_iters 800 leaves room on harder scenes (bench/RESULTS.md section 2).

PRESETS = {"paper": _PAPER, "default": _DEFAULT}
TOL_PX_640 = 5e-3  # the default preset's tol_px up to 640 px on the long side (`make_config`)


def _default_mesh(height: int, width: int, preset: str) -> tuple[int, int]:
    if preset == "paper":
        return 25, 33
    # 64 cells across the long side, square cells.
    long_side = max(height, width)
    cells = 64
    h = long_side / cells
    rows = max(2, int(round(height / h)) + 1)
    cols = max(2, int(round(width / h)) + 1)
    return rows, cols


def make_config(preset: str = "default", *, height: int, width: int, **overrides) -> Config:
    """Resolve a preset for a frame size, with single weights or the mesh size overridden.

    Overrides use the `Config` field names: e.g. `make_config("paper", height=480, width=640,
    face=8.0, rows=49, cols=65)`.
    """
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose one of {sorted(PRESETS)}")
    height, width = _as_int("height", height), _as_int("width", width)
    if height < 2 or width < 2:
        raise ValueError(f"frame size must be at least 2x2, got {width}x{height}")
    values = dict(PRESETS[preset])
    rows, cols = _default_mesh(height, width, preset)
    values.update(rows=rows, cols=cols)
    if preset == "default":
        # the displacements grow with the frame: so does the tolerance above 640 px (a fixed
        # 0.005 px is out of float32 CG's reach in 400 iterations at 1080p and 4K)
        values.update(tol_px=TOL_PX_640 * max(1.0, max(height, width) / 640.0))
    fields = {f.name for f in dataclasses.fields(Config)} - {"height", "width"}
    unknown = set(overrides) - fields
    if unknown:
        raise ValueError(f"unknown option(s) {sorted(unknown)}; valid: {sorted(fields)}")
    values.update(overrides)
    return Config(height=height, width=width, **values)  # Config checks every field
