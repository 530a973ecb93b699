"""Diagnostics: overlays (mesh, face boxes with ids, face regions, tracked lines) and plots of each
face's similarity parameters (a, b, t_x, t_y) over time, as in the paper's figure on coherent
embedding.

All images are RGB uint8. `DebugWriter` is what `jaxwarp correct --debug DIR` uses: an observer of
the `jaxwarp.Corrector`, it sees every frame as it comes out, with the solver's similarities, and
writes

- `overlay_NNNNNN.png`: input with face regions, boxes and lines | output with the mesh drawn;
- `similarity.png`: a, b, t_x, t_y of every face track against the frame index;
- `similarity.csv` and `meshes.npz` (the meshes of the frames it drew, float32).
"""

from __future__ import annotations

import csv
import os
from typing import Iterable, Mapping, Sequence

import numpy as np

__all__ = [
    "track_color",
    "draw_mesh",
    "draw_faces",
    "draw_mask",
    "draw_lines",
    "label",
    "overlay_panel",
    "side_by_side",
    "comparison_pair",
    "SBS_GAP",
    "fit_similarity",
    "similarity_from_meshes",
    "plot_similarity",
    "DebugWriter",
]

# matplotlib's tab10, RGB.
_PALETTE = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
            (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)]
# Lines get their own bright palette so they never share a colour with a face box.
_LINE_PALETTE = [(0, 230, 118), (0, 188, 212), (255, 214, 0), (118, 255, 3), (0, 229, 255),
                 (255, 145, 0)]
_SHIFT = 4  # sub-pixel bits for cv2 drawing
_ONE = 1 << _SHIFT


def _cv2():
    import cv2

    return cv2


def track_color(track_id: int) -> tuple[int, int, int]:
    return _PALETTE[int(track_id) % len(_PALETTE)]


def _scale(image: np.ndarray) -> float:
    """A size factor so lines and text read the same at 240p and at 4K."""
    return max(0.5, min(image.shape[:2]) / 480.0)


def _pts(xy: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(xy, dtype=np.float64) * _ONE).astype(np.int32)


def draw_mesh(image: np.ndarray, mesh: np.ndarray, *, color=(255, 255, 0), every: int | None = None,
              thickness: int | None = None, points: bool = False,
              alpha: float = 1.0) -> np.ndarray:
    """Draw a mesh (rows, cols, 2) in output coordinates as polylines along its rows and columns.

    `every`: draw every k-th grid line (default: about 24 lines across the long side);
    `alpha` < 1 blends the lines over the picture so it stays readable under a dense mesh.
    """
    cv2 = _cv2()
    base = np.ascontiguousarray(image)
    out = base.copy()
    m = np.asarray(mesh, dtype=np.float64)
    rows, cols = m.shape[:2]
    if every is None:
        every = max(1, int(np.ceil((max(rows, cols) - 1) / 24)))
    t = thickness or max(1, int(round(_scale(out))))
    r_idx = sorted(set(range(0, rows, every)) | {rows - 1})
    c_idx = sorted(set(range(0, cols, every)) | {cols - 1})
    # Frame coordinates: continuous [0, W] -> cv2 pixel-centre coordinates (shift by -0.5).
    pm = m - 0.5
    polys = [_pts(pm[r, :, :]) for r in r_idx] + [_pts(pm[:, c, :]) for c in c_idx]
    cv2.polylines(out, polys, False, color, t, cv2.LINE_AA, _SHIFT)
    if points:
        for p in _pts(pm[::every, ::every].reshape(-1, 2)):
            cv2.circle(out, tuple(int(v) for v in p), 2 * _ONE, color, -1, cv2.LINE_AA, _SHIFT)
    if alpha < 1.0:
        out = cv2.addWeighted(out, float(alpha), base, 1.0 - float(alpha), 0.0)
    return out


def label(image: np.ndarray, text: str, org: tuple[float, float], *, color=(255, 255, 255),
          bg=(0, 0, 0), scale: float | None = None,
          span: tuple[int, int] | None = None) -> np.ndarray:
    """Text on a filled box, top-left at org (in place; returns the image).

    The box stays inside the image and inside the columns `span` = (x0, x1) (default: the whole
    width; a side-by-side passes its panel): the text is made smaller, and at the smallest size
    cut short, until it fits.
    """
    cv2 = _cv2()
    H, W = image.shape[:2]
    x0, x1 = span if span is not None else (0, W)
    room = max(1, x1 - x0 - 4)
    s = scale if scale is not None else 0.5 * _scale(image)
    th = max(1, int(round(s * 2)))
    (w, h), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, s, th)
    while w > room and (s > 0.3 or len(text) > 1):
        if s > 0.3:
            s, th = max(0.3, s * 0.85), 1
        else:
            text = text[:-2] + "." if len(text) > 2 else text[:1]
        (w, h), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, s, th)
    x, y = int(round(org[0])), int(round(org[1]))
    x = min(max(x0, x), max(x0, x1 - w - 4))
    y = min(max(0, y), max(0, H - h - base - 4))
    cv2.rectangle(image, (x, y), (x + w + 3, y + h + base + 3), bg, -1)  # corners inclusive
    cv2.putText(image, text, (x + 2, y + h + 2), cv2.FONT_HERSHEY_SIMPLEX, s, color, th,
                cv2.LINE_AA)
    return image


def draw_faces(image: np.ndarray, faces: Iterable[Sequence[float]] | None, *,
               thickness: int | None = None) -> np.ndarray:
    """Face boxes (track_id, x0, y0, x1, y1), coloured and labelled by track id."""
    cv2 = _cv2()
    out = np.ascontiguousarray(image).copy()
    t = thickness or max(1, int(round(2 * _scale(out))))
    for f in faces or ():
        tid, x0, y0, x1, y1 = f[:5]
        col = track_color(int(tid))
        cv2.rectangle(out, tuple(_pts((x0 - 0.5, y0 - 0.5))), tuple(_pts((x1 - 0.5, y1 - 0.5))),
                      col, t, cv2.LINE_AA, _SHIFT)
        s = 0.5 * _scale(out)
        th_text = cv2.getTextSize("id", cv2.FONT_HERSHEY_SIMPLEX, s, 1)[0][1]
        label(out, f"id {int(tid)}", (x0, y0 - th_text - 10), color=(255, 255, 255), bg=col)
    return out


def draw_mask(image: np.ndarray, mask: np.ndarray | None, *, color=(255, 0, 255),
              alpha: float = 0.35) -> np.ndarray:
    """Tint a boolean (or [0, 1]) region and outline it."""
    cv2 = _cv2()
    out = np.ascontiguousarray(image).copy()
    if mask is None:
        return out
    m = np.asarray(mask)
    if m.shape[:2] != out.shape[:2]:
        m = cv2.resize(m.astype(np.float32), (out.shape[1], out.shape[0]),
                       interpolation=cv2.INTER_LINEAR)
    mb = m > 0.5 if m.dtype != bool else m
    if not mb.any():
        return out
    tint = np.array(color, dtype=np.float32)
    sel = out[mb].astype(np.float32)
    out[mb] = np.clip((1 - alpha) * sel + alpha * tint, 0, 255).astype(np.uint8)
    contours, _ = cv2.findContours(mb.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(out, contours, -1, color, max(1, int(round(_scale(out)))), cv2.LINE_AA)
    return out


def draw_lines(image: np.ndarray, lines: np.ndarray | None, *, ids: Sequence[int] | None = None,
               thickness: int | None = None) -> np.ndarray:
    """Line segments (L, 4) as (x0, y0, x1, y1), coloured by id (or index) with end dots."""
    cv2 = _cv2()
    out = np.ascontiguousarray(image).copy()
    if lines is None:
        return out
    L = np.asarray(lines, dtype=np.float64).reshape(-1, 4)
    t = thickness or max(1, int(round(2 * _scale(out))))
    for k, (x0, y0, x1, y1) in enumerate(L):
        if not np.all(np.isfinite((x0, y0, x1, y1))):
            continue
        col = _LINE_PALETTE[int(ids[k] if ids is not None else k) % len(_LINE_PALETTE)]
        a, b = _pts((x0 - 0.5, y0 - 0.5)), _pts((x1 - 0.5, y1 - 0.5))
        cv2.line(out, tuple(a), tuple(b), col, t, cv2.LINE_AA, _SHIFT)
        for p in (a, b):
            cv2.circle(out, tuple(p), (t + 1) * _ONE, col, -1, cv2.LINE_AA, _SHIFT)
    return out


def side_by_side(left: np.ndarray, right: np.ndarray, *, gap: int = 0,
                 labels: tuple[str, str] | None = None, divider=(255, 255, 255)) -> np.ndarray:
    """Two frames of one size next to each other, `gap` px of `divider` colour between them,
    optionally labelled (each label inside its own panel)."""
    if left.shape != right.shape:
        raise ValueError(f"side_by_side needs equal shapes, got {left.shape} and {right.shape}")
    h, w = left.shape[:2]
    out = np.empty((h, 2 * w + gap, 3), dtype=np.uint8)
    out[:, w:w + gap] = divider
    out[:, :w] = left
    out[:, w + gap:] = right
    if labels:
        label(out, labels[0], (6, 6), span=(0, w))
        label(out, labels[1], (w + gap + 6, 6), span=(w + gap, 2 * w + gap))
    return out


SBS_GAP = 4  # the divider of `comparison_pair`, px (even: the video stays 4:2:0)


def comparison_pair(inp: np.ndarray, out: np.ndarray, method: str = "ours") -> np.ndarray:
    """Input | output with labels ("input", "jaxwarp" or the method) and a divider: the
    side-by-side of `jaxwarp correct --side-by-side` and of `jaxwarp demo`."""
    return side_by_side(inp, out, gap=SBS_GAP,
                        labels=("input", "jaxwarp" if method == "ours" else method))


def overlay_panel(inp: np.ndarray, out: np.ndarray, mesh: np.ndarray | None = None, *,
                  faces=None, mask=None, lines=None, index: int | None = None,
                  method: str | None = None) -> np.ndarray:
    """The debug image of one frame: input with regions, boxes and lines | output with the mesh."""
    left = draw_mask(inp, mask)
    left = draw_lines(left, lines)
    left = draw_faces(left, faces)
    right = out if mesh is None else draw_mesh(out, mesh, alpha=0.75)
    title = "input: face regions, boxes, lines"
    if index is not None:
        title = f"frame {index}  " + title
    return side_by_side(left, right, gap=4,
                        labels=(title, f"output ({method or 'ours'}): mesh"))


# --------------------------------------------------------------------------------------------
# Similarity parameters
# --------------------------------------------------------------------------------------------


def fit_similarity(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Least-squares (a, b, tx, ty) with dst ~ [[a, -b], [b, a]] src + t. Points (K, 2), K >= 2."""
    s = np.asarray(src, dtype=np.float64).reshape(-1, 2)
    d = np.asarray(dst, dtype=np.float64).reshape(-1, 2)
    if len(s) < 2:
        return np.full(4, np.nan)
    # Rows: [x, -y, 1, 0] -> dx ; [y, x, 0, 1] -> dy
    A = np.zeros((2 * len(s), 4))
    A[0::2, 0], A[0::2, 1], A[0::2, 2] = s[:, 0], -s[:, 1], 1.0
    A[1::2, 0], A[1::2, 1], A[1::2, 3] = s[:, 1], s[:, 0], 1.0
    rhs = d.reshape(-1)
    sol, *_ = np.linalg.lstsq(A, rhs, rcond=None)
    return sol


def similarity_from_meshes(meshes: np.ndarray | Sequence[np.ndarray],
                           faces_per_frame: Sequence[Iterable[Sequence[float]] | None],
                           grid: np.ndarray, stereo_meshes: np.ndarray | Sequence[np.ndarray],
                           ) -> dict[int, np.ndarray]:
    """Estimate each face's similarity S_k, t_k (Eq. face term) from finished meshes.

    For frame n and face k, fit (a, b, tx, ty) so that the mesh vertices v_i whose source grid
    position lies in the face box match S_k u_i + t_k, u_i the stereographic mesh vertices — the
    transform the face term relaxes the stereographic mesh by. Returns track id -> (N, 4), NaN
    where the face is absent. Used when the solver does not report the parameters (baselines,
    streaming modes).
    """
    n = len(meshes)
    g = np.asarray(grid, dtype=np.float64).reshape(-1, 2)
    st_all = np.asarray(stereo_meshes, dtype=np.float64)
    single = st_all.ndim == 3  # one stereographic mesh for every frame (fixed focal)
    out: dict[int, np.ndarray] = {}
    for i in range(n):
        m = np.asarray(meshes[i], dtype=np.float64).reshape(-1, 2)
        st = (st_all if single else st_all[i]).reshape(-1, 2)
        for f in faces_per_frame[i] or ():
            tid, x0, y0, x1, y1 = f[:5]
            sel = (g[:, 0] >= x0) & (g[:, 0] <= x1) & (g[:, 1] >= y0) & (g[:, 1] <= y1)
            if sel.sum() < 2:
                continue
            arr = out.setdefault(int(tid), np.full((n, 4), np.nan))
            arr[i] = fit_similarity(st[sel], m[sel])
    return out


def plot_similarity(similarity: Mapping[int, np.ndarray], path: str, *, fps: float | None = None,
                    title: str | None = None) -> str:
    """Plot a, b, t_x, t_y of every face track over time (2 x 2 panels), saved as PNG."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 6.5), dpi=110, layout="constrained")
    axes = fig.subplots(2, 2, sharex=True)
    names = [("a (scale cos)", 0), ("b (scale sin)", 1), ("$t_x$ (px)", 2), ("$t_y$ (px)", 3)]
    any_data = False
    for ax, (name, k) in zip(axes.ravel(), names):
        for tid in sorted(similarity):
            arr = np.asarray(similarity[tid], dtype=np.float64)
            if arr.ndim != 2 or arr.shape[1] < 4:
                continue
            x = np.arange(len(arr), dtype=np.float64)
            if fps:
                x = x / float(fps)
            y = arr[:, k]
            if np.isfinite(y).any():
                any_data = True
            ax.plot(x, y, color=np.array(track_color(tid)) / 255.0, lw=1.6, label=f"face {tid}")
        ax.set_title(name)
        ax.grid(True, alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time (s)" if fps else "frame")
    if similarity:
        axes[0, 0].legend(loc="best", fontsize=8)
    if not any_data:
        for ax in axes.ravel():
            ax.text(0.5, 0.5, "no faces", ha="center", va="center", transform=ax.transAxes,
                    color="0.5")
    fig.suptitle(title or "Similarity transform of each face over time (gaps: face absent)")
    tmp = path + ".partial.png"
    fig.savefig(tmp)
    os.replace(tmp, path)
    return path


# --------------------------------------------------------------------------------------------
# The --debug DIR writer
# --------------------------------------------------------------------------------------------


class DebugWriter:
    """Collects per-frame debug data while a video is processed and writes the files at the end.

    It is a `jaxwarp.Corrector` observer (`Corrector(observers=[DebugWriter(dir, every=30)])`):
    it keeps the subject mask of every `every`-th frame when the frame is perceived, draws that
    frame's overlay when it comes out, and at the end writes the similarity plot and CSV from the
    solver's own similarities (a fit of the meshes where the solver gave none: the global
    projections and the FIR-filtered baseline) and the meshes it drew. `add(index, inp, out,
    mesh, ...)` is the same for a caller without a Corrector. Nothing large is kept per frame.
    """

    def __init__(self, directory: str, *, every: int = 1, fps: float | None = None,
                 method: str = "ours", grid: np.ndarray | None = None):
        self.dir = os.fspath(directory)
        os.makedirs(self.dir, exist_ok=True)
        self.every = max(1, int(every))
        self.fps = fps
        self.method = method
        self.grid = grid
        self.faces: list[list] = []
        self._sim_rows: dict[int, dict[int, np.ndarray]] = {}  # fitted
        self._solver_rows: dict[int, dict[int, np.ndarray]] = {}  # as the solver gave them
        self._meshes: dict[int, np.ndarray] = {}
        self._masks: dict[int, tuple] = {}  # index -> packed mask, until the frame is drawn
        self.written: list[str] = []

    # -- as a Corrector observer ---------------------------------------------------------------
    def started(self, corrector) -> None:
        self.grid = corrector.grid

    def pushed(self, index, frame, info, mask) -> None:
        if index % self.every == 0 and mask is not None:
            m = np.asarray(mask, bool)
            self._masks[index] = (np.packbits(m), m.shape)

    def finishing(self, corrector) -> None:
        pass

    def emitted(self, record) -> None:
        info = record.info
        packed = self._masks.pop(record.index, None)
        mask = None
        if packed is not None:
            mask = np.unpackbits(packed[0])[: int(np.prod(packed[1]))].reshape(packed[1])
            mask = mask.astype(bool)
        self.add(record.index, info.source, record.frame, record.mesh, faces=info.faces,
                 mask=mask, lines=info.lines, similarity=info.similarity, focal=info.focal)

    def finished(self, stats) -> None:
        self.finish(n_frames=stats.frames_out)

    # -- frames --------------------------------------------------------------------------------
    def add(self, index: int, inp: np.ndarray | None, out: np.ndarray | None,
            mesh: np.ndarray | None = None, *, faces=None, mask=None, lines=None,
            stereo_mesh: np.ndarray | None = None, similarity: Mapping | None = None,
            focal: float | None = None) -> None:
        """One frame: `similarity` (track id -> (a, b, t_x, t_y)) is the solver's; without it
        the similarity is fitted to the mesh on the face boxes against `stereo_mesh` (or the
        stereographic mesh of `focal`)."""
        while len(self.faces) <= index:
            self.faces.append([])
        self.faces[index] = [tuple(float(v) for v in f[:5]) for f in (faces or ())]
        if similarity:
            for tid, row in similarity.items():
                self._solver_rows.setdefault(int(tid), {})[index] = np.asarray(row, np.float64)
        elif mesh is not None and self.grid is not None and faces:
            if stereo_mesh is None and focal is not None and inp is not None:
                from .projection import stereographic_mesh

                stereo_mesh = stereographic_mesh(self.grid, inp.shape[0], inp.shape[1], focal)
            if stereo_mesh is not None:
                sim = similarity_from_meshes([mesh], [faces], self.grid, [stereo_mesh])
                for tid, arr in sim.items():
                    self._sim_rows.setdefault(tid, {})[index] = arr[0]
        if index % self.every == 0 and inp is not None and out is not None:
            if mesh is not None:
                self._meshes[index] = np.asarray(mesh, dtype=np.float32)
            img = overlay_panel(inp, out, mesh, faces=faces, mask=mask, lines=lines, index=index,
                                method=self.method)
            p = os.path.join(self.dir, f"overlay_{index:06d}.png")
            _write_png(p, img)
            self.written.append(p)

    @staticmethod
    def _table(rows: dict[int, dict[int, np.ndarray]], n: int) -> dict[int, np.ndarray]:
        out = {}
        for tid, by_frame in rows.items():
            arr = np.full((n, 4), np.nan)
            for i, v in by_frame.items():
                if i < n:
                    arr[i] = v
            out[tid] = arr
        return out

    def similarity(self, n: int | None = None) -> dict[int, np.ndarray]:
        """The similarities so far: track id -> (n, 4), NaN where absent; the solver's where it
        gave them (then `solver_similarity` is True), else the fit."""
        n = n if n is not None else len(self.faces)
        return self._table(self._solver_rows if self.solver_similarity else self._sim_rows, n)

    @property
    def solver_similarity(self) -> bool:
        """Whether the similarities are the solver's own (not fitted to the meshes)."""
        return bool(self._solver_rows)

    def finish(self, similarity: Mapping[int, np.ndarray] | None = None,
               n_frames: int | None = None) -> list[str]:
        """Write the similarity plot/CSV (`similarity` if given, else the solver's, else the fit)
        and the meshes; returns the paths written."""
        n = n_frames if n_frames is not None else len(self.faces)
        sim = {int(k): np.asarray(v) for k, v in (similarity or {}).items()} or self.similarity(n)
        title = None
        if not similarity and not self.solver_similarity:
            title = ("Similarity of each face over time (least-squares fit of the mesh to the "
                     "stereographic mesh on the face box)")
        p = plot_similarity(sim, os.path.join(self.dir, "similarity.png"), fps=None, title=title)
        self.written.append(p)
        csv_path = os.path.join(self.dir, "similarity.csv")
        with open(csv_path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["frame", "track_id", "a", "b", "tx", "ty"])
            for tid in sorted(sim):
                for i, row in enumerate(sim[tid]):
                    if np.all(np.isfinite(row)):
                        w.writerow([i, tid] + [f"{v:.6g}" for v in row])
        self.written.append(csv_path)
        if self._meshes:
            idx = np.array(sorted(self._meshes))
            mp = os.path.join(self.dir, "meshes.npz")
            np.savez_compressed(mp, frame=idx, mesh=np.stack([self._meshes[i] for i in idx]),
                                grid=self.grid if self.grid is not None else np.zeros(0))
            self.written.append(mp)
        return self.written


def _write_png(path: str, rgb: np.ndarray) -> None:
    cv2 = _cv2()
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(rgb[..., ::-1]))
    if not ok:
        raise OSError(f"cannot encode {path}")
    with open(path, "wb") as fh:
        fh.write(buf.tobytes())
