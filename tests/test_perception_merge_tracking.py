"""Merged lines in time: a dashed line behind a passing head stays one line with one id."""

import cv2
import numpy as np

from jaxwarp.perception import LineTracker

H, W = 360, 480
A, B = np.array([20.0, 150.0]), np.array([460.0, 180.0])  # the line, in the first frame


def frame(k):
    """Frame k: textured wall, a dark dashed band along A-B (dashes 56 px, gaps 4 px), the scene
    panned by (k, k / 2) px, and a grey disc (the head) crossing the line from left to right."""
    rng = np.random.default_rng(5)
    low = cv2.resize(rng.uniform(0, 1, (8, 10)).astype(np.float32), (W + 40, H + 40),
                     interpolation=cv2.INTER_CUBIC)
    wall = (150 + 50 * low).astype(np.uint8)
    shift = np.array([k, k / 2.0])
    m = np.float32([[1, 0, -shift[0] + 20], [0, 1, -shift[1] + 20]])
    img = cv2.warpAffine(wall, m, (W, H), flags=cv2.WARP_INVERSE_MAP | cv2.INTER_LINEAR)
    img = cv2.cvtColor(img, cv2.COLOR_GRAY2RGB)
    a, b = A + shift, B + shift
    u = (b - a) / np.linalg.norm(b - a)
    for t0 in np.arange(0.0, np.linalg.norm(b - a), 60.0):
        p, q = a + t0 * u, a + min(t0 + 56.0, np.linalg.norm(b - a)) * u
        cv2.line(img, tuple(int(v) for v in np.round(p * 16)), tuple(int(v) for v in np.round(q * 16)),
                 (40, 40, 60), 5, cv2.LINE_AA, shift=4)
    centre = (int(150 + 20 * k), int(165 + k / 2.0))
    cv2.circle(img, centre, 36, (120, 90, 70), -1, cv2.LINE_AA)
    exclude = np.zeros((H, W), np.uint8)
    cv2.circle(exclude, centre, 40, 1, -1)
    return img, exclude.astype(bool), a, b


def edge_segments(seg, ids, a, b, side):
    """The returned segments along one edge of the band (`side` -1 or +1, about 2.5 px off)."""
    u = (b - a) / np.linalg.norm(b - a)
    n = np.array([-u[1], u[0]])
    d0, d1 = (seg[:, :2] - a) @ n, (seg[:, 2:] - a) @ n
    sel = (np.sign(d0) == side) & (np.abs(d0) < 5) & (np.sign(d1) == side) & (np.abs(d1) < 5)
    return seg[sel], ids[sel]


def test_a_dashed_line_behind_a_passing_head_keeps_one_id():
    lt = LineTracker(detect_every=2)
    seen = {-1: [], 1: []}
    for k in range(8):
        img, exclude, a, b = frame(k)
        seg = lt.update(img, exclude)
        for side in (-1, 1):
            s, ids = edge_segments(seg, lt.ids, a, b, side)
            assert len(s) in (1, 2), (k, side, s)  # the dashes are one line, cut at most by the head
            assert len(set(ids)) == 1  # ... with one id
            seen[side].append(int(ids[0]))
            # the pieces on either side of the head lie on one line
            u = (s[:, 2:] - s[:, :2]) / np.linalg.norm(s[:, 2:] - s[:, :2], axis=1)[:, None]
            np.testing.assert_allclose(np.abs(u @ u[0]), 1.0, atol=1e-9)
            covered = np.linalg.norm(s[:, 2:] - s[:, :2], axis=1).sum()
            assert covered > 0.6 * np.linalg.norm(b - a)
    for side in (-1, 1):
        assert len(set(seen[side])) == 1  # the same id in every frame
    assert seen[-1][0] != seen[1][0]  # the two edges of the band are two lines


def test_without_merging_the_same_line_is_many_fragments():
    lt = LineTracker(merge=False)
    img, exclude, a, b = frame(0)
    seg = lt.update(img, exclude)
    s, ids = edge_segments(seg, lt.ids, a, b, 1)
    assert len(s) >= 5 and len(set(ids)) == len(s)
