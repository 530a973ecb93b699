"""What the batch report says of a video, read off the `jaxwarp.Corrector`'s records: faces
seen, the mean mesh displacement on the faces, frames through; and the meshes, when asked."""

from __future__ import annotations

import os
from typing import Callable

import numpy as np

from ..pipeline import Observer

__all__ = ["Tally", "face_displacement", "save_meshes"]


def face_displacement(mesh: np.ndarray, grid: np.ndarray, faces) -> tuple[float, int]:
    """(sum, count) of |mesh - grid| sampled bilinearly at 5 x 5 points in each face box.

    `mesh` and `grid` are (rows, cols, 2): the output and input positions of the vertices of a
    uniform grid over the frame; `faces` are (track_id, x0, y0, x1, y1) boxes in pixels. The
    samples sit at the centres of a 5 x 5 split of the box.
    """
    rows, cols = grid.shape[:2]
    width, height = float(grid[0, -1, 0]), float(grid[-1, 0, 1])
    disp = np.asarray(mesh, np.float64) - grid
    total, count = 0.0, 0
    t = (np.arange(5) + 0.5) / 5
    for f in faces or ():
        x0, y0, x1, y1 = (float(v) for v in f[1:5])
        xs = np.clip(x0 + (x1 - x0) * t, 0, width)
        ys = np.clip(y0 + (y1 - y0) * t, 0, height)
        gx, gy = np.meshgrid(xs / width * (cols - 1), ys / height * (rows - 1))
        c0 = np.clip(np.floor(gx).astype(int), 0, cols - 2)
        r0 = np.clip(np.floor(gy).astype(int), 0, rows - 2)
        fx, fy = (gx - c0)[..., None], (gy - r0)[..., None]
        d = ((1 - fx) * (1 - fy) * disp[r0, c0] + fx * (1 - fy) * disp[r0, c0 + 1]
             + (1 - fx) * fy * disp[r0 + 1, c0] + fx * fy * disp[r0 + 1, c0 + 1])
        total += float(np.linalg.norm(d, axis=-1).sum())
        count += d.shape[0] * d.shape[1]
    return total, count


class Tally(Observer):
    """A Corrector observer that gathers the report's numbers from the frames it emits and calls
    `progress(done, total)` as frames go in and come out (each frame counts twice: pushed and
    emitted). With `keep_meshes` it keeps the emitted meshes (float32)."""

    def __init__(self, n_frames: int, progress: Callable[[int, int], None] | None = None, *,
                 keep_meshes: bool = False):
        self.total = 2 * max(int(n_frames), 0)
        self.progress = progress
        self.steps = 0
        self.tracks: set[int] = set()
        self.disp_sum, self.disp_n = 0.0, 0
        self.meshes: list | None = [] if keep_meshes else None
        self.grid = None

    def started(self, corrector) -> None:
        self.grid = np.asarray(corrector.grid, np.float64)

    def _step(self) -> None:
        self.steps += 1
        if self.progress is not None:
            self.progress(self.steps, max(self.total, self.steps))

    def pushed(self, index, frame, info, mask) -> None:
        self._step()

    def emitted(self, record) -> None:
        faces = record.info.faces
        self.tracks.update(int(f[0]) for f in faces)
        if faces:
            s, c = face_displacement(record.mesh, self.grid, faces)
            self.disp_sum += s
            self.disp_n += c
        if self.meshes is not None:
            self.meshes.append(np.asarray(record.mesh, np.float32))
        self._step()

    @property
    def mean_displacement(self) -> float:
        return self.disp_sum / self.disp_n if self.disp_n else 0.0


def save_meshes(path: str, meshes) -> str:
    """Save meshes (n, rows, cols, 2) as one float32 .npy, atomically (`atomic_file`)."""
    from ._files import atomic_file

    arr = np.asarray(meshes, np.float32) if len(meshes) else np.zeros((0, 0, 0, 2), np.float32)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with atomic_file(path, "wb") as fh:
        np.save(fh, arr)
    return path
