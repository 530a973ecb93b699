"""Gaps in a face track: a face whose box is missing for a few frames keeps its correction."""

import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import frame_data
from jaxwarp.projection import uniform_grid
from jaxwarp.solve import FaceRow, MeshSolver, SlotAssigner, fill_frame, solve_meshes
from jaxwarp.solve._gaps import _move_region

# a tiny mesh: 160 x 120 px, 7 x 9 vertices (20 px cells)
H, W, FOCAL = 120, 160, 70.0
# not normalised (weights per vertex), and without the second-difference term, whose default
# weight is per unit area: un-normalised on this 7 x 9 mesh it would tie every frame to the others
CFG = make_config("default", height=H, width=W, rows=7, cols=9, normalise=False, accel=0.0)
GRID = uniform_grid(H, W, 7, 9)


def _box(t):  # a face moving right by 4 px a frame, near the top-left corner
    return (0, 12.0 + 4 * t, 14.0, 42.0 + 4 * t, 50.0)


def _fd(faces):
    return frame_data(CFG, FOCAL, faces, None, None)


def test_a_region_moves_with_its_box():
    # a one-vertex region at (r, c) = (2, 3) moved by one cell right and one down
    m = np.zeros((7, 9))
    m[2, 3] = 1.0
    row = FaceRow(np.array([50.0, 30.0, 70.0, 50.0]), m)
    moved = _move_region(CFG, row, np.array([70.0, 50.0, 90.0, 70.0]))
    want = np.zeros((7, 9))
    want[3, 4] = 1.0
    np.testing.assert_allclose(moved, want, atol=1e-12)
    # and by half a cell: bilinear, split between the two vertices
    half = _move_region(CFG, row, np.array([60.0, 30.0, 80.0, 50.0]))
    assert half[2, 3] == pytest.approx(0.5) and half[2, 4] == pytest.approx(0.5)


def test_interpolation_halfway_and_hold_fading():
    a, b = _fd([_box(0)]), _fd([_box(4)])
    gap = _fd([])
    rows = {0: (0, FaceRow(np.array(_box(0)[1:]), a.face_member[0]))}
    after = {0: (4, FaceRow(np.array(_box(4)[1:]), b.face_member[0]))}
    # frame 2 of a gap 1 .. 3: the box halfway, the weight as frame_data gives that box
    filled, added = fill_frame(CFG, gap, 2, [0], rows.get, after.get)
    assert added == [0]
    np.testing.assert_allclose(filled.face_boxes[0], _box(2)[1:])
    ref = _fd([_box(2)])
    np.testing.assert_allclose(filled.face_weight, ref.face_weight, rtol=1e-12)
    np.testing.assert_allclose(filled.face_member.sum(), ref.face_member.sum(), rtol=0.05)
    # no frame after it known: the last box is held, its weight fading over hold + 1 frames
    held, added = fill_frame(CFG, gap, 2, [0], rows.get, lambda t: None, hold=3)
    np.testing.assert_allclose(held.face_boxes[0], _box(0)[1:])
    np.testing.assert_allclose(held.face_weight, a.face_weight * (1 - 2 / 4), rtol=1e-12)
    gone, added = fill_frame(CFG, gap, 5, [0], rows.get, lambda t: None, hold=3)
    assert added == [] and gone.num_faces == 0
    # a gap longer than max_gap is not filled
    far = {0: (30, FaceRow(np.array(_box(4)[1:]), b.face_member[0]))}
    _, added = fill_frame(CFG, gap, 2, [0], rows.get, far.get, max_gap=10, hold=0)
    assert added == []


def test_slots_wait_for_a_track_back_from_a_gap():
    a = SlotAssigner(reserve=3)
    assert a.assign([0, 1]) == {0: 0, 1: 1}
    assert a.assign([1]) == {1: 1}
    assert a.assign([1, 7]) == {1: 1, 7: 2}  # slot 0 is still track 0's
    assert a.assign([0, 1, 7]) == {0: 0, 1: 1, 7: 2}
    plain = SlotAssigner()
    plain.assign([0, 1])
    plain.assign([1])
    assert plain.assign([1, 7]) == {1: 1, 7: 0}


def _dropped_clip(n=9, drop=(3, 4)):
    return [_fd([] if t in drop else [_box(t)]) for t in range(n)]


@pytest.mark.parametrize("mode, kw", [("full", {}), ("sequential", dict(lookahead=3))])
def test_a_dropped_box_keeps_its_correction(mode, kw):
    clip = _dropped_clip()
    full = solve_meshes(CFG, [_fd([_box(t)]) for t in range(9)], mode=mode, **kw).meshes
    gaps = solve_meshes(CFG, clip, mode=mode, **kw).meshes
    bare = MeshSolver(CFG, mode, fill_gaps=False, **kw)
    out = [e for fd in clip for e in bare.push(fd)] + list(bare.finish())
    unfilled = np.stack([e.mesh for e in out])
    move = lambda m: np.abs(m - GRID).max(axis=(1, 2, 3))  # noqa: E731
    # with the gap filled the dropped frames are corrected about as much as with the boxes
    for t in (3, 4):
        assert move(gaps)[t] > 0.8 * move(full)[t]
        assert move(unfilled)[t] < move(gaps)[t]
    assert np.abs(gaps - full).max() < np.abs(unfilled - full).max()


def test_streaming_holds_a_gap_it_cannot_see_the_end_of():
    # sequential K = 0: the gap's end is never in view, so the last box is held, fading
    clip = _dropped_clip()
    s = MeshSolver(CFG, "sequential", lookahead=0, hold=2)
    out = [e for fd in clip for e in s.push(fd)] + list(s.finish())
    move = np.abs(np.stack([e.mesh for e in out]) - GRID).max(axis=(1, 2, 3))
    off = MeshSolver(CFG, "sequential", lookahead=0, fill_gaps=False)
    bare = [e for fd in clip for e in off.push(fd)] + list(off.finish())
    bare = np.abs(np.stack([e.mesh for e in bare]) - GRID).max(axis=(1, 2, 3))
    assert move[3] > bare[3] and move[4] > bare[4]
    # the filled face is the solver's own: the emitted similarities are the given faces'
    assert out[3].similarity == {} and sorted(out[5].similarity) == [0]


def test_per_frame_mode_fills_nothing():
    clip = _dropped_clip()
    res = solve_meshes(CFG, clip, mode="per_frame")
    np.testing.assert_array_equal(res.meshes[3], GRID)  # no face, no correction (Shih et al.)
