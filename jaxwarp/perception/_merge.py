"""Merging collinear line fragments into long lines, and the segments a merged line gives the solve.

A line detector breaks one long straight line into fragments: at junctions, where the contrast
fades, and where something passes in front of it. Each fragment alone keeps itself straight in
Eq. single_line_term, but nothing keeps it in line with its neighbours. ``merge_fragments``
groups the fragments that lie on one straight line; ``line_segments`` turns each group into
segments on its one fitted line.

**Fit.** A set of segments is fitted by total least squares over its continuous support: each
segment a -> b counts as a uniform density along its length, so it weighs by its length
w = |b - a|. With midpoint m and d = b - a, the support's centroid and scatter are

    c = sum_i w_i m_i / sum_i w_i,    S = sum_i w_i [(m_i - c)(m_i - c)^T + d_i d_i^T / 12],

and the line passes through c along S's principal eigenvector e (the angle
phi = atan2(2 S_xy, S_xx - S_yy) / 2); its unit normal is n = (-e_y, e_x). A single segment
is its own fit.

**Grouping.** Two fragments i and j are joined when

- their directions agree within ``max_angle`` degrees, as *directed* segments: LSD orients each
  segment by its gradient, so the two edges of a thin dark band (opposite directions, a few px
  apart) are never joined;
- every one of their four end points lies within ``max_offset`` px of the pair's fit, and the
  fit's direction is within ``max_angle`` of both fragments';
- the gap between them along the pair's line is at most ``max_gap`` px (overlap is no gap).

Candidate pairs come from a grid over (direction, offset from the fragments' centre), so the
work grows with the pairs that could join, not with N^2. Joins are closed transitively
(connected components), so a line broken into many pieces, or behind a head, becomes one group.
Each group is then fitted and checked: when an end point of a member lies farther than
``max_offset`` from the group's line (a chain that bends, two parallel lines joined by distant
fragments, two lines crossing at an angle below ``max_angle``), the group is split again
greedily, longest fragment first, each fragment joining the sub-line it fits best or starting a
new one.

**Hysteresis.** ``prior`` gives each fragment a class (the line it was on lately), or -1. Two
fragments of one class keep being joined with the tolerances (angle, offset and gap) widened by
``hold``, and a group whose old fragments were all of one class is checked against
``hold * max_offset``, so a line does not flicker between merged and split when a fragment's
offset hovers near ``max_offset``. (``LineTracker`` gives as classes the strict lines, at
``hold`` = 1 without a prior, that the fragments shared in its last few frames: fed back the
widened lines, the merge would remember without bound.)

**What the solve gets** (``line_segments``): for each group, its fragments are projected onto the
fitted line, and their union along it is emitted as segments lying exactly on that line, so every
piece of a merged line has one direction l_hat (one normal n_hat) in Eq. single_line_term and its
pieces are chained quad to quad. A gap between two covered stretches is bridged when it is at most
``bridge_gap`` px long and touches no excluded pixel; gaps over the excluded face regions are left
out, as the paper's line tracking does ("Our line tracking excludes the facial regions"), so the
stretches on either side of a head are two segments of one line (one direction, no residual
inside the face region). An end near the frame border is extended to it (``border_reach``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["LineFit", "fit_lines", "merge_fragments", "line_segments", "touches", "near_region",
           "region_integral", "connected_components"]


@dataclass(frozen=True)
class LineFit:
    """Fitted lines of groups of segments: M lines.

    centre (M, 2) the support's centroid c; direction (M, 2) the unit direction e, oriented like
    the group's longest segment; extent (M, 2) the smallest and largest position t of the group's
    end points along e (a point of the line is c + t e); length (M,) the total support length.
    """

    centre: np.ndarray
    direction: np.ndarray
    extent: np.ndarray
    length: np.ndarray

    @property
    def normal(self) -> np.ndarray:
        """Unit normals n = (-e_y, e_x), (M, 2)."""
        return np.stack([-self.direction[:, 1], self.direction[:, 0]], axis=1)

    @property
    def segments(self) -> np.ndarray:
        """Each line's full extent as one segment (M, 4) on the fitted line."""
        a = self.centre + self.extent[:, :1] * self.direction
        b = self.centre + self.extent[:, 1:] * self.direction
        return np.concatenate([a, b], axis=1)


def _moments(seg: np.ndarray):
    """Per segment: length w, midpoint m (N, 2) and own scatter w d d^T / 12 as (xx, xy, yy)."""
    d = seg[:, 2:] - seg[:, :2]
    w = np.hypot(d[:, 0], d[:, 1])
    m = 0.5 * (seg[:, :2] + seg[:, 2:])
    own = np.stack([d[:, 0] * d[:, 0], d[:, 0] * d[:, 1], d[:, 1] * d[:, 1]], axis=1) * (w / 12.0)[:, None]
    return w, m, own


def _principal(sxx, sxy, syy) -> np.ndarray:
    """Unit principal eigenvectors (..., 2) of symmetric 2x2 matrices [[sxx, sxy], [sxy, syy]]."""
    phi = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)
    return np.stack([np.cos(phi), np.sin(phi)], axis=-1)


def fit_lines(segments: np.ndarray, labels: np.ndarray | None = None) -> LineFit:
    """Total-least-squares lines of groups of segments (N, 4): the fit of the module docstring.

    ``labels`` (N,) int in 0..M-1 names each segment's group (None: every segment its own group).
    Segments of zero length carry no weight. Vectorised over segments and groups.
    """
    seg = np.asarray(segments, np.float64).reshape(-1, 4)
    lab = np.arange(len(seg)) if labels is None else np.asarray(labels, np.int64).reshape(-1)
    if len(lab) != len(seg):
        raise ValueError(f"{len(lab)} labels for {len(seg)} segments")
    n = int(lab.max()) + 1 if len(lab) else 0
    w, m, own = _moments(seg)
    tot = np.bincount(lab, w, n)
    safe = np.where(tot > 0, tot, 1.0)
    c = np.stack([np.bincount(lab, w * m[:, 0], n), np.bincount(lab, w * m[:, 1], n)], axis=1) / safe[:, None]
    r = m - c[lab]
    sxx = np.bincount(lab, own[:, 0] + w * r[:, 0] ** 2, n)
    sxy = np.bincount(lab, own[:, 1] + w * r[:, 0] * r[:, 1], n)
    syy = np.bincount(lab, own[:, 2] + w * r[:, 1] ** 2, n)
    e = _principal(sxx, sxy, syy)
    # orient each line like its longest segment (LSD's direction carries the edge's polarity)
    order = np.lexsort((-w, lab))
    first = order[np.r_[True, lab[order][1:] != lab[order][:-1]]] if len(lab) else order
    sign = np.ones(n)
    d = seg[first, 2:] - seg[first, :2]
    sign[lab[first]] = np.where((d * e[lab[first]]).sum(1) < 0, -1.0, 1.0)
    e = e * sign[:, None]
    t = np.stack([((seg[:, :2] - c[lab]) * e[lab]).sum(1), ((seg[:, 2:] - c[lab]) * e[lab]).sum(1)], axis=1)
    lo = np.full(n, np.inf)
    hi = np.full(n, -np.inf)
    np.minimum.at(lo, lab, t.min(1))
    np.maximum.at(hi, lab, t.max(1))
    return LineFit(centre=c, direction=e, extent=np.stack([lo, hi], axis=1), length=tot)


def connected_components(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Connected components of n nodes joined by edges (a, b): labels 0..M-1, numbered by first node.

    Hook-and-compress: each pass hooks the larger root of every edge onto the smaller one, then
    jumps pointers until every node points at its root; O(log n) passes in practice.
    """
    lab = np.arange(n)
    while len(a):
        la, lb = lab[a], lab[b]
        if np.array_equal(la, lb):
            break
        low = np.minimum(la, lb)
        np.minimum.at(lab, la, low)
        np.minimum.at(lab, lb, low)
        while True:
            nxt = lab[lab]
            if np.array_equal(nxt, lab):
                break
            lab = nxt
    return np.unique(lab, return_inverse=True)[1].astype(np.int64)


def _pair_fits(seg, w, m, own, u, i, j):
    """For pairs (i, j): the largest end-point distance from the pair's fit, the gap along it, and
    the smaller cosine between the fit's direction and either fragment's."""
    wi, wj = w[i], w[j]
    tot = wi + wj
    c = (wi[:, None] * m[i] + wj[:, None] * m[j]) / tot[:, None]
    ri, rj = m[i] - c, m[j] - c
    s = own[i] + own[j]
    sxx = s[:, 0] + wi * ri[:, 0] ** 2 + wj * rj[:, 0] ** 2
    sxy = s[:, 1] + wi * ri[:, 0] * ri[:, 1] + wj * rj[:, 0] * rj[:, 1]
    syy = s[:, 2] + wi * ri[:, 1] ** 2 + wj * rj[:, 1] ** 2
    e = _principal(sxx, sxy, syy)
    nrm = np.stack([-e[:, 1], e[:, 0]], axis=1)
    pts = np.stack([seg[i, :2], seg[i, 2:], seg[j, :2], seg[j, 2:]], axis=1) - c[:, None, :]  # (P, 4, 2)
    off = np.abs((pts * nrm[:, None, :]).sum(-1)).max(1)
    t = (pts * e[:, None, :]).sum(-1)
    gap = np.maximum(np.minimum(t[:, 2], t[:, 3]) - np.maximum(t[:, 0], t[:, 1]),
                     np.minimum(t[:, 0], t[:, 1]) - np.maximum(t[:, 2], t[:, 3]))
    cos = np.minimum(np.abs((u[i] * e).sum(1)), np.abs((u[j] * e).sum(1)))
    return off, gap, cos


def _split_group(seg, members, w, u, prior, max_angle, max_offset, hold) -> list[np.ndarray]:
    """Split one group greedily: longest first, each fragment onto the sub-line it fits best
    (direction within ``max_angle``, ends within ``max_offset`` of its fit), else a new one.

    No gap limit here: the group's fragments were all joined across gaps that passed it, and a
    line crossed by another may lose its middle fragments to the other one.
    """
    order = members[np.argsort(-w[members], kind="stable")]
    subs: list[list[int]] = []
    fits: list[LineFit] = []
    for k in order:
        best, best_off = -1, np.inf
        for s, fit in enumerate(fits):
            off = np.abs((seg[k].reshape(2, 2) - fit.centre[0]) @ fit.normal[0]).max()
            same = prior[k] >= 0 and bool(np.any(prior[subs[s]] == prior[k]))
            f = hold if same else 1.0
            aligned = u[k] @ fit.direction[0] >= np.cos(np.radians(min(f * max_angle, 90.0)))
            if aligned and off <= f * max_offset and off < best_off:
                best, best_off = s, off
        if best < 0:
            subs.append([int(k)])
            best = len(subs) - 1
        else:
            subs[best].append(int(k))
        fits[best:best + 1] = [fit_lines(seg[subs[best]], np.zeros(len(subs[best]), np.int64))]
    return [np.asarray(s, np.int64) for s in subs]


def _repeat_pairs(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For ranges [lo_p, hi_p): all (p, q) with lo_p <= q < hi_p, as two index arrays."""
    cnt = np.maximum(hi - lo, 0)
    p = np.repeat(np.arange(len(lo)), cnt)
    q = np.repeat(lo, cnt) + (np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt))
    return p, q


def _pairs(theta: np.ndarray, rho: np.ndarray, width: float, rho_cell: float, along: np.ndarray,
           prior: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Candidate pairs i < j, without an N x N matrix (some pairs may come twice).

    The fragments are binned on a grid of directed angle ``theta`` (cells ``width`` radians,
    wrapping at +-pi) and offset ``rho`` (cells ``rho_cell`` px); every pair in one cell or two
    neighbouring cells is a candidate. Fragments that share a ``prior`` label >= 0 are also
    linked to the next two along their old line (position ``along``), so a line that held together
    is always re-tested link by link.
    """
    n = len(theta)
    n_t = max(1, int(np.floor(2.0 * np.pi / width)))
    a = np.minimum(np.floor((theta + np.pi) / (2.0 * np.pi) * n_t).astype(np.int64), n_t - 1)
    r = np.floor((rho - rho.min()) / rho_cell).astype(np.int64) + 1
    n_r = int(r.max()) + 2
    key = a * n_r + r
    o = np.argsort(key, kind="stable")
    ks = key[o]
    out_i, out_j = [], []
    for da, dr in ((0, 0), (0, 1), (1, -1), (1, 0), (1, 1)):
        if da and n_t == 1:
            continue
        target = ((a[o] + da) % n_t) * n_r + (r[o] + dr)
        lo = np.searchsorted(ks, target, side="left")
        hi = np.searchsorted(ks, target, side="right")
        if da == 0 and dr == 0:
            lo = np.maximum(lo, np.arange(n) + 1)
        p, q = _repeat_pairs(lo, hi)
        out_i.append(o[p])
        out_j.append(o[q])
    has = np.nonzero(prior >= 0)[0]
    if len(has):
        po = has[np.lexsort((along[has], prior[has]))]
        pk = prior[po]
        for step in (1, 2):
            link = pk[step:] == pk[:-step]
            out_i.append(po[:-step][link])
            out_j.append(po[step:][link])
    i, j = np.concatenate(out_i), np.concatenate(out_j)
    keep = i != j
    return np.minimum(i, j)[keep], np.maximum(i, j)[keep]


def candidate_pairs(segments: np.ndarray, max_angle: float, max_offset: float,
                    prior: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Pairs i < j of segments (N, 4) that may lie on one line, without an N x N matrix.

    Every pair whose directed angles differ by at most ``max_angle`` degrees and whose offsets
    (from the segments' centroid, along each one's normal) differ by at most ``2 * max_offset``
    plus (distance from the centroid) x sin(max_angle) is in the output (with a few more, and
    some pairs twice). See ``_pairs``.
    """
    seg = np.asarray(segments, np.float64).reshape(-1, 4)
    n = len(seg)
    if n < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    pr = np.full(n, -1, np.int64) if prior is None else np.asarray(prior, np.int64)
    d = seg[:, 2:] - seg[:, :2]
    u = d / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)[:, None]
    rel = 0.5 * (seg[:, :2] + seg[:, 2:])
    rel = rel - rel.mean(0)
    rho = rel[:, 1] * u[:, 0] - rel[:, 0] * u[:, 1]
    reach = float(np.hypot(rel[:, 0], rel[:, 1]).max())
    cell = 2.0 * max_offset + reach * np.sin(np.radians(max_angle)) + 1e-9
    return _pairs(np.arctan2(u[:, 1], u[:, 0]), rho, np.radians(max_angle), cell, (rel * u).sum(1), pr)


def merge_fragments(segments: np.ndarray, *, max_angle: float = 2.0, max_offset: float = 1.0,
                    max_gap: float = 120.0, hold: float = 1.5,
                    prior: np.ndarray | None = None, strict: bool = False):
    """Group the fragments (N, 4) that lie on one straight line; returns labels (N,) in 0..M-1.

    See the module docstring for the rules. ``max_angle`` degrees, ``max_offset`` and ``max_gap``
    px; ``hold`` >= 1 widens the tolerances for fragments that share a ``prior`` label (N,) int
    (-1: none) and is the tolerance of the final check of each group. Labels are numbered in the
    order of each group's first fragment. Zero-length fragments stay alone. With ``strict``,
    returns (labels, strict labels): the second are the labels of ``hold=1`` without a prior,
    from the same candidate pairs (what one more call would give, for less).
    """
    seg = np.asarray(segments, np.float64).reshape(-1, 4)
    n = len(seg)
    if hold < 1.0:
        raise ValueError(f"hold must be >= 1, got {hold}")
    pr = np.full(n, -1, np.int64) if prior is None else np.asarray(prior, np.int64).reshape(-1)
    if len(pr) != n:
        raise ValueError(f"{len(pr)} prior labels for {n} segments")
    if n == 0:
        return (np.zeros(0, np.int64),) * 2 if strict else np.zeros(0, np.int64)
    w, m, own = _moments(seg)
    u = (seg[:, 2:] - seg[:, :2]) / np.where(w > 0, w, 1.0)[:, None]
    i, j = candidate_pairs(seg, max_angle, hold * max_offset, pr)
    i, j = i[(w[i] > 0) & (w[j] > 0)], j[(w[i] > 0) & (w[j] > 0)]
    same = (pr[i] == pr[j]) & (pr[i] >= 0)
    f = np.where(same, hold, 1.0)
    dot = (u[i] * u[j]).sum(1)
    ok = dot >= np.cos(np.radians(np.minimum(f * max_angle, 90.0)))
    i, j, f, dot = i[ok], j[ok], f[ok], dot[ok]
    # a cheap test first: j's midpoint near i's line, allowing for the angle between them
    rel = m[j] - m[i]
    along = np.abs((rel * u[i]).sum(1))
    perp = np.abs(rel[:, 0] * u[i, 1] - rel[:, 1] * u[i, 0])

    def near_for(f):
        slack = np.sin(np.radians(np.minimum(f * max_angle, 90.0)))
        return (perp <= 2.0 * f * max_offset + along * slack) & (along <= 0.5 * (w[i] + w[j]) + f * max_gap)

    near = near_for(f)
    if strict:  # every pair the strict tests pass passes the widened ones: keep them aside
        cos1 = np.cos(np.radians(min(max_angle, 90.0)))
        near1 = near_for(1.0) & (dot >= cos1)
    i, j, f = i[near], j[near], f[near]
    off, gap, cos = _pair_fits(seg, w, m, own, u, i, j)
    ok = (off <= f * max_offset) & (gap <= f * max_gap) & (cos >= np.cos(np.radians(np.minimum(f * max_angle, 90.0))))
    labels = _groups(seg, w, u, i[ok], j[ok], pr, max_angle, max_offset, hold)
    if not strict:
        return labels
    near1 = near1[near]
    ok1 = near1 & (off <= max_offset) & (gap <= max_gap) & (cos >= cos1)
    return labels, _groups(seg, w, u, i[ok1], j[ok1], np.full(n, -1, np.int64), max_angle, max_offset, 1.0)


def _groups(seg, w, u, a, b, pr, max_angle, max_offset, hold) -> np.ndarray:
    """The groups of ``merge_fragments`` from the pairs (a, b) that passed its tests: connected
    components, each checked against its own fit and split where it bends, numbered by their
    first fragment."""
    n = len(seg)
    labels = connected_components(n, a, b)
    # check every group against its own fit; split the ones that bend
    fit = fit_lines(seg, labels)
    nrm = fit.normal[labels]
    c = fit.centre[labels]
    dev = np.maximum(np.abs(((seg[:, :2] - c) * nrm).sum(1)), np.abs(((seg[:, 2:] - c) * nrm).sum(1)))
    worst = np.zeros(len(fit.length))
    np.maximum.at(worst, labels, dev)
    # the widened tolerance holds for a group that was one line (its old fragments on one line)
    lo = np.full(len(fit.length), np.iinfo(np.int64).max)
    hi = np.full(len(fit.length), -1)
    old = pr >= 0
    np.minimum.at(lo, labels[old], pr[old])
    np.maximum.at(hi, labels[old], pr[old])
    one_line = (hi >= 0) & (lo == hi)
    bad = np.nonzero(worst > np.where(one_line, hold, 1.0) * max_offset)[0]
    if len(bad):
        nxt = int(labels.max()) + 1
        for g in bad:
            subs = _split_group(seg, np.nonzero(labels == g)[0], w, u, pr, max_angle, max_offset, hold)
            for s in subs[1:]:
                labels[s] = nxt
                nxt += 1
        labels = np.unique(labels, return_inverse=True)[1].astype(np.int64)
    # number groups by their first fragment
    first = np.full(int(labels.max()) + 1, n)
    np.minimum.at(first, labels, np.arange(n))
    rank = np.empty_like(first)
    rank[np.argsort(first, kind="stable")] = np.arange(len(first))
    return rank[labels]


def line_segments(segments: np.ndarray, labels: np.ndarray, exclude: np.ndarray | None = None, *,
                  bridge_gap: float = 0.0, min_length: float = 0.0, frame: tuple[int, int] | None = None,
                  border_reach: float = 0.0, integral: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The segments the solve gets for grouped fragments: (S, 4) and each one's group (S,).

    Each group's fragments are projected onto its fitted line (``fit_lines``) and the union of
    their intervals is emitted as segments lying exactly on the line, in the group's direction.
    A gap between two covered stretches is bridged when it is at most ``bridge_gap`` px and no
    point of it (sampled every half pixel) is an ``exclude`` (H, W) pixel. With ``frame``
    (height, width), a stretch that ends within ``border_reach`` px of where its line leaves the
    frame (and no farther than its own length) is extended to the border under the same
    condition: a detector loses the last pixels at the border, and the mesh's border cells, free
    to slide along the border, bend a line end that nothing holds. Stretches shorter
    than ``min_length`` px are dropped. Segments come out group by group, along each line.
    ``integral`` is ``region_integral(exclude)`` if already computed.
    """
    seg = np.asarray(segments, np.float64).reshape(-1, 4)
    lab = np.asarray(labels, np.int64).reshape(-1)
    if len(seg) == 0:
        return np.zeros((0, 4)), np.zeros(0, np.int64)
    fit = fit_lines(seg, lab)
    c, e = fit.centre[lab], fit.direction[lab]
    t0 = ((seg[:, :2] - c) * e).sum(1)
    t1 = ((seg[:, 2:] - c) * e).sum(1)
    lo, hi = np.minimum(t0, t1), np.maximum(t0, t1)
    order = np.lexsort((lo, lab))
    lab_s, lo_s, hi_s = lab[order], lo[order], hi[order]
    # running union per group: a new stretch starts where a fragment begins after the running end
    start = np.r_[True, lab_s[1:] != lab_s[:-1]]
    # the running end of each group's union: a running max, lifted group by group so that
    # groups (sorted) do not mix
    lift = 2.0 * float(np.abs(hi_s).max()) + 1.0
    run_hi = np.maximum.accumulate(hi_s + lab_s * lift) - lab_s * lift
    prev_hi = np.r_[-np.inf, run_hi[:-1]]
    gap = np.where(start, np.inf, lo_s - prev_hi)
    new = start | (gap > 0)
    if bridge_gap > 0:
        cand = np.nonzero(new & ~start & (gap <= bridge_gap))[0]
        c, e = fit.centre[lab_s[cand]], fit.direction[lab_s[cand]]
        span = np.concatenate([c + prev_hi[cand, None] * e, c + lo_s[cand, None] * e], axis=1)
        new[cand[~touches(exclude, span, integral)]] = False
    sid = np.cumsum(new) - 1
    ns = int(sid[-1]) + 1
    s_lo = np.full(ns, np.inf)
    s_hi = np.full(ns, -np.inf)
    np.minimum.at(s_lo, sid, lo_s)
    np.maximum.at(s_hi, sid, hi_s)
    s_lab = lab_s[new]
    if frame is not None and border_reach > 0:
        height, width = frame
        cc, ee = fit.centre[s_lab], fit.direction[s_lab]
        t_in, t_out = _frame_span(cc, ee, height, width)
        size = s_hi - s_lo  # an extension is at most as long as the stretch it extends
        k = np.nonzero((s_lo - t_in > 0) & (s_lo - t_in <= np.minimum(border_reach, size)))[0]
        span = np.concatenate([cc[k] + t_in[k, None] * ee[k], cc[k] + s_lo[k, None] * ee[k]], axis=1)
        k = k[~touches(exclude, span, integral)]
        s_lo[k] = t_in[k]
        k = np.nonzero((t_out - s_hi > 0) & (t_out - s_hi <= np.minimum(border_reach, size)))[0]
        span = np.concatenate([cc[k] + s_hi[k, None] * ee[k], cc[k] + t_out[k, None] * ee[k]], axis=1)
        k = k[~touches(exclude, span, integral)]
        s_hi[k] = t_out[k]
    keep = (s_hi - s_lo) >= max(min_length, 1e-9)
    s_lab, s_lo, s_hi = s_lab[keep], s_lo[keep], s_hi[keep]
    cc, ee = fit.centre[s_lab], fit.direction[s_lab]
    out = np.concatenate([cc + s_lo[:, None] * ee, cc + s_hi[:, None] * ee], axis=1)
    return out, s_lab


def _frame_span(c: np.ndarray, e: np.ndarray, height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """Where the lines c + t e (M, 2) enter and leave [0, W] x [0, H]: (t_in, t_out), (M,) each."""
    lo = np.full(len(c), -np.inf)
    hi = np.full(len(c), np.inf)
    for axis, size in ((0, width), (1, height)):
        d = e[:, axis]
        nz = np.abs(d) > 1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            a = np.where(nz, (0.0 - c[:, axis]) / d, -np.inf)
            b = np.where(nz, (size - c[:, axis]) / d, np.inf)
        lo = np.maximum(lo, np.minimum(a, b))
        hi = np.minimum(hi, np.maximum(a, b))
    return lo, hi


def region_integral(exclude: np.ndarray) -> np.ndarray:
    """The integral image (H + 1, W + 1) of a bool mask, for ``touches``' bounding-box test."""
    return cv2.integral(np.asarray(exclude, np.uint8))


def _boxes_hit(ii: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Whether the bounding box of each segment (K, 4) holds a pixel of the integral image's mask."""
    height, width = ii.shape[0] - 1, ii.shape[1] - 1
    x0 = np.clip(np.floor(np.minimum(s[:, 0], s[:, 2])), 0, width - 1).astype(np.int64)
    x1 = np.clip(np.floor(np.maximum(s[:, 0], s[:, 2])), 0, width - 1).astype(np.int64) + 1
    y0 = np.clip(np.floor(np.minimum(s[:, 1], s[:, 3])), 0, height - 1).astype(np.int64)
    y1 = np.clip(np.floor(np.maximum(s[:, 1], s[:, 3])), 0, height - 1).astype(np.int64) + 1
    return (ii[y1, x1] - ii[y0, x1] - ii[y1, x0] + ii[y0, x0]) > 0


def near_region(exclude: np.ndarray, segments: np.ndarray, integral: np.ndarray | None = None,
                piece: float = 16.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The segments (K, 4) that may pass over an ``exclude`` pixel, cheaply: those with a piece
    (at most ``piece`` px long) whose bounding box holds one (an integral-image lookup).

    Returns (candidates (K,) bool, the hit pieces (P, 4), the segment of each (P,)).
    """
    seg = np.asarray(segments, np.float64).reshape(-1, 4)
    ii = region_integral(exclude) if integral is None else integral
    k = np.nonzero(_boxes_hit(ii, seg))[0]
    n = np.maximum(np.ceil(np.hypot(seg[k, 2] - seg[k, 0], seg[k, 3] - seg[k, 1]) / piece), 1).astype(np.int64)
    owner = np.repeat(k, n)
    part = (np.arange(owner.size) - np.repeat(np.cumsum(n) - n, n)).astype(np.float64)
    nn = np.repeat(n, n).astype(np.float64)
    a, d = seg[owner, :2], seg[owner, 2:] - seg[owner, :2]
    pieces = np.concatenate([a + (part / nn)[:, None] * d, a + ((part + 1) / nn)[:, None] * d], axis=1)
    hit = _boxes_hit(ii, pieces)
    cand = np.zeros(len(seg), bool)
    cand[owner[hit]] = True
    return cand, pieces[hit], owner[hit]


def touches(exclude: np.ndarray | None, segments: np.ndarray, integral: np.ndarray | None = None) -> np.ndarray:
    """(K,) bool: whether each segment (K, 4) passes over an ``exclude`` (H, W) pixel.

    Points are sampled every half pixel or closer, clipped to the frame, on the pieces that
    ``near_region`` finds; ``integral`` is ``region_integral(exclude)`` if already computed.
    """
    seg = np.asarray(segments, np.float64).reshape(-1, 4)
    out = np.zeros(len(seg), bool)
    if exclude is None or len(seg) == 0:
        return out
    height, width = exclude.shape
    _, s, k = near_region(exclude, seg, integral)
    if len(k) == 0:
        return out
    n = np.ceil(2.0 * np.hypot(s[:, 2] - s[:, 0], s[:, 3] - s[:, 1])).astype(np.int64) + 2
    own = np.repeat(np.arange(len(s)), n)
    start = np.cumsum(n) - n
    t = (np.arange(own.size) - start[own]) / (n[own] - 1)
    ix = np.clip(np.floor(s[own, 0] + (s[own, 2] - s[own, 0]) * t).astype(np.int64), 0, width - 1)
    iy = np.clip(np.floor(s[own, 1] + (s[own, 3] - s[own, 1]) * t).astype(np.int64), 0, height - 1)
    out[np.unique(k[own[exclude[iy, ix]]])] = True
    return out
