"""Quality metrics computed from meshes (pure numpy).

- face error: the RMS of a head's landmarks after the warp against their stereographic image, after
  the best 2-D similarity, in units of the head's image radius, as a ratio to the same for the
  unwarped (perspective) input. 1 = no correction, 0 = perfect. Only the landmarks inside the
  frame count (the frame's edge cuts a head off; what lies beyond is never seen).
- line bend (far): for wall lines farther than `margin` (2) head radii from every head, the largest
  distance of the warped line from its best-fit (total least squares) straight line, px; p95 over
  lines and frames.
- line bend beside faces: the same on the parts of wall lines between 1.25 and 2 head radii from
  the nearest head (`beside_line_bend`), where a corrected face and a straight line meet.
- wobble: the norm of the second time difference of every vertex, px; p99.
- border: the largest distance of the mesh border from the frame border, px.

Meshes follow `jaxwarp.render`: (N, rows, cols, 2) output positions of the uniform source grid.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .render import warp_points

__all__ = [
    "similarity_residual",
    "face_error",
    "line_bend",
    "beside_line_bend",
    "BESIDE_BAND",
    "line_deviation",
    "wobble",
    "border_error",
    "split_face_error",
    "evaluate",
]


def _as_meshes(meshes: np.ndarray) -> np.ndarray:
    m = np.asarray(meshes, dtype=np.float64)
    if m.ndim == 3:
        m = m[None]
    if m.ndim != 4 or m.shape[-1] != 2:
        raise ValueError(f"meshes must be (N, rows, cols, 2), got shape {np.shape(meshes)}")
    return m


def similarity_residual(src: np.ndarray, dst: np.ndarray, weights: np.ndarray | None = None
                        ) -> np.ndarray:
    """RMS residual of the least-squares 2-D similarity (rotation, scale, translation) src -> dst.

    With points as complex numbers z (src) and w (dst), centred z', w' (weighted means): the best
    map is w = a z + b with a = sum(c conj(z') w') / sum(c |z'|^2) (no reflection), and the result
    is sqrt(sum c |w' - a z'|^2 / sum c). src, dst are (..., P, 2), weights c (..., P) (default
    all 1; 0 leaves a point out); returns (...), NaN where all weights are 0. Degenerate src (all
    points equal) gives the RMS of w' (only the translation fits).
    """
    z = np.asarray(src, dtype=np.float64)
    w = np.asarray(dst, dtype=np.float64)
    zc = z[..., 0] + 1j * z[..., 1]
    wc = w[..., 0] + 1j * w[..., 1]
    c = np.ones(zc.shape) if weights is None else np.broadcast_to(
        np.asarray(weights, dtype=np.float64), zc.shape)
    total = np.sum(c, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        safe = np.where(total > 0, total, 1.0)
        zc = zc - np.sum(c * zc, axis=-1, keepdims=True) / safe
        wc = wc - np.sum(c * wc, axis=-1, keepdims=True) / safe
        den = np.sum(c * np.abs(zc) ** 2, axis=-1, keepdims=True)
        num = np.sum(c * np.conj(zc) * wc, axis=-1, keepdims=True)
        a = np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)
        res = wc - a * zc
        out = np.sqrt(np.sum(c * np.abs(res) ** 2, axis=-1) / safe[..., 0])
    return np.where(total[..., 0] > 0, out, np.nan)


def face_error(
    meshes: np.ndarray,
    height: int,
    width: int,
    landmarks: np.ndarray,
    stereo_landmarks: np.ndarray,
    radius: np.ndarray,
    visible: np.ndarray,
    *,
    min_landmarks: int = 6,
) -> dict[str, Any]:
    """Face error per head-frame and as a ratio to the unwarped input.

    landmarks, stereo_landmarks: (N, K, P, 2) perspective image points of each head's landmarks and
    their stereographic image; radius: (N, K) the head's image radius, px; visible: (N, K) bool.
    Only landmarks inside [0, W] x [0, H] count, and a head-frame with fewer than
    `min_landmarks` of them in the frame counts as not visible. With
    e(X) = similarity_residual(X, stereo, in frame) / radius:
      warped[n, k] = e(F_n(landmarks[n, k])), perspective[n, k] = e(landmarks[n, k]) (NaN where not
      visible), per_head_frame = warped / perspective,
      ratio = sum(warped) / sum(perspective) over visible head-frames (1 = no correction, 0 =
      perfect), per_frame[n] = the same ratio over frame n's visible heads (NaN if none).
    """
    m = _as_meshes(meshes)
    lm = np.asarray(landmarks, dtype=np.float64)
    st = np.asarray(stereo_landmarks, dtype=np.float64)
    if lm.ndim != 4 or lm.shape != st.shape or lm.shape[-1] != 2:
        raise ValueError(f"landmarks must be (N, K, P, 2) like stereo_landmarks, got {lm.shape}, {st.shape}")
    n_frames, n_heads = lm.shape[:2]
    if m.shape[0] == 1 and n_frames > 1:
        m = np.broadcast_to(m, (n_frames,) + m.shape[1:])
    if m.shape[0] != n_frames:
        raise ValueError(f"{m.shape[0]} meshes for {n_frames} frames of landmarks")
    rad = np.broadcast_to(np.asarray(radius, dtype=np.float64), (n_frames, n_heads))
    inside = ((lm[..., 0] >= 0) & (lm[..., 0] <= width) & (lm[..., 1] >= 0)
              & (lm[..., 1] <= height))
    vis = np.broadcast_to(np.asarray(visible, dtype=bool), (n_frames, n_heads))
    vis = vis & (inside.sum(axis=-1) >= min_landmarks)
    warped_pts = np.stack([warp_points(m[n], height, width, lm[n]) for n in range(n_frames)]) if n_frames else lm
    with np.errstate(invalid="ignore", divide="ignore"):
        e_warp = np.where(vis, similarity_residual(warped_pts, st, inside) / rad, np.nan)
        e_persp = np.where(vis, similarity_residual(lm, st, inside) / rad, np.nan)
        per_head_frame = e_warp / e_persp
        num = np.nansum(e_warp, axis=1)
        den = np.nansum(e_persp, axis=1)
        per_frame = np.where(vis.any(axis=1), num / den, np.nan)
        ratio = float(np.nansum(e_warp) / np.nansum(e_persp)) if vis.any() else float("nan")
    return {
        "ratio": ratio,
        "per_frame": per_frame,
        "per_head_frame": per_head_frame,
        "warped": e_warp,
        "perspective": e_persp,
    }


def line_deviation(points: np.ndarray) -> float:
    """Largest distance of points (S, 2) from their total-least-squares line, px.

    The line passes through the centroid c along the principal axis of the scatter; with n the unit
    normal (the covariance's smallest eigenvector) the result is max |(p - c) . n|.
    """
    p = np.asarray(points, dtype=np.float64)
    if len(p) < 3:
        return 0.0
    d = p - p.mean(axis=0)
    _, vecs = np.linalg.eigh(d.T @ d)
    return float(np.max(np.abs(d @ vecs[:, 0])))


def _runs(keep: np.ndarray) -> list[slice]:
    """Maximal runs of consecutive True entries, as slices."""
    k = np.concatenate([[False], keep, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(k))
    return [slice(a, b) for a, b in zip(edges[::2], edges[1::2])]


BESIDE_BAND = (1.25, 2.0)  # head radii: the band of `beside_line_bend`


def line_bend(
    meshes: np.ndarray,
    height: int,
    width: int,
    lines_points: Sequence[Sequence[np.ndarray]] | np.ndarray,
    head_centres: np.ndarray | None = None,
    head_radii: np.ndarray | None = None,
    *,
    margin: float = 2.0,
    band: tuple[float, float] | None = None,
    min_length: float = 20.0,
    min_points: int = 5,
) -> dict[str, Any]:
    """Bend of warped wall lines away from heads: the line_deviation of each warped line, px.

    lines_points[n][l] is (S, 2): source points sampled densely (about 1 px apart) along wall line
    l in frame n, in order. Samples outside [0, W] x [0, H] are dropped, and so are, with
    d = min_k |p - c_k| / r_k the distance to the nearest head in head radii (head_centres
    (N, K, 2), head_radii (N, K); NaN centres ignored), samples with d <= margin, or with `band`
    = (lo, hi) those outside lo <= d <= hi. Each remaining run of consecutive samples at least
    `min_length` px long (end to end) and of at least `min_points` samples counts as one line.
    Returns p95, max, mean of the deviations over all lines and frames (NaN when none), `values`
    with their `frames`, and `per_frame` (the max per frame, NaN where none).
    """
    m = _as_meshes(meshes)
    n_frames = len(lines_points)
    if m.shape[0] == 1 and n_frames > 1:
        m = np.broadcast_to(m, (n_frames,) + m.shape[1:])
    if m.shape[0] != n_frames:
        raise ValueError(f"{m.shape[0]} meshes for {n_frames} frames of lines")
    values: list[float] = []
    frames: list[int] = []
    for n in range(n_frames):
        if head_centres is not None and head_radii is not None:
            hc = np.asarray(head_centres[n], dtype=np.float64).reshape(-1, 2)
            hr = np.asarray(head_radii[n], dtype=np.float64).reshape(-1)
            ok = np.all(np.isfinite(hc), axis=-1) & np.isfinite(hr)
            hc, hr = hc[ok], hr[ok]
        else:
            hc, hr = np.zeros((0, 2)), np.zeros(0)
        for pts in lines_points[n]:
            p = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
            keep = (p[:, 0] >= 0) & (p[:, 0] <= width) & (p[:, 1] >= 0) & (p[:, 1] <= height)
            if len(hc):
                d = np.min(np.linalg.norm(p[:, None, :] - hc[None], axis=-1) / hr[None], axis=1)
                keep &= (d >= band[0]) & (d <= band[1]) if band is not None else d > margin
            elif band is not None:
                keep[:] = False
            for run in _runs(keep):
                q = p[run]
                if len(q) < min_points or np.linalg.norm(q[-1] - q[0]) < min_length:
                    continue
                values.append(line_deviation(warp_points(m[n], height, width, q)))
                frames.append(n)
    v = np.asarray(values, dtype=np.float64)
    f = np.asarray(frames, dtype=np.intp)
    per_frame = np.full(n_frames, np.nan)
    for n in np.unique(f):
        per_frame[n] = v[f == n].max()
    empty = v.size == 0
    return {
        "p95": float("nan") if empty else float(np.percentile(v, 95)),
        "max": float("nan") if empty else float(v.max()),
        "mean": float("nan") if empty else float(v.mean()),
        "count": int(v.size),
        "values": v,
        "frames": f,
        "per_frame": per_frame,
    }


def beside_line_bend(
    meshes: np.ndarray,
    height: int,
    width: int,
    lines_points: Sequence[Sequence[np.ndarray]] | np.ndarray,
    head_centres: np.ndarray,
    head_radii: np.ndarray,
    *,
    band: tuple[float, float] = BESIDE_BAND,
    min_length: float = 10.0,
    min_points: int = 5,
) -> dict[str, Any]:
    """Line bend beside faces: `line_bend` on the parts of the lines from band[0] to band[1]
    (1.25 to 2) head radii from the nearest head, runs of at least `min_length` (10) px."""
    return line_bend(meshes, height, width, lines_points, head_centres, head_radii, band=band,
                     min_length=min_length, min_points=min_points)


def wobble(meshes: np.ndarray) -> dict[str, Any]:
    """Temporal wobble: |m[t+1] - 2 m[t] + m[t-1]| for every vertex and t = 1 .. N-2, px.

    Returns p99 and max over all vertices and frames (NaN for fewer than 3 frames) and `per_frame`
    (N-2,), the max over vertices for each interior frame t.
    """
    m = _as_meshes(meshes)
    if m.shape[0] < 3:
        return {"p99": float("nan"), "max": float("nan"), "per_frame": np.zeros(0)}
    acc = np.linalg.norm(m[2:] - 2.0 * m[1:-1] + m[:-2], axis=-1)
    return {
        "p99": float(np.percentile(acc, 99)),
        "max": float(acc.max()),
        "per_frame": acc.reshape(acc.shape[0], -1).max(axis=1),
    }


def border_error(meshes: np.ndarray, height: int, width: int) -> dict[str, Any]:
    """Largest distance of the mesh border from the frame border, px.

    Per side, the distance from that side's line: |x| for the left column, |x - W| for the right,
    |y| for the top row, |y - H| for the bottom (the border curve is linear between vertices, so
    vertices attain the maximum). Returns the max over frames and `per_frame` (N,).
    """
    m = _as_meshes(meshes)
    per_side = [
        np.abs(m[:, :, 0, 0]),
        np.abs(m[:, :, -1, 0] - width),
        np.abs(m[:, 0, :, 1]),
        np.abs(m[:, -1, :, 1] - height),
    ]
    per_frame = np.max(np.stack([s.max(axis=1) for s in per_side]), axis=0)
    return {"max": float(per_frame.max()), "per_frame": per_frame}


def split_face_error(fe: dict[str, Any], dropped: np.ndarray) -> tuple[float, float]:
    """The face-error ratio (as in `face_error`) over the head-frames in `dropped` (N, K) bool and
    over the other visible ones: (dropped, rest), NaN where there are none."""
    w, p = fe["warped"], fe["perspective"]
    sel = np.asarray(dropped, bool) & np.isfinite(w)
    rest = ~np.asarray(dropped, bool) & np.isfinite(w)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = [float(np.sum(w[s]) / np.sum(p[s])) if s.any() else float("nan")
                 for s in (sel, rest)]
    return ratio[0], ratio[1]


def evaluate(meshes: np.ndarray, scene: Any, *, margin: float = 2.0) -> dict[str, Any]:
    """All metrics for a synthetic scene (`jaxwarp.synthetic.Scene` or anything alike).

    Uses scene.frames (for H, W), landmarks, stereo_landmarks, head_radius, visible, head_centres
    and line_points (and `dropped`, where the scene has it). Returns face_error (the ratio),
    line_bend (p95 of the far lines), beside_bend (p95 of `beside_line_bend`), wobble (p99),
    border (max), face_error_dropped and face_error_present (`split_face_error`; NaN without
    dropped boxes), and `details` with each metric's full dict.
    """
    m = _as_meshes(meshes)
    height, width = np.asarray(scene.frames).shape[1:3]
    fe = face_error(
        m, height, width, scene.landmarks, scene.stereo_landmarks, scene.head_radius, scene.visible
    )
    lb = line_bend(
        m, height, width, scene.line_points, scene.head_centres, scene.head_radius, margin=margin
    )
    bb = beside_line_bend(m, height, width, scene.line_points, scene.head_centres,
                          scene.head_radius)
    wb = wobble(m)
    bd = border_error(m, height, width)
    dropped = getattr(scene, "dropped", None)
    if dropped is None:
        dropped = np.zeros(np.shape(scene.visible), bool)
    fd, fp = split_face_error(fe, dropped)
    return {
        "face_error": fe["ratio"],
        "line_bend": lb["p95"],
        "beside_bend": bb["p95"],
        "wobble": wb["p99"],
        "border": bd["max"],
        "face_error_dropped": fd,
        "face_error_present": fp,
        "details": {"face_error": fe, "line_bend": lb, "beside_bend": bb, "wobble": wb,
                    "border": bd},
    }
