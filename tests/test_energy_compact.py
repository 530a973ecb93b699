"""`CompactFrame`: the small per-frame record of full mode's first pass, and its round trip back to
`FrameData` (`expand(compact(...))`): the same arrays, the same solve."""

import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import (CompactFrame, as_frame_data, compact, compact_frame, expand, frame_data,
                            stack_block)
from jaxwarp.solve import solve_meshes

H, W = 120, 160
CFG = make_config("default", height=H, width=W, rows=13, cols=17)
FOCAL = 70.0
LINES = np.array([[0.0, 110.3, 70.1, 115.7], [150.2, 0.0, 155.9, 60.4], [60.0, 20.0, 60.0, 80.0],
                  [5.5, 5.5, 150.25, 30.125]])


def _mask(t: int) -> np.ndarray:
    """A soft-edged subject: a disc that moves, so the memberships are fractional."""
    yy, xx = np.mgrid[0:H, 0:W]
    return (xx - 40 - 3 * t) ** 2 + (yy - 40 - t) ** 2 < 30.0 ** 2


def _clip(n=6):
    faces = [[(0, 20.0 + 3 * t, 22.0 + t, 50.0 + 3 * t, 56.0 + t), (4, 110.0, 60.0, 140.0, 92.0)]
             for t in range(n)]
    lines = [LINES + 0.37 * t for t in range(n)]
    return faces, [_mask(t) for t in range(n)], lines


def test_round_trip_gives_the_frame_data_back():
    faces, masks, lines = _clip(1)
    fd = frame_data(CFG, FOCAL, faces[0], masks[0], lines[0])
    back = expand(CFG, compact(fd, lines[0]))
    np.testing.assert_array_equal(back.stereo, fd.stereo)  # recomputed from the focal
    np.testing.assert_array_equal(back.face_ids, fd.face_ids)
    np.testing.assert_array_equal(back.face_centre, fd.face_centre)
    np.testing.assert_array_equal(back.face_weight, fd.face_weight)
    # float32 membership: within one float32 rounding of the float64
    np.testing.assert_allclose(back.face_member, fd.face_member, rtol=0, atol=6e-8)
    assert 0 < fd.face_member.max() <= 1 and np.any((fd.face_member > 0) & (fd.face_member < 1))
    # float32 segments: the same pieces, their coefficients within float32 rounding of the px
    np.testing.assert_array_equal(back.line_quad, fd.line_quad)
    np.testing.assert_allclose(back.line_coef, fd.line_coef, atol=1e-5)
    np.testing.assert_allclose(back.line_normal, fd.line_normal, atol=1e-5)
    np.testing.assert_allclose(back.line_mid, fd.line_mid, atol=1e-4)  # for the line taper


def test_compact_frame_is_frame_data_kept_small():
    faces, masks, lines = _clip(1)
    cf = compact_frame(CFG, FOCAL, faces[0], masks[0], lines[0])
    assert isinstance(cf, CompactFrame) and cf.lines.dtype == np.float32
    fd = frame_data(CFG, FOCAL, faces[0], masks[0], lines[0])
    full = fd.stereo.nbytes + fd.face_member.nbytes + fd.line_coef.nbytes + fd.line_quad.nbytes
    assert cf.nbytes < full / 4
    assert isinstance(as_frame_data(CFG, cf), type(fd)) and as_frame_data(CFG, fd) is fd
    with pytest.raises(TypeError):
        as_frame_data(CFG, {"focal": 1.0})
    with pytest.raises(ValueError, match=r"\(L, 4\)"):
        compact_frame(CFG, FOCAL, faces[0], None, np.zeros((3, 3)))


def test_no_faces_no_lines():
    cf = compact_frame(CFG, FOCAL)
    fd = expand(CFG, cf)
    assert fd.num_faces == 0 and fd.num_pieces == 0 and fd.face_member.shape == (0, 13, 17)


def test_expanded_records_solve_the_same():
    faces, masks, lines = _clip()
    fds = [frame_data(CFG, FOCAL, f, m, l) for f, m, l in zip(faces, masks, lines)]
    back = [expand(CFG, compact(fd, l)) for fd, l in zip(fds, lines)]
    # the solver's input: the same float32 block (up to a rounding of the line rows)
    slots = [{0: 0, 4: 1}] * len(fds)
    ba, bb = (stack_block(CFG, f, slots, 8, 2, 2) for f in (fds, back))
    for name in ("dstereo", "fcen", "coh", "tlink"):
        np.testing.assert_array_equal(getattr(ba, name), getattr(bb, name), err_msg=name)
    for name in ("fw", "fscale"):  # one float32 rounding
        np.testing.assert_allclose(getattr(ba, name), getattr(bb, name), rtol=2.5e-7, atol=0,
                                   err_msg=name)
    np.testing.assert_allclose(ba.line_rows, bb.line_rows, rtol=0, atol=1e-3)  # of up to ~90
    # and the same meshes, solved well below the float32 rounding of the segments' effect
    cfg = CFG.replace(tol_px=5e-5, max_iters=4000)
    a = solve_meshes(cfg, fds, mode="full")
    b = solve_meshes(cfg, back, mode="full")
    assert np.abs(a.meshes - a.grid).max() > 1.0  # the faces really are corrected
    assert np.abs(a.meshes - b.meshes).max() < 1e-4
