"""Normalised weights (`Config.normalise`): the face and temporal terms per unit area, the line
term per unit of length, so that the energy of one displacement field hardly depends on the mesh
density, and scales as the square of the frame size like the smoothness.

Frames of 64 x 48 px: the unit of length u = max(H, W) / 64 = 1 px.
"""

import math

import jax.numpy as jnp
import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import (frame_data, line_residual, piece_lengths, residuals, rows_bucket,
                            split_segments, stack_block, temporal_residual)
from jaxwarp.projection import uniform_grid

H, W = 48, 64


def _cfg(rows, cols, height=H, width=W, **kw):
    kw.setdefault("normalise", True)
    return make_config("paper", height=height, width=width, rows=rows, cols=cols, **kw)


def test_piece_lengths_by_hand():
    # one quad 8 x 6: (1, 1)-(7, 1) is 6 long, (0, 0)-(8, 6) is 10 long
    quad, coef, _ = split_segments(np.array([[1.0, 1.0, 7.0, 1.0], [0.0, 0.0, 8.0, 6.0]]), 6, 8, 2, 2)
    np.testing.assert_allclose(piece_lengths(coef, (8.0, 6.0)), [6.0, 10.0])
    # split at the quads of a 3 x 3 grid (4 x 3 cells): the diagonal in two halves of 5
    _, coef, _ = split_segments(np.array([[0.0, 0.0, 8.0, 6.0]]), 6, 8, 3, 3)
    np.testing.assert_allclose(piece_lengths(coef, (4.0, 3.0)), [5.0, 5.0])


def _line_energy(rows, cols, amp=0.5, normalise=True):
    """sum of squared line residuals of X_y(x) = amp sin(pi x / W) on the line y = 20."""
    cfg = _cfg(rows, cols, normalise=normalise)
    fd = frame_data(cfg, 50.0, [], None, np.array([[0.0, 20.0, 64.0, 20.0]]))
    block = stack_block(cfg, [fd], [{}], 1, 2, rows_bucket([fd]))
    g = uniform_grid(H, W, rows, cols)
    X = np.zeros((1, rows, cols, 2))
    X[0, ..., 1] = amp * np.sin(np.pi * g[..., 0] / W)
    return float(np.sum(np.asarray(line_residual(jnp.asarray(X, jnp.float32), block),
                                   np.float64) ** 2))


def test_line_energy_per_unit_length():
    # lambda_l u integral of (dX_n/ds)^2 ds = 64 * 1 * amp^2 pi^2 / (2 W)
    want = 64.0 * 0.25 * math.pi**2 / (2 * W)
    for rows, cols in ((7, 9), (13, 17), (25, 33), (49, 65)):
        np.testing.assert_allclose(_line_energy(rows, cols), want, rtol=0.03)
    # without the normalisation the same field's energy shrinks with the cell (x 1/8 from 8 px
    # cells to 1 px cells)
    ratio = _line_energy(7, 9, normalise=False) / _line_energy(49, 65, normalise=False)
    assert 7.0 < ratio < 9.0


def test_face_term_per_unit_area():
    # soft membership without a mask: sum_i m_i h_x h_y is the doubled box's area, 24 x 20
    box = [(0, 40.0, 10.0, 52.0, 20.0)]
    for rows, cols in ((7, 9), (13, 17), (25, 33), (49, 65)):
        cfg = _cfg(rows, cols, region_softness=1.0)
        fd = frame_data(cfg, 50.0, box)
        block = stack_block(cfg, [fd], [{0: 0}], 1, 2, 1)
        w_k = fd.face_weight[0]
        np.testing.assert_allclose(np.asarray(block.fw, np.float64).sum(), 4.0 * w_k * 24 * 20,
                                   rtol=1e-5)


def test_temporal_term_per_unit_area():
    # a uniform velocity v between two frames: energy lambda_t h_x h_y R C |v|^2 / u^2
    # = lambda_t (W + h_x)(H + h_y) |v|^2: the frame's area up to its border cells
    for rows, cols in ((7, 9), (25, 33)):
        cfg = _cfg(rows, cols)
        fds = [frame_data(cfg, 50.0) for _ in range(2)]
        block = stack_block(cfg, fds, [{}, {}], 2, 2, 1)
        X = np.zeros((2, rows, cols, 2))
        X[1] = (0.3, -0.4)
        e = float(np.sum(np.asarray(temporal_residual(jnp.asarray(X, jnp.float32), block),
                                    np.float64) ** 2))
        hx, hy = cfg.cell
        np.testing.assert_allclose(e, 16.0 * (W + hx) * (H + hy) * 0.25, rtol=1e-5)


def test_energy_scales_with_the_square_of_the_frame_size():
    # the same scene at 64 x 48 and 128 x 96 (same mesh counts, everything twice as large, the
    # displacement too): every term's energy is 4x, as the smoothness's is
    out = []
    for s in (1, 2):
        cfg = _cfg(13, 17, height=H * s, width=W * s, region_softness=1.0, anchor=0.3)
        g = uniform_grid(H * s, W * s, 13, 17)
        faces = [(0, 40.0 * s, 10.0 * s, 52.0 * s, 20.0 * s)]
        lines = np.array([[0.0, 20.0, 64.0, 38.0], [5.0, 47.0, 60.0, 1.0]]) * s
        fds = [frame_data(cfg, 50.0 * s, faces, None, lines) for _ in range(2)]
        block = stack_block(cfg, fds, [{0: 0}, {0: 0}], 2, 2, rows_bucket(fds))
        X = np.stack([np.sin(g[..., ::-1] / (9.0 * s)) * s, np.cos(g / (7.0 * s)) * s])
        theta = np.tile(np.array([1.02, 0.01, 0.3 * s, -0.2 * s]), (2, 2, 1))
        res = residuals((jnp.asarray(X, jnp.float32), jnp.asarray(theta, jnp.float32)), block, cfg)
        # face, smoothness (2), bending (2), temporal, lines; the scale, boundary and coherence
        # residuals are not normalised (the coherence and boundary weights are the solver's)
        assert cfg.anchor > 0  # the anchor term (ours) is last, per unit area
        names = ["face", "smooth_h", "smooth_v", "edge_h", "edge_v", "temporal", "line", "anchor"]
        picks = [res[0], res[2], res[3], res[4], res[5], res[8], res[10], res[-1]]
        out.append({n: float(np.sum(np.asarray(r, np.float64) ** 2)) for n, r in zip(names, picks)})
    for name in out[0]:
        assert out[0][name] > 0, name
        np.testing.assert_allclose(out[1][name] / out[0][name], 4.0, rtol=2e-3, err_msg=name)


def test_paper_weights_are_not_normalised():
    cfg = make_config("paper", height=H, width=W)
    assert not cfg.normalise and cfg.line_taper_inner == cfg.line_taper_outer == 0
    fds = [frame_data(cfg, 50.0) for _ in range(2)]
    block = stack_block(cfg, fds, [{}, {}], 2, 2, 1)
    np.testing.assert_array_equal(np.asarray(block.tlink), [0.0, 16.0])


@pytest.mark.parametrize("shape", [(480, 640), (1080, 1920)])
def test_default_mesh_sees_the_preset_numbers(shape):
    # u is the default mesh's cell: its per-vertex temporal weight is lambda_t itself
    cfg = make_config("default", height=shape[0], width=shape[1])
    fds = [frame_data(cfg, 500.0) for _ in range(2)]
    block = stack_block(cfg, fds, [{}, {}], 2, 2, 1)
    hx, hy = cfg.cell
    np.testing.assert_allclose(float(block.tlink[1]), cfg.temporal * hx * hy / (max(shape) / 64) ** 2,
                               rtol=1e-6)
    assert abs(hx - max(shape) / 64) < 1e-9 and abs(hy / hx - 1) < 0.02
