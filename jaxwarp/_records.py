"""What a `Corrector` takes and gives per frame (`FrameInput`, `FrameInfo`, `Corrected`), its
run's numbers (`CorrectorStats`), and what watches it (`Observer`, the `Progress` bar).
`jaxwarp.pipeline` re-exports them."""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from jaxtyping import Bool, Float, UInt8

if TYPE_CHECKING:
    from .pipeline import Corrector

__all__ = ["FrameInfo", "FrameInput", "Corrected", "CorrectorStats", "Observer", "Progress"]

Face = tuple[int, float, float, float, float]
Mesh = Float[np.ndarray, "R C 2"]


@dataclass
class FrameInfo:
    """What came with one frame: its inputs as used and what the solve reported.

    Attributes:
        index: the frame's position in the video (0, 1, ...).
        focal: its focal length in px.
        faces: the `(track_id, x0, y0, x1, y1)` boxes used (given or detected; clipped).
        lines: (L, 4) the line segments used (in full mode the compact record's float32 copy).
        similarity: track id -> (a, b, t_x, t_y), the face's similarity in the paper's convention
            (Eq. face_affine) as the solver found it; empty where the solver gave none (the
            global projections, the FIR-filtered meshes of `shih-fir`).
        error_px: the solve's estimated largest vertex error (NaN: no solve).
        iterations: the solve's CG iterations, None where the solver does not report them.
        converged: whether that solve met its tolerance.
        source: the frame that was corrected (None in full mode when the frames were not kept).
        meta: what the caller gave `push` (timestamps, the frame before undistortion, ...).
    """

    index: int
    focal: float
    faces: list[Face]
    lines: Float[np.ndarray, "L 4"]
    similarity: dict[int, Float[np.ndarray, "4"]] = field(default_factory=dict)
    error_px: float = float("nan")
    iterations: int | None = None
    converged: bool = True
    source: UInt8[np.ndarray, "H W 3"] | None = field(default=None, repr=False)
    meta: Any = None


class FrameInput(NamedTuple):
    """One frame for `Corrector.run`: what `Corrector.push` takes (`faces`, `mask`, `lines`:
    None is perceived; `meta` comes back in the frame's `FrameInfo`)."""

    frame: UInt8[np.ndarray, "H W 3"]
    focal: float
    faces: Any = None
    mask: Any = None
    lines: Any = None
    meta: Any = None


class _Prepared(NamedTuple):
    """A frame perceived and reduced to its energy data (`fd`; None for a global projection),
    ready for the solve."""

    frame: np.ndarray
    info: "FrameInfo"
    mask: np.ndarray | None
    fd: Any


class Corrected(NamedTuple):
    """One corrected frame: `frame` (H, W, 3) uint8 (None in full mode without the frames), the
    `mesh` (R, C, 2) it was rendered with (the output positions of `Corrector.grid`'s vertices,
    after the strength blend) and its `FrameInfo`."""

    index: int
    frame: UInt8[np.ndarray, "H W 3"] | None
    mesh: Mesh
    info: FrameInfo


@dataclass
class CorrectorStats:
    """The video so far: frames pushed and emitted, mesh solves, CG iterations (None where the
    solver does not report them), the largest estimated vertex error, whether every solve met
    its tolerance, the solves compiled for it, and the seconds spent in each stage (`seconds`:
    "perception" and within it "face detection", "face tracking", "segmentation" and "lines"
    (with full mode's face back-fill, face detection and tracking run before the perception
    stage and are not part of its seconds);
    "frame data", "solve", "render"; and with `Corrector.run` "decode" and "frames again", the
    time its threads spent drawing the frames from the caller's iterables)."""

    frames_in: int = 0
    frames_out: int = 0
    solves: int = 0
    iterations: int | None = None
    max_error_px: float = 0.0
    converged: bool = True
    compiles: int = 0
    seconds: dict[str, float] = field(default_factory=dict)


class Observer:
    """Watches a `Corrector`: override what you need. Called in order, in the caller's thread."""

    def started(self, corrector: "Corrector") -> None:
        """A video's first frame arrived: `corrector.size`, `config` and `grid` are set."""

    def pushed(self, index: int, frame: np.ndarray, info: FrameInfo,
               mask: Bool[np.ndarray, "H W"] | None) -> None:
        """Frame `index` was perceived (`mask`: its subject mask; None where none was used)."""

    def finishing(self, corrector: "Corrector") -> None:
        """`finish()` began (in full mode: the joint solve starts now)."""

    def emitted(self, record: Corrected) -> None:
        """A corrected frame left the pipeline."""

    def finished(self, stats: CorrectorStats) -> None:
        """Every frame is out."""


class Progress(Observer):
    """A tqdm progress bar on stderr: frames emitted; in full mode first the frames analysed, then
    the frames rendered."""

    def __init__(self, total: int | None = None, *, disable: bool = False):
        self.total, self.disable = total or None, disable
        self._bar = None
        self._full = False

    def started(self, corrector) -> None:
        self._full = corrector.needs_solve_first

    def _open(self, desc: str) -> None:
        from tqdm import tqdm

        self.close()
        self._bar = tqdm(total=self.total, desc=desc, unit="frame", disable=self.disable,
                         dynamic_ncols=True, leave=True, file=sys.stderr)

    def pushed(self, index, frame, info, mask) -> None:
        if self._full:
            if self._bar is None:
                self._open("analysing")
            self._bar.update(1)

    def finishing(self, corrector) -> None:
        if self._full:
            self.close()
            self.total = corrector.stats.frames_in

    def emitted(self, record) -> None:
        if self._bar is None:
            self._open("rendering" if self._full else "correcting")
        self._bar.update(1)

    def finished(self, stats) -> None:
        self.close()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
