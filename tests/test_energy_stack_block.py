"""stack_block: the weights folded into the padded Block (faces, coherence, temporal links)."""

import math

import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import frame_data, stack_block
from jaxwarp.solve import SlotAssigner

# paper weights: lambda_f 4, lambda_t 16, lambda_c 4, lambda_l 64; 16 x 12 px, 4 x 5 vertices
H, W, FOCAL = 12, 16, 10.0
CFG = make_config("paper", height=H, width=W, rows=4, cols=5)
RIGHT = (0, 11.0, 5.0, 15.0, 9.0)  # w = tanh(2 sqrt(26) / 10), region x in {12, 16}, y in {4, 8}
LEFT = (1, 1.0, 3.0, 5.0, 7.0)  # centre (3, 5): also r_k = sqrt(26)
W_K = math.tanh(2 * math.sqrt(26.0) / 10.0)


def _frames():
    f0 = frame_data(CFG, FOCAL, [RIGHT])
    f1 = frame_data(CFG, FOCAL, [LEFT, RIGHT])  # track 1 appears
    f2 = frame_data(CFG, FOCAL, [LEFT])  # track 0 leaves
    assigner = SlotAssigner()
    slots = [assigner.assign(fd.face_ids.tolist()) for fd in (f0, f1, f2)]
    return [f0, f1, f2], slots


def test_slots_follow_tracks():
    _, slots = _frames()
    assert slots == [{0: 0}, {1: 1, 0: 0}, {1: 1}]


def test_face_weights_folded_in():
    frames, slots = _frames()
    b = stack_block(CFG, frames, slots, T=4, F=2, K=1)
    fw = np.asarray(b.fw, np.float64)
    assert fw.shape == (4, 2, 4, 5)
    # fw = lambda_f w_k m: 4 * 0.7697867 = 3.0791466 on the 4 region vertices of RIGHT
    want = np.zeros((4, 5))
    want[1:3, 3:5] = 4.0 * W_K
    np.testing.assert_allclose(fw[0, 0], want, rtol=1e-6)
    np.testing.assert_allclose(fw[1, 0], want, rtol=1e-6)
    np.testing.assert_array_equal(fw[0, 1], 0.0)
    np.testing.assert_array_equal(fw[3], 0.0)  # the padded frame
    # fscale = lambda_f * scale where a face is, fempty = 1 where none is
    np.testing.assert_array_equal(np.asarray(b.fscale), [[4, 0], [4, 4], [0, 4], [0, 0]])
    np.testing.assert_array_equal(np.asarray(b.fempty), [[0, 1], [0, 0], [1, 0], [1, 1]])
    np.testing.assert_allclose(np.asarray(b.fcen)[1], [frames[1].face_centre[1],
                                                       frames[1].face_centre[0]], rtol=1e-6)
    # dstereo = M_u - grid
    np.testing.assert_allclose(np.asarray(b.dstereo)[0], frames[0].stereo - np.asarray(b.grid),
                               atol=1e-5)


def test_temporal_links_and_coherence():
    frames, slots = _frames()
    b = stack_block(CFG, frames, slots, T=4, F=2, K=1)
    # lambda_t on the links 0->1 and 1->2; none before frame 0 or into the padding
    np.testing.assert_array_equal(np.asarray(b.tlink), [0, 16, 16, 0])
    # lambda_c where the same track holds a slot in consecutive frames: track 0 (slot 0) at 0->1,
    # track 1 (slot 1) at 1->2
    np.testing.assert_array_equal(np.asarray(b.coh), [[0, 0], [4, 0], [0, 4], [0, 0]])


def test_previous_mesh_links_frame_zero():
    frames, slots = _frames()
    prev_x = np.full((4, 5, 2), 0.5)
    prev_theta = np.array([[1.1, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]])
    b = stack_block(CFG, frames, slots, T=4, F=2, K=1, prev_x=prev_x, prev_theta=prev_theta,
                    prev_tracks={0: 0})
    np.testing.assert_array_equal(np.asarray(b.tlink), [16, 16, 16, 0])
    np.testing.assert_array_equal(np.asarray(b.coh)[0], [4, 0])  # track 0 in slot 0 before too
    np.testing.assert_allclose(np.asarray(b.prev_x), prev_x)
    np.testing.assert_allclose(np.asarray(b.prev_theta), prev_theta, rtol=1e-6)
    # a different track in slot 0 before: no coherence
    b = stack_block(CFG, frames, slots, T=4, F=2, K=1, prev_x=prev_x, prev_theta=prev_theta,
                    prev_tracks={9: 0})
    np.testing.assert_array_equal(np.asarray(b.coh)[0], [0, 0])


def test_per_frame_block_has_no_temporal_terms():
    frames, slots = _frames()
    b = stack_block(CFG, frames, slots, T=4, F=2, K=1, prev_x=np.ones((4, 5, 2)),
                    temporal=False)
    np.testing.assert_array_equal(np.asarray(b.tlink), 0.0)
    np.testing.assert_array_equal(np.asarray(b.coh), 0.0)


def test_sizes_are_checked():
    frames, slots = _frames()
    with pytest.raises(ValueError, match="3 frames do not fit a block of 2"):
        stack_block(CFG, frames, slots, T=2, F=2, K=1)
    # two lines crossing in quad (0, 0) need 2 line rows there
    fd = frame_data(CFG, FOCAL, [], None, np.array([[0.5, 0.5, 3.5, 3.5], [0.5, 3.5, 3.5, 0.5]]))
    assert fd.pieces_per_quad == 2
    with pytest.raises(ValueError, match="line pieces in a quad do not fit"):
        stack_block(CFG, [fd], [{}], T=1, F=2, K=1)
    assert stack_block(CFG, [fd], [{}], T=1, F=2, K=2).line_rows.shape == (1, 3, 4, 2, 8)
