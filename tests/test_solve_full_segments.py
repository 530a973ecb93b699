"""Full mode in segments (`full_segments`): a long video solved in blocks of segment + margin
frames, the frame before each block held at its emitted mesh, matches the single joint block."""

import numpy as np
import pytest

import jaxwarp.solve._modes as modes
from jaxwarp import make_config
from jaxwarp.energy import compact_frame, frame_data, rows_bucket, stack_block
from jaxwarp.projection import focal_from_fov
from jaxwarp.solve import full_segments, identity_start, solve_block, solve_meshes, time_bucket

H, W, N = 480, 640, 150
# The paper's weights on a coarse mesh: what a frame beyond the margin changes decays by about
# e every 12 frames here (at the default preset's 1080p mesh it is about 50 frames).
CFG = make_config("paper", height=H, width=W, rows=13, cols=17)
SEGMENT, MARGIN = 16, 96


def _faces(n: int):
    """Two heads sweeping toward the corners and back; the second leaves for a while and comes
    back as a new track."""
    out = []
    for t in range(n):
        u = 0.5 - 0.5 * np.cos(2 * np.pi * t / 90)
        a = (0, 40 + 300 * u, 40 + 60 * u, 140 + 300 * u, 150 + 60 * u)
        b_id = 1 if t < 60 else 2
        b = (b_id, 500 - 380 * u, 330 - 40 * u, 600 - 380 * u, 440 - 40 * u)
        out.append([a] if 45 <= t < 60 else [a, b])
    return out


def _lines(t: int):
    y = 20.0 + 0.5 * t
    return np.array([[0.0, y, 640.0, y + 8.0], [600.0 - t, 0.0, 610.0 - t, 480.0],
                     [10.0, 470.0, 630.0, 300.0]])


@pytest.fixture(scope="module")
def clip():
    focal = focal_from_fov(110, H, W)
    faces = _faces(N)
    return [frame_data(CFG, focal, faces[t], None, _lines(t)) for t in range(N)], faces, focal


@pytest.fixture(scope="module")
def single(clip):
    segs = list(full_segments(CFG, clip[0], segment=N, margin=0))
    assert len(segs) == 1
    return segs[0]


def test_a_short_video_is_one_block_as_before(clip, single, monkeypatch):
    fds = clip[0]
    # one block of time_bucket(N) frames from the identity, as full mode always solved it
    assigner = modes.SlotAssigner()
    slots = [assigner.assign(fd.face_ids.tolist()) for fd in fds]
    block = stack_block(CFG, fds, slots, time_bucket(N), 4, rows_bucket(fds))
    sol = solve_block(block, identity_start(block), CFG)
    grid = modes.uniform_grid(H, W, CFG.rows, CFG.cols)
    np.testing.assert_allclose(single.meshes, grid + np.asarray(sol.X, np.float64)[:N],
                               rtol=0, atol=1e-4)  # float32 runs of the same solve
    assert single.slots == slots and single.start == 0
    # solve_meshes goes the same way while N <= FULL_SEGMENT + FULL_MARGIN
    monkeypatch.setattr(modes, "FULL_SEGMENT", N - modes.FULL_MARGIN)
    res = solve_meshes(CFG, fds, mode="full")
    np.testing.assert_allclose(res.meshes, single.meshes, rtol=0, atol=1e-4)


def test_solve_meshes_segments_a_longer_video(clip, monkeypatch):
    fds = clip[0][:60]
    monkeypatch.setattr(modes, "FULL_SEGMENT", 8)
    monkeypatch.setattr(modes, "FULL_MARGIN", 24)
    res = solve_meshes(CFG, fds, mode="full")
    segs = list(full_segments(CFG, fds))
    assert len(segs) == 5  # blocks at 0, 8, 16, 24; the last emits 28 frames
    np.testing.assert_allclose(res.meshes, np.concatenate([s.meshes for s in segs]), rtol=0,
                               atol=1e-4)
    assert res.slots == [sl for s in segs for sl in s.slots] and res.converged


def test_segments_match_the_single_block(clip, single, monkeypatch):
    fds = clip[0]
    sizes = []
    real = modes.stack_block

    def recording(cfg, frames, slots, T, F, K, **kw):
        sizes.append((len(frames), T))
        return real(cfg, frames, slots, T, F, K, **kw)

    monkeypatch.setattr(modes, "stack_block", recording)
    segs = list(full_segments(CFG, fds, segment=SEGMENT, margin=MARGIN))
    # blocks of segment + margin frames, all padded alike (one compile); the last emits the rest
    T = time_bucket(SEGMENT + MARGIN)
    assert [T_ for _, T_ in sizes] == [T] * len(sizes)
    assert [n for n, _ in sizes] == [min(SEGMENT + MARGIN, N - s) for s in
                                     range(0, SEGMENT * len(sizes), SEGMENT)]
    assert [s.start for s in segs] == list(range(0, SEGMENT * len(segs), SEGMENT))
    assert sum(len(s.meshes) for s in segs) == N
    meshes = np.concatenate([s.meshes for s in segs])
    diff = np.abs(meshes - single.meshes).max()
    print(f"segmented vs single: max vertex difference {diff:.4f} px")
    assert np.abs(single.meshes - modes.uniform_grid(H, W, 13, 17)).max() > 5.0  # real work
    assert diff <= 0.01
    assert [sl for s in segs for sl in s.slots] == single.slots
    assert all(s.converged for s in segs)


def test_segments_join_into_the_solve_result(clip, single):
    fds = clip[0]
    segs = list(full_segments(CFG, fds, segment=SEGMENT, margin=MARGIN))
    res = modes._join(segs, single.meshes[0] * 0, N)
    assert res.meshes.shape == (N, 13, 17, 2) and res.error_px.shape == (N,)
    assert sorted(res.similarity) == [0, 1, 2]
    for tid, rows in single.similarity.items():
        np.testing.assert_array_equal(np.isnan(res.similarity[tid]), np.isnan(rows))
        ok = ~np.isnan(rows)
        np.testing.assert_allclose(res.similarity[tid][ok], rows[ok], atol=0.01)


def test_compact_records_solve_like_frame_data(clip):
    fds, faces, focal = clip
    n = 40
    records = [compact_frame(CFG, focal, faces[t], None, _lines(t)) for t in range(n)]
    a = list(full_segments(CFG, fds[:n], segment=8, margin=24))
    b = list(full_segments(CFG, records, segment=8, margin=24))
    assert len(a) == len(b) > 1
    for sa, sb in zip(a, b):
        assert np.abs(sa.meshes - sb.meshes).max() < 2e-3  # float32 segments; tol_px 1e-3


def test_bad_segment_sizes():
    with pytest.raises(ValueError, match="segment"):
        next(full_segments(CFG, [frame_data(CFG, 500.0)], segment=0))
    with pytest.raises(ValueError, match="no frames"):
        next(full_segments(CFG, []))
