"""normal_mv is J^T J of `jaxwarp.energy.residuals`; the preconditioners are symmetric positive
definite, "h0" is exact on the face-free, line-free part H0 and the multigrid on a mesh that is its
own coarsest level (lines and held links included). With the second-difference term
(`Config.accel`) the solve's whole operator, frames held two before and two after included, is
J^T J of the solve's residuals, and "h0" is still exact on H0."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxwarp import make_config
from jaxwarp.energy import frame_data, residuals, rows_bucket, stack_block
from jaxwarp.solve import SlotAssigner, face_rel, make_preconditioner, normal_mv
from jaxwarp.solve import _core
from jaxwarp.solve._normal import free_mask, theta_blocks

H, W, R, C, FOCAL = 12, 16, 4, 5, 10.0
T, F = 3, 2
# default weights (soft regions, lambda_b = 1024) with lambda_s, lambda_e changed so that a
# mix-up of the two would show
# per-vertex weights (lambda_t is the link weight) and no line taper (every piece weighs lambda_l)
# and the anchor term on (lambda_0 = 0.3)
CFG = make_config("default", height=H, width=W, rows=R, cols=C, smooth=0.75, edge=3.0,
                  normalise=False, line_taper_inner=0.0, line_taper_outer=0.0, accel=0.0,
                  anchor=0.3)


@pytest.fixture
def x64():
    """float64 for this test only."""
    with jax.enable_x64(True):
        yield


CFG_A = CFG.replace(accel=7.0)  # the second-difference term on


def _block(faces=True, lines=True, cfg=CFG, n=T):
    """3 frames: two faces (one leaves), a mask, lines with two pieces in one quad, a fixed
    previous mesh and similarities (tlink[0] and coh[0] on); with `cfg.accel` also the mesh two
    before (alink[0] on). `n` < 3 keeps the first n frames only (the rest padding)."""
    mask = np.zeros((H, W), bool)
    mask[1:12, :] = True
    mask[:, 7:9] = False  # a gap between the faces: fractional memberships
    boxes = [[(0, 11.0, 5.0, 15.0, 9.0), (1, 1.0, 3.0, 5.0, 7.0)],
             [(0, 10.5, 5.0, 14.5, 9.0), (1, 1.5, 3.0, 5.5, 7.0)],
             [(1, 2.0, 3.0, 6.0, 7.0)]]
    segs = np.array([[0.5, 1.0, 7.5, 3.0], [1.0, 3.5, 7.0, 1.0], [9.0, 11.0, 15.0, 10.0]])
    fds = [frame_data(cfg, FOCAL + t, boxes[t] if faces else [], mask, segs if lines else None)
           for t in range(n)]
    assigner = SlotAssigner()
    slots = [assigner.assign(fd.face_ids.tolist()) for fd in fds]
    rng = np.random.default_rng(8)
    prev_x = rng.normal(size=(R, C, 2))
    prev_theta = np.array([[1.05, 0.02, 0.3, -0.2], [0.97, -0.01, 0.0, 0.1]])
    prev2_x = rng.normal(size=(R, C, 2))
    return stack_block(cfg, fds, slots, T, F, rows_bucket(fds), prev_x=prev_x,
                       prev_theta=prev_theta, prev_tracks={0: 0, 1: 1} if faces else None,
                       prev2_x=prev2_x, dtype=jnp.float64)


def _random_y(seed):
    rng = np.random.default_rng(seed)
    return (jnp.asarray(rng.normal(size=(T, R, C, 2))), jnp.asarray(rng.normal(size=(T, F, 4))))


def test_block_has_every_term(x64):
    b = _block()
    assert float(jnp.min(b.tlink)) == CFG.temporal  # links prev->0, 0->1 and 1->2
    assert float(b.coh[0, 0]) > 0 and float(b.coh[1, 1]) > 0 and float(b.coh[2, 0]) == 0
    fw = np.asarray(b.fw)
    assert np.any((fw > 0) & (fw < fw.max()))  # soft, weighted membership
    # some quad holds pieces of two lines (two line rows)
    assert b.line_rows.shape[3] == 2
    assert np.any(np.all(np.any(np.asarray(b.line_rows) != 0, axis=-1), axis=-1))


@jax.jit
def _both(block, v):
    """(J^T J v from the residuals by linearize + transpose, normal_mv(v)), in one compiled call.

    The energy is quadratic, so J does not depend on the point it is taken at (here v)."""
    _, jvp = jax.linearize(lambda y: residuals(y, block, CFG), v)
    want = jax.linear_transpose(jvp, v)(jvp(v))[0]
    got = normal_mv(v, block, CFG, face_rel(block))
    return want, got


def test_equals_jtj_of_the_residuals(x64):
    block = _block()
    for seed in (1, 2):
        want, got = _both(block, _random_y(seed))
        for g, w in zip(got, want):
            assert g.dtype == jnp.float64
            np.testing.assert_allclose(np.asarray(g), np.asarray(w), rtol=1e-10, atol=1e-9)


def test_equals_jtj_in_float32():
    # the solver's own precision: the same operator up to float32 rounding
    with jax.enable_x64(True):
        b64 = _block()
        v64 = _random_y(3)
    block = jax.tree.map(lambda a: a.astype(jnp.float32) if a.dtype == jnp.float64 else a, b64)
    want, got = _both(block, jax.tree.map(lambda a: a.astype(jnp.float32), v64))
    for g, w in zip(got, want):
        assert g.dtype == jnp.float32
        scale = float(jnp.max(jnp.abs(w)))
        np.testing.assert_allclose(np.asarray(g), np.asarray(w), rtol=0, atol=1e-5 * scale)


def test_theta_blocks_are_the_diagonal_blocks(x64):
    # column j of the (t, k) block is the theta part of J^T J e at (t, k) when e = unit (t, k, j)
    block = _block()
    rel = face_rel(block)
    got = np.asarray(jax.jit(theta_blocks)(block, rel))
    mv = lambda th: normal_mv((jnp.zeros((T, R, C, 2)), th), block, CFG, rel)[1]  # noqa: E731
    basis = np.eye(T * F * 4).reshape(-1, T, F, 4)
    cols = np.asarray(jax.jit(jax.vmap(mv))(jnp.asarray(basis))).reshape(T, F, 4, T, F, 4)
    for t in range(T):
        for k in range(F):
            # cols[t, k, j] is J^T J e_(t,k,j); its (t, k) part is the block's column j
            np.testing.assert_allclose(got[t, k], cols[t, k, :, t, k].T, rtol=1e-10, atol=1e-9)


def _mask(cfg, y):
    m = np.asarray(free_mask(cfg, jnp.float64))
    return (y[0] * m, y[1])


@pytest.mark.parametrize("kind", ["mg", "h0"])
@pytest.mark.parametrize("border", ["exact", "soft"])
def test_preconditioner_is_symmetric_positive_definite(x64, kind, border):
    cfg = CFG.replace(border=border, preconditioner=kind)

    @jax.jit
    def forms(block, u, v):
        M = make_preconditioner(block, cfg, face_rel(block))
        dot = lambda a, b: sum(jnp.vdot(x, y) for x, y in zip(a, b))  # noqa: E731
        return dot(u, M(v)), dot(M(u), v), dot(u, M(u)), dot(v, M(v))

    u, v = _mask(cfg, _random_y(4)), _mask(cfg, _random_y(5))
    uMv, Muv, uMu, vMv = map(float, forms(_block(), u, v))
    np.testing.assert_allclose(uMv, Muv, rtol=1e-10)
    assert uMu > 0 and vMv > 0


@pytest.mark.parametrize("border", ["exact", "soft"])
def test_preconditioner_inverts_h0_exactly(x64, border):
    # no faces, no lines: J^T J is H0 (smoothness, bending, boundary, anchor, temporal with the
    # prev link)
    # on X and the identity pin on theta, and the "h0" M is its exact inverse (on the free
    # unknowns with the exact border)
    cfg = CFG.replace(border=border, preconditioner="h0")
    block = _block(faces=False, lines=False)
    assert float(jnp.sum(block.fw)) == 0.0 and float(block.tlink[0]) > 0
    y = _mask(cfg, _random_y(6))

    @jax.jit
    def m_h(block, y):
        rel = face_rel(block)
        return make_preconditioner(block, cfg, rel)(normal_mv(y, block, cfg, rel))

    for g, w in zip(m_h(block, y), y):
        np.testing.assert_allclose(np.asarray(g), np.asarray(w), rtol=1e-8, atol=1e-8)


@pytest.mark.parametrize("border", ["exact", "soft"])
def test_multigrid_inverts_the_vertex_block_with_lines_and_held_links(x64, border):
    # 4 x 5 is small enough to be the multigrid's coarsest level, solved exactly: with lines (no
    # faces) and links to a frame held after the block, M is the exact inverse of J^T J
    cfg = CFG.replace(border=border, preconditioner="mg")
    block = _block(faces=False, lines=True)
    y = _mask(cfg, _random_y(7))
    after_tl = jnp.zeros(T).at[T - 1].set(cfg.temporal)
    after_coh = jnp.zeros((T, F)).at[T - 1, 0].set(cfg.coherence)

    @jax.jit
    def m_h(block, y):
        rel = face_rel(block)
        out, out_th = normal_mv(y, block, cfg, rel)
        out = out + after_tl[:, None, None, None] * y[0]
        out_th = out_th + after_coh[..., None] * jnp.array([2.0, 2.0, 1.0, 1.0]) * y[1]
        M = make_preconditioner(block, cfg, rel, after_tlink=after_tl, after_coh=after_coh)
        return M((out, out_th))

    for g, w in zip(m_h(block, y), y):
        np.testing.assert_allclose(np.asarray(g), np.asarray(w), rtol=1e-8, atol=1e-8)


def _after(block, cfg, n, seed=9):
    """Frames held one and two after the block's n frames (alink on both triples)."""
    rng = np.random.default_rng(seed)
    theta = np.array([[1.02, 0.01, -0.3, 0.2], [0.99, 0.0, 0.1, 0.0]])
    return _core.held_after(block, cfg, n, rng.normal(size=(R, C, 2)), theta, {1: 1}, {1: 1},
                            x2=rng.normal(size=(R, C, 2)), before=True)


@pytest.mark.parametrize("n", [3, 1])
def test_with_accel_and_held_frames_equals_jtj_of_the_residuals(x64, n):
    # the solve's operator (_core._mv: normal_mv and the links to the frames held after) is
    # J^T J of the solve's residuals (_core._fn), the second differences reaching two frames
    # before the block and two after it; n = 1: the triple prev, frame 0, held-after frame
    block = _block(cfg=CFG_A, n=n)
    after = _after(block, CFG_A, n)
    al, aa = np.asarray(block.alink), np.asarray(after.alink)
    assert al[0] > 0 and (al[1] > 0) == (n >= 2) and np.all(al[n:] == 0)
    assert aa[0, n - 1] > 0 and aa[1, n - 1] > 0 and np.count_nonzero(aa) == 2

    @jax.jit
    def both(block, after, v):
        _, jvp = jax.linearize(lambda y: _core._fn(y, (block, after), CFG_A), v)
        want = jax.linear_transpose(jvp, v)(jvp(v))[0]
        data = _core._make_data(block, CFG_A, None, after)
        return want, _core._mv(v, data, CFG_A)

    for seed in (1, 2):
        want, got = both(block, after, _random_y(seed))
        for g, w in zip(got, want):
            np.testing.assert_allclose(np.asarray(g), np.asarray(w), rtol=1e-10, atol=1e-9)
    # the term is really in it: without it the operator differs
    base = normal_mv(_random_y(1), _block(n=n), CFG, face_rel(_block(n=n)))[0]
    assert float(jnp.max(jnp.abs(base - got[0]))) > 1.0


@pytest.mark.parametrize("border", ["exact", "soft"])
def test_h0_with_accel_is_exact_with_held_frames(x64, border):
    # no faces, no lines: the "h0" M inverts the vertex block exactly, the second differences
    # (pentadiagonal in time) and the links to the frames held after included
    cfg = CFG_A.replace(border=border, preconditioner="h0")
    block = _block(faces=False, lines=False, cfg=cfg)
    after = _after(block, cfg, T)
    y = _mask(cfg, _random_y(6))

    @jax.jit
    def m_h(block, after, y):
        data = _core._make_data(block, cfg, None, after)
        return data.precond(_core._mv(y, data, cfg))

    for g, w in zip(m_h(block, after, y), y):
        np.testing.assert_allclose(np.asarray(g), np.asarray(w), rtol=1e-8, atol=1e-8)


@pytest.mark.parametrize("kind", ["mg", "h0"])
def test_preconditioner_with_accel_is_symmetric_positive_definite(x64, kind):
    cfg = CFG_A.replace(preconditioner=kind)
    block = _block(cfg=cfg)
    after = _after(block, cfg, T)

    @jax.jit
    def forms(block, after, u, v):
        M = _core._make_data(block, cfg, None, after).precond
        dot = lambda a, b: sum(jnp.vdot(x, y) for x, y in zip(a, b))  # noqa: E731
        return dot(u, M(v)), dot(M(u), v), dot(u, M(u))

    u, v = _mask(cfg, _random_y(4)), _mask(cfg, _random_y(5))
    uMv, Muv, uMu = map(float, forms(block, after, u, v))
    np.testing.assert_allclose(uMv, Muv, rtol=1e-10)
    assert uMu > 0
