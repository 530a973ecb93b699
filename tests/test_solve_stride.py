"""Streaming with a stride: one solve emits S frames, no frame waits longer than its lookahead,
and S = 1 is the one-frame-per-solve stream."""

import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import frame_data
from jaxwarp.solve import MeshSolver, collect, solve_meshes

H, W, FOCAL = 120, 160, 70.0
CFG = make_config("default", height=H, width=W, rows=7, cols=9)
FACE = (0, 12.0, 14.0, 42.0, 50.0)
N = 9


def _clip():
    # the face moves right by 4 px a frame
    return [frame_data(CFG, FOCAL, [(0, 12.0 + 4 * t, 14.0, 42.0 + 4 * t, 50.0)], None, None)
            for t in range(N)]


def _stream(stride, lookahead=2, mode="sequential"):
    st = MeshSolver(CFG, mode=mode, past=1, lookahead=lookahead, stride=stride)
    emitted, per_push = [], []
    for fd in _clip():
        out = st.push(fd)
        emitted += out
        per_push.append([e.index for e in out])
    rest = list(st.finish())
    return st, per_push, [e.index for e in rest], emitted + rest


def test_stride_emits_runs_without_extra_delay():
    st, per_push, last, emitted = _stream(stride=3, lookahead=2)
    # frame n + 2 arriving releases n, n + 1, n + 2 together: frame 2 arrives -> 0, 1, 2
    assert per_push == [[], [], [0, 1, 2], [], [], [3, 4, 5], [], [], [6, 7, 8]]
    assert last == []
    assert st.stats.solves == 3  # one solve per three frames
    assert len(emitted) == N and collect(emitted, st.grid).meshes.shape == (N, 7, 9, 2)


def test_stride_one_is_the_plain_stream():
    a = solve_meshes(CFG, _clip(), mode="sequential", lookahead=2)
    b = solve_meshes(CFG, _clip(), mode="sequential", lookahead=2, stride=1)
    np.testing.assert_array_equal(a.meshes, b.meshes)


def test_stride_first_frame_of_each_run_is_unchanged_and_the_rest_close():
    one = solve_meshes(CFG, _clip(), mode="sequential", lookahead=2)
    three = solve_meshes(CFG, _clip(), mode="sequential", lookahead=2, stride=3)
    # frame 0 is solved in the same window either way
    np.testing.assert_allclose(three.meshes[0], one.meshes[0], atol=1e-3)
    moved = np.abs(one.meshes - one.grid).max()
    assert moved > 1.0  # the face is corrected
    # the later frames of a run see less lookahead: close, not equal
    assert np.abs(three.meshes - one.meshes).max() < 0.25 * moved
    assert three.converged


def test_window_mode_takes_a_stride_too():
    st, per_push, last, _ = _stream(stride=2, lookahead=1, mode="window")
    emitted = [i for p in per_push for i in p] + last
    assert emitted == list(range(N))
    assert per_push[1] == [0, 1] and per_push[2] == []


@pytest.mark.parametrize("stride", [0, 4])
def test_stride_out_of_range_is_an_error(stride):
    with pytest.raises(ValueError, match="stride"):
        MeshSolver(CFG, mode="sequential", lookahead=2, stride=stride)
