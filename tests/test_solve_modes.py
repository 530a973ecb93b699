"""The four modes on a tiny clip: shapes, faces coming and going, streaming order and delay, and
which frames a face can reach in each mode."""

import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import frame_data
from jaxwarp.projection import uniform_grid
from jaxwarp.solve import MODES, MeshSolver, collect, solve_meshes, time_bucket

# the solver tests' common clip: 160 x 120 px, 7 x 9 mesh (20 px cells), f = 70 px (about 110
# degrees diagonal). Compiled block lengths used: 8 (full / per-frame on 6 frames), 3 (window
# P = K = 1, sequential K = 2), 1 (one frame; sequential K = 0).
H, W, FOCAL, N = 120, 160, 70.0, 6
CFG = make_config("default", height=H, width=W, rows=7, cols=9)
GRID = uniform_grid(H, W, 7, 9)
LINES = np.array([[0.0, 110.0, 70.0, 115.0], [150.0, 0.0, 155.0, 60.0], [60.0, 20.0, 60.0, 80.0]])
FACE_A = (0, 12.0, 14.0, 42.0, 50.0)  # top left, near the corner: strongly stretched
FACE_B = (1, 112.0, 60.0, 140.0, 92.0)  # right
OPTIONS = {"full": {}, "per_frame": {}, "window": dict(past=1, lookahead=1),
           "sequential": dict(lookahead=0)}


def _clip(faces, lines=LINES):
    return [frame_data(CFG, FOCAL, f, None, lines) for f in faces]


def _moved(res):
    """max |mesh - grid| per frame, px."""
    return np.abs(res.meshes - GRID).max(axis=(1, 2, 3))


# faces come and go: A in frames 1-3, B in frames 2-5
COMING_AND_GOING = [[], [FACE_A], [FACE_A, FACE_B], [FACE_A, FACE_B], [FACE_B], [FACE_B]]


def test_block_lengths():
    assert [time_bucket(n) for n in (1, 2, 3, 6)] == [1, 2, 4, 8]


@pytest.mark.parametrize("mode", MODES)
def test_every_mode_returns_n_meshes(mode):
    res = solve_meshes(CFG, _clip(COMING_AND_GOING), mode=mode, **OPTIONS[mode])
    assert res.meshes.shape == (N, 7, 9, 2) and res.error_px.shape == (N,)
    assert np.all(np.isfinite(res.meshes)) and res.converged
    np.testing.assert_array_equal(res.grid, GRID)
    moved = _moved(res)
    assert np.all(moved[1:] > 0.1)  # every frame with a face is corrected
    # the similarities of each track: NaN where the track is absent
    assert sorted(res.similarity) == [0, 1]
    present_a = np.isfinite(res.similarity[0]).all(axis=1)
    present_b = np.isfinite(res.similarity[1]).all(axis=1)
    assert present_a.tolist() == [False, True, True, True, False, False]
    assert present_b.tolist() == [False, False, True, True, True, True]
    assert np.all(np.isnan(res.similarity[0][~present_a]))
    # the tracks keep their slots: A in 0, B in 1 even after A leaves
    assert res.slots[4] == {1: 1} and res.slots[2] == {0: 0, 1: 1}


def test_one_frame_every_mode():
    # a single frame (no lines, which per_frame drops): every mode solves the same energy
    frames = _clip([[FACE_A, FACE_B]], lines=None)
    meshes = {m: solve_meshes(CFG, frames, mode=m, **OPTIONS[m]).meshes for m in MODES}
    for m in MODES:
        assert meshes[m].shape == (1, 7, 9, 2)
    assert np.abs(meshes["full"] - GRID).max() > 1.0
    for m in ("per_frame", "window", "sequential"):
        np.testing.assert_allclose(meshes[m], meshes["full"], atol=0.01)


def test_similarity_is_the_papers_for_the_solved_mesh():
    # one frame: at the optimum each face's (a, b, t) (Eq. face_affine, t_paper about the image
    # origin) minimises lambda_f w_k sum_i m_ki ||v_i - (S u_i + t)||^2 + lambda_f (a - 1)^2 for
    # the solved v: a 4 x 4 weighted least-squares problem, solved here in float64
    frames = _clip([[FACE_A, FACE_B]], lines=None)
    res = solve_meshes(CFG, frames, mode="full")
    fd, V = frames[0], res.meshes[0].reshape(-1, 2)
    u = fd.stereo.reshape(-1, 2)
    for k, tid in enumerate(fd.face_ids.tolist()):
        w = np.sqrt(CFG.face * fd.face_weight[k] * fd.face_member[k].ravel())
        zero, one = np.zeros_like(w), np.ones_like(w)
        # x: a u_x + b u_y + t_x; y: -b u_x + a u_y + t_y
        A = np.concatenate([np.stack([u[:, 0], u[:, 1], one, zero], 1) * w[:, None],
                            np.stack([u[:, 1], -u[:, 0], zero, one], 1) * w[:, None],
                            [[np.sqrt(CFG.face * CFG.scale), 0, 0, 0]]])
        b = np.concatenate([V[:, 0] * w, V[:, 1] * w, [np.sqrt(CFG.face * CFG.scale)]])
        want = np.linalg.lstsq(A, b, rcond=None)[0]
        got = res.similarity[tid][0]
        np.testing.assert_allclose(got[:2], want[:2], atol=1e-4)
        np.testing.assert_allclose(got[2:], want[2:], atol=0.01)  # px
        assert abs(got[0] - 1.0) > 1e-3  # the faces really are rescaled


def _stream(mode, past, lookahead, frames):
    st = MeshSolver(CFG, mode=mode, past=past, lookahead=lookahead)
    per_push = [[e.index for e in st.push(fd)] for fd in frames]
    last = list(st.finish())
    return st, per_push, last


@pytest.mark.parametrize("mode, past, lookahead", [
    ("window", 1, 1), ("sequential", 8, 2), ("sequential", 0, 0), ("per_frame", 3, 3)])
def test_streaming_emits_every_frame_once_in_order(mode, past, lookahead):
    frames = _clip(COMING_AND_GOING)
    st, per_push, last = _stream(mode, past, lookahead, frames)
    delay = {"window": 1, "sequential": lookahead, "per_frame": 0}[mode]
    assert st.lookahead == delay
    # after frame i arrives, frame i - delay comes out; finish() emits the last `delay` frames
    assert per_push == [[i - delay] if i >= delay else [] for i in range(N)]
    assert [e.index for e in last] == list(range(N - delay, N))
    emitted = [i for p in per_push for i in p] + [e.index for e in last]
    assert emitted == list(range(N))
    for e in last:
        assert e.mesh.shape == (7, 9, 2)


def test_streaming_matches_solve_meshes():
    frames = _clip(COMING_AND_GOING)
    st = MeshSolver(CFG, mode="window", past=1, lookahead=1)
    out = {e.index: e.mesh for fd in frames for e in st.push(fd)}
    out.update((e.index, e.mesh) for e in st.finish())
    res = solve_meshes(CFG, frames, mode="window", past=1, lookahead=1)
    np.testing.assert_array_equal(np.stack([out[i] for i in range(N)]), res.meshes)


def test_per_frame_ignores_temporal_links_full_spreads_them():
    # A face in frame 0 only
    frames = _clip([[FACE_A]] + [[]] * (N - 1))
    per_frame = solve_meshes(CFG, frames, mode="per_frame")
    full = solve_meshes(CFG, frames, mode="full")
    assert _moved(per_frame)[0] > 1.0
    np.testing.assert_array_equal(per_frame.meshes[1:], np.broadcast_to(GRID, (N - 1, 7, 9, 2)))
    m = _moved(full)
    assert m[0] > 1.0 and m[1] > 0.1  # lambda_t carries the correction into frame 1 ...
    assert np.all(np.diff(m) < 0)  # ... and fading from there


def test_how_far_back_a_face_reaches():
    # A face in frame 3 only. Sequential (Eq. temporal_term_seq) cannot move the past; a window
    # with one lookahead frame moves frame 2 but not frames 0 and 1; the full volume moves all.
    frames = _clip([[], [], [], [FACE_A], [], []])
    seq = _moved(solve_meshes(CFG, frames, mode="sequential", lookahead=0))
    win = _moved(solve_meshes(CFG, frames, mode="window", past=1, lookahead=1))
    full = _moved(solve_meshes(CFG, frames, mode="full"))
    assert seq[:3].tolist() == [0.0, 0.0, 0.0] and seq[3] > 0.1 and seq[4] > 0.1
    assert win[:2].tolist() == [0.0, 0.0] and win[2] > 0.1 and win[3] > 0.1
    assert np.all(full > 0.1)  # frame 0 included: information flows back in time


CROSSING = np.array([[60.0, 20.0, 60.0, 80.0], [52.0, 44.0, 69.0, 53.0]])  # 2 pieces in a quad


@pytest.mark.parametrize("streaming", [False, True])
def test_crossing_lines_per_frame_mode(streaming):
    frames = _clip(COMING_AND_GOING, lines=CROSSING)
    assert frames[0].pieces_per_quad == 2
    if streaming:
        st = MeshSolver(CFG, mode="per_frame")
        emitted = [e for fd in frames for e in st.push(fd)]
        meshes = collect(emitted + list(st.finish()), st.grid).meshes
    else:
        meshes = solve_meshes(CFG, frames, mode="per_frame").meshes
    # per-frame mode has no line term (Shih et al.): the lines change nothing
    without = solve_meshes(CFG, _clip(COMING_AND_GOING, lines=None), mode="per_frame").meshes
    np.testing.assert_allclose(meshes, without, atol=0.01)


def test_bad_mode_and_empty_clip():
    with pytest.raises(ValueError, match="mode"):
        solve_meshes(CFG, _clip([[]]), mode="volume")
    with pytest.raises(ValueError, match="no frames"):
        solve_meshes(CFG, [], mode="full")
    with pytest.raises(ValueError, match="mode"):
        MeshSolver(CFG, mode="volume")
    with pytest.raises(ValueError, match="past"):
        MeshSolver(CFG, mode="window", past=-1)
