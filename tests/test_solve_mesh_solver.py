"""MeshSolver, the one streaming object: what it emits and reports, and the input it refuses."""

import dataclasses
import math

import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import compact_frame, frame_data
from jaxwarp.solve import Emitted, MeshSolver, solve_meshes

# the solver tests' common clip: 160 x 120 px, 7 x 9 mesh, f = 70 px
H, W, FOCAL, N = 120, 160, 70.0, 6
CFG = make_config("default", height=H, width=W, rows=7, cols=9)
FACE_A = (0, 12.0, 14.0, 42.0, 50.0)
FACE_B = (1, 112.0, 60.0, 140.0, 92.0)


def _clip(n=N):
    return [frame_data(CFG, FOCAL, [FACE_A, FACE_B] if t % 3 else [FACE_A], None, None)
            for t in range(n)]


@pytest.mark.parametrize("mode, kw", [("sequential", dict(lookahead=2)),
                                      ("window", dict(past=2, lookahead=1)),
                                      ("per_frame", {}), ("full", {})])
def test_emitted_frames_carry_their_solve(mode, kw):
    s = MeshSolver(CFG, mode, **kw)
    out = []
    for fd in _clip():
        out += s.push(fd)
    out += list(s.finish())
    assert [e.index for e in out] == list(range(N))
    for e in out:
        assert isinstance(e, Emitted) and e.mesh.shape == (7, 9, 2)
        assert e.converged and 0 <= e.error_px <= 2 * CFG.tol_px and e.strength == 1.0
        assert isinstance(e.iterations, int) and e.iterations >= 0
        assert sorted(e.similarity) == sorted(e.slots)
    assert sorted(out[1].similarity) == [0, 1] and sorted(out[3].similarity) == [0]
    st = s.stats
    assert st.frames_in == st.frames_out == N and st.converged
    assert st.solves == {"sequential": N, "window": N, "per_frame": N, "full": 1}[mode]
    assert st.iterations > 0 and st.max_error_px == max(e.error_px for e in out)
    if mode == "full":  # one solve behind every frame
        assert all(e.iterations == st.iterations for e in out)
    else:  # one solve per emitted frame
        assert sum(e.iterations for e in out) == st.iterations


def test_streaming_warm_start_needs_fewer_iterations_than_a_cold_one():
    # each streaming solve starts from the last one, shifted: once the stream runs, a solve
    # costs fewer CG steps than the first (cold) one
    s = MeshSolver(CFG, "sequential", lookahead=2)
    out = []
    for fd in _clip(12):
        out += s.push(fd)
    out += list(s.finish())
    cold, warm = out[0].iterations, [e.iterations for e in out[1:-2]]
    assert max(warm) < cold


def test_finish_is_lazy_and_final():
    s = MeshSolver(CFG, "sequential", lookahead=3)
    for fd in _clip():
        s.push(fd)
    it = s.finish()
    assert s.stats.frames_out == N - 3  # nothing more solved before the rest is asked for
    assert [e.index for e in it] == [3, 4, 5]
    with pytest.raises(RuntimeError, match="after finish"):
        s.push(_clip(1)[0])
    with pytest.raises(RuntimeError, match="finish.. was called before"):
        s.finish()


def test_compact_frames_stream_like_frame_data():
    a = solve_meshes(CFG, _clip(), mode="sequential", lookahead=1)
    records = [compact_frame(CFG, FOCAL, [FACE_A, FACE_B] if t % 3 else [FACE_A]) for t in range(N)]
    b = solve_meshes(CFG, records, mode="sequential", lookahead=1)
    assert np.abs(a.meshes - b.meshes).max() < 2e-3


def test_past_and_lookahead_beyond_the_clip_are_clamped():
    # a 4-frame clip with lookahead 1000 solves blocks of 4 frames, not 1001, and says so
    frames = _clip(4)
    with pytest.warns(UserWarning, match="lookahead=1000 is longer than the clip"):
        s = MeshSolver(CFG, "sequential", lookahead=1000, n_frames=4)
    assert s.lookahead == 3 and s.block_shape() == 4 + CFG.tail  # K + 1 and the tail
    with pytest.warns(UserWarning, match="past=500"):
        w = MeshSolver(CFG, "window", past=500, lookahead=2, n_frames=4)
    assert w.past == 3
    out = [e.index for fd in frames for e in s.push(fd)]
    assert out == [0] and [e.index for e in s.finish()] == [1, 2, 3]
    assert s.stats.solves == 4
    # without the hint the stream's own length bounds the block
    u = MeshSolver(CFG, "sequential", lookahead=1000)
    for fd in frames:
        assert u.push(fd) == []
    assert len(list(u.finish())) == 4


@pytest.mark.parametrize("kw, match", [
    (dict(lookahead=math.nan), "lookahead"), (dict(lookahead=-1), "lookahead"),
    (dict(past=1.5), "past"), (dict(past=None), "past"), (dict(stride=0), "stride"),
    (dict(n_frames=-2), "n_frames"), (dict(mode="volume"), "mode"),
])
def test_bad_options_name_the_argument(kw, match):
    args = dict(mode="window", past=2, lookahead=2) | kw
    with pytest.raises(ValueError, match=match):
        MeshSolver(CFG, **args)


def test_bad_frames_are_refused_with_a_clear_error():
    s = MeshSolver(CFG, "sequential", lookahead=1)
    with pytest.raises(TypeError, match="frame 0: expected FrameData or CompactFrame"):
        s.push(np.zeros((7, 9, 2)))
    other = make_config("default", height=H, width=W, rows=5, cols=5)
    with pytest.raises(ValueError, match="5x5 mesh"):
        s.push(frame_data(other, FOCAL, [FACE_A]))
    fd = frame_data(CFG, FOCAL, [FACE_A, (FACE_A[0] + 1, 100.0, 60.0, 130.0, 92.0)])
    fd = dataclasses.replace(fd, face_ids=np.full_like(fd.face_ids, FACE_A[0]))  # made by hand
    with pytest.raises(ValueError, match="same track id"):
        s.push(fd)
    with pytest.raises(TypeError, match="Config"):
        MeshSolver({"height": H}, "full")
    with pytest.raises(ValueError, match="no frames"):
        MeshSolver(CFG, "full").finish()
