"""Full mode on a clip longer than one block: block Gauss-Seidel with both neighbours held and a
coarse correction in time converges to the single joint block; it emits block by block."""

import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import compact_frame, frame_data
from jaxwarp.projection import focal_from_fov, uniform_grid
from jaxwarp.solve import (BlockDriver, MeshSolver, SlotAssigner, solve_meshes,
                           time_bucket)
from jaxwarp.solve._gaps import MAX_GAP

H, W, N = 480, 640, 150
# The paper's weights on a coarse mesh, so that a 150-frame joint block solves in seconds
CFG = make_config("paper", height=H, width=W, rows=13, cols=17)
BLOCK = 32  # short blocks: five of them, and a coarse problem on every second frame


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
def joint(clip):
    """The single joint block over the whole clip, solved directly by the driver."""
    fds = clip[0]
    a = SlotAssigner(reserve=MAX_GAP)  # as the solver's: a track's slot waits for it a while
    slots = [a.assign(fd.face_ids.tolist()) for fd in fds]
    res = BlockDriver(CFG).solve(fds, slots, T=time_bucket(N))
    return uniform_grid(H, W, 13, 17) + res.X, slots


def _full(frames, **kw):
    s = MeshSolver(CFG, "full", n_frames=len(frames), **kw)
    for fd in frames:
        s.push(fd)
    return s, list(s.finish())


def test_a_clip_up_to_one_block_is_the_joint_block(clip, joint):
    s, out = _full(clip[0], block=N)
    meshes = np.stack([e.mesh for e in out])
    np.testing.assert_allclose(meshes, joint[0], rtol=0, atol=1e-4)  # the same solve
    assert s.stats.solves == 1 and [e.index for e in out] == list(range(N))
    assert [e.slots for e in out] == joint[1]


def test_long_full_mode_matches_the_joint_block(clip, joint):
    s, out = _full(clip[0], block=BLOCK)
    meshes = np.stack([e.mesh for e in out])
    assert np.abs(joint[0] - uniform_grid(H, W, 13, 17)).max() > 5.0  # real work
    diff = np.abs(meshes - joint[0]).max()
    print(f"Gauss-Seidel + coarse correction vs joint: {diff:.4f} px, {s.stats}")
    assert diff <= 0.01
    st = s.stats
    assert st.solves > N // BLOCK and st.converged and all(e.converged for e in out)
    assert st.coarse_change and st.sweep_change[-1] < 0.02  # the cycles converged
    assert all(e.error_px >= 0 for e in out)
    assert [e.slots for e in out] == joint[1]


def test_long_full_mode_matches_the_joint_block_with_accel(clip):
    # with the second-difference term (`Config.accel`) each block holds two frames each way
    # (the triples crossing its ends) and the coarse step scales lambda_a: the same fixed point
    cfg = CFG.replace(accel=64.0)
    fds = [frame_data(cfg, clip[2], clip[1][t], None, _lines(t)) for t in range(N)]
    a = SlotAssigner(reserve=MAX_GAP)
    slots = [a.assign(fd.face_ids.tolist()) for fd in fds]
    joint = BlockDriver(cfg).solve(fds, slots, T=time_bucket(N))
    s = MeshSolver(cfg, "full", n_frames=N, block=BLOCK)
    for fd in fds:
        s.push(fd)
    out = list(s.finish())
    grid = uniform_grid(H, W, 13, 17)
    meshes = np.stack([e.mesh for e in out])
    diff = np.abs(meshes - (grid + joint.X)).max()
    print(f"with accel: Gauss-Seidel + coarse correction vs joint: {diff:.4f} px, {s.stats}")
    assert joint.converged and diff <= 0.01
    assert s.stats.converged and s.stats.sweep_change[-1] < 0.02


def test_plain_sweeps_alone_do_not_get_there(clip, joint):
    # without the coarse correction's help (one cycle) the same blocks stay well away: the
    # coarse step is what makes long full mode exact
    s, out = _full(clip[0], block=BLOCK, cycles=1)
    one = np.abs(np.stack([e.mesh for e in out]) - joint[0]).max()
    s, out = _full(clip[0], block=BLOCK)
    assert np.abs(np.stack([e.mesh for e in out]) - joint[0]).max() < 0.5 * one


def test_full_mode_emits_block_by_block(clip):
    s = MeshSolver(CFG, "full", block=BLOCK)
    for fd in clip[0][:100]:
        assert s.push(fd) == []  # full mode emits nothing before finish()
    it = s.finish()
    first = next(it)
    solves_then = s.stats.solves
    rest = list(it)
    assert first.index == 0 and [e.index for e in rest] == list(range(1, 100))
    assert s.stats.solves > solves_then  # the last sweep went on after the first frame came out


def test_long_clips_in_windows(clip, joint):
    # a clip longer than a window is solved window by window, each with a lookahead past the
    # frames it emits; with enough overlap the windows join up to the joint solve
    s, out = _full(clip[0], block=BLOCK, window=96, overlap=64)
    diff = np.abs(np.stack([e.mesh for e in out]) - joint[0]).max()
    print(f"windows of 96 (64 lookahead) vs joint: {diff:.4f} px")
    assert [e.index for e in out] == list(range(N)) and diff <= 0.05


def test_compact_records_solve_like_frame_data(clip):
    fds, faces, focal = clip
    n = 70
    records = [compact_frame(CFG, focal, faces[t], None, _lines(t)) for t in range(n)]
    _, a = _full(fds[:n], block=BLOCK)
    _, b = _full(records, block=BLOCK)
    for ea, eb in zip(a, b):
        assert np.abs(ea.mesh - eb.mesh).max() < 2e-3  # float32 records; tol_px 1e-3


def test_short_blocks_converge_to_the_joint_block(clip):
    fds = clip[0][:70]
    s = MeshSolver(CFG, "full", n_frames=len(fds), block=32)
    for fd in fds:
        s.push(fd)
    got = list(s.finish())
    assert [e.index for e in got] == list(range(70))
    res = solve_meshes(CFG, fds, mode="full")  # one block (70 <= 128 frames)
    meshes = np.stack([e.mesh for e in got])
    assert meshes.shape == res.meshes.shape
    assert np.abs(meshes - res.meshes).max() <= 0.01  # blocks of 32 converge to the joint block
    assert [dict(e.slots) for e in got] == res.slots


def test_bad_block_sizes():
    with pytest.raises(ValueError, match="block"):
        MeshSolver(CFG, "full", block=1)
    with pytest.raises(ValueError, match="no frames"):
        MeshSolver(CFG, "full").finish()
    with pytest.raises(ValueError, match="overlap"):
        MeshSolver(CFG, "full", window=64, overlap=64)
