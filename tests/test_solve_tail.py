"""The streaming tail (`Config.tail`): each window or sequential block assumes `tail` more frames
after its lookahead, its last frame with the faces moved on at constant velocity
(`extrapolate`), so that the block's end is not free."""

import numpy as np
import pytest

from jaxwarp import make_config, metrics
from jaxwarp.energy import frame_data
from jaxwarp.solve import (BlockDriver, Held, MeshSolver, SlotAssigner, extrapolate, solve_meshes,
                           stream_length)
from jaxwarp.solve._gaps import MAX_GAP

H, W, FOCAL, N, K, TAIL = 120, 160, 70.0, 12, 2, 4
LINES = np.array([[0.0, 110.0, 70.0, 115.0], [150.0, 0.0, 155.0, 60.0], [60.0, 20.0, 60.0, 80.0]])
CFG = make_config("paper", height=H, width=W, rows=7, cols=9, accel=64.0)


def _clip(cfg, back: bool = True):
    # a face walking toward the corner (and back), 5 px a frame
    x = [30.0 - 5 * (min(t, N - t) if back else t) for t in range(N)]
    return [frame_data(cfg, FOCAL, [(0, 32.0 + x[t], 14.0, 62.0 + x[t], 50.0)], None, LINES)
            for t in range(N)]


def test_faces_move_on_at_constant_velocity():
    frames = _clip(CFG, back=False)
    got = extrapolate(CFG, frames[2], frames[4], 2, 3)
    assert len(got) == 3
    for j, fd in enumerate(got, start=1):
        want = frames[4 + j]  # the clip walks on at 5 px a frame
        np.testing.assert_allclose(fd.face_boxes, want.face_boxes, atol=1e-9)
        np.testing.assert_allclose(fd.face_weight, want.face_weight, rtol=1e-9)
        np.testing.assert_allclose(fd.face_member.sum(), want.face_member.sum(), rtol=0.1)
        np.testing.assert_array_equal(fd.line_coef, frames[4].line_coef)
    # a face seen only in the last frame stays where it is
    still = extrapolate(CFG, frame_data(CFG, FOCAL, [], None, LINES), frames[4], 2, 2)
    for fd in still:
        np.testing.assert_allclose(fd.face_boxes, frames[4].face_boxes)
        np.testing.assert_allclose(fd.face_member, frames[4].face_member)


def test_block_length():
    # K + 1 + tail once a window is full; the stream itself (bucketed, at most K + 1) before
    assert stream_length(8, 8, 9) == 17
    assert stream_length(8, 8, 1000) == 17
    assert stream_length(8, 0, 1000) == 9
    assert stream_length(8, 8, 5) == 8
    assert stream_length(2, 4, 2) == 2


@pytest.mark.parametrize("bad", [-1, 1.5, "4", True])
def test_tail_is_a_count(bad):
    with pytest.raises(ValueError, match="tail"):
        CFG.replace(tail=bad)


def test_each_block_predicts_its_tail():
    # frame n is the first frame of the minimiser over n .. n + K and `tail` frames predicted
    # from frames n + K - 2 and n + K, frames n - 1 and n - 2 held as emitted; near the clip's
    # end (no frame n + K at finish) nothing is predicted
    cfg = CFG.replace(tail=TAIL)
    frames = _clip(cfg)
    s = MeshSolver(cfg, "sequential", lookahead=K)
    assert s.block_shape() == K + 1 + TAIL
    out = []
    for fd in frames:
        out += s.push(fd)
    out += list(s.finish())
    assert [e.index for e in out] == list(range(N))
    a = SlotAssigner(reserve=MAX_GAP)
    slots = [a.assign(fd.face_ids.tolist()) for fd in frames]
    held = lambda m: Held(out[m].mesh - s.grid, out[m].theta, slots[m])  # noqa: E731
    d = BlockDriver(cfg)
    for n in range(N):
        hi = min(N, n + K + 1)
        extra = TAIL if hi == n + K + 1 else 0
        fr = frames[n:hi] + extrapolate(cfg, frames[hi - 3], frames[hi - 1], 2, extra)
        sl = slots[n:hi] + [slots[hi - 1]] * extra
        ref = d.solve(fr, sl, T=K + 1 + TAIL, before=held(n - 1) if n else None,
                      before2=held(n - 2) if n >= 2 else None)
        np.testing.assert_allclose(out[n].mesh - s.grid, ref.X[0], atol=2 * cfg.tol_px)


def test_the_tail_brings_the_stream_toward_the_whole_clip():
    frames = _clip(CFG, back=False)
    full = solve_meshes(CFG, frames, mode="full").meshes
    gap, wobble = {}, {}
    for tail in (0, TAIL):
        res = solve_meshes(CFG.replace(tail=tail), frames, mode="sequential", lookahead=K)
        assert res.converged and len(res.meshes) == N
        gap[tail] = float(np.abs(res.meshes - full).max())
        wobble[tail] = metrics.wobble(res.meshes)["p99"]
    # 0.27 against 0.57 px from full mode, wobble 0.104 against 0.131 px, when written
    assert gap[TAIL] < 0.7 * gap[0], gap
    assert wobble[TAIL] < 0.9 * wobble[0], wobble


def test_a_block_starts_from_the_last_blocks_prediction():
    # the frame that arrives was the last block's first predicted frame, and each predicted
    # frame was one of its predictions too: the block's warm start is what the last block
    # solved for every frame it held, the arrived frame included
    cfg = CFG.replace(tail=TAIL)
    s = MeshSolver(cfg, "sequential", lookahead=K)
    calls = []
    solve = s._driver.solve

    def spy(frames, slots, **kw):
        res = solve(frames, slots, **kw)
        calls.append((kw["warm"], res))
        return res

    s._driver.solve = spy
    for fd in _clip(cfg, back=False):
        s.push(fd)
    full = [(w, r) for w, r in calls if len(r.X) == K + 1 + TAIL]
    assert len(full) >= 3
    for (_, last), (warm, _) in zip(full, full[1:]):
        for j in range(K + TAIL):  # frame n + 1 + j was the last block's frame j + 1
            np.testing.assert_array_equal(warm[j][0], last.X[j + 1])
            np.testing.assert_array_equal(warm[j][1], last.theta[j + 1])
        np.testing.assert_array_equal(warm[-1][0], last.X[-1])  # past its end: its last frame
