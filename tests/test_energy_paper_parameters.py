"""`paper_parameters`: our energy in the paper's similarity variables is the same function.

Ours writes each face's similarity about the face centre (S (u - u_bar) + u_bar + t); the paper
prints S u + t about the image origin. bench/solve.py times LSMR in both, so the change of variables
must be exact: the same similarity targets, the same minimum, and the (a, b, t_paper) that
`solve_meshes` reports (`paper_similarity`) equal to the paper's variables at that minimum.
"""

import jax
import jax.numpy as jnp
import numpy as np
import scipy.sparse.linalg as spla

from jaxwarp import make_config
from jaxwarp.energy import frame_data, rows_bucket, similarity_target, stack_block
from jaxwarp.testing import assemble, paper_parameters, unflatten
from jaxwarp.solve import SlotAssigner
from jaxwarp.solve import paper_similarity

H, W, FOCAL = 120, 160, 70.0
# the soft border: the whole energy is one least-squares problem (the exact border removes
# unknowns; the change of variables is the same either way)
CFG = make_config("default", height=H, width=W, rows=7, cols=9, border="soft")
BOXES = [
    [(0, 12.0, 14.0, 42.0, 50.0), (1, 112.0, 60.0, 140.0, 92.0)],
    [(0, 15.0, 14.0, 45.0, 50.0), (1, 110.0, 61.0, 138.0, 93.0)],
]
LINES = np.array([[0.0, 110.0, 70.0, 115.0], [150.0, 0.0, 155.0, 60.0]])


def _block():
    fds = [frame_data(CFG, FOCAL, BOXES[t], None, LINES) for t in range(2)]
    sa = SlotAssigner()
    slots = [sa.assign(fd.face_ids.tolist()) for fd in fds]
    with jax.enable_x64(True):
        return stack_block(CFG, fds, slots, 2, 2, rows_bucket(fds), dtype=jnp.float64)


def _to_ours(Q, h, y_paper):
    return Q @ y_paper + h


def test_same_similarity_targets():
    block = _block()
    A, b = assemble(block, CFG)
    _, _, Q, h = paper_parameters(A, b, block)
    rng = np.random.default_rng(0)
    y_paper = rng.normal(size=A.shape[1])
    _, th_paper = unflatten(y_paper, block)
    _, th_ours = unflatten(_to_ours(Q, h, y_paper), block)
    u = np.asarray(block.grid + block.dstereo)  # (T, R, C, 2) absolute stereographic positions
    with jax.enable_x64(True):
        ours = np.asarray(similarity_target(jnp.asarray(th_ours), jnp.asarray(u),
                                            jnp.asarray(block.fcen)))
    # the paper's S u + t, about the origin, with S = [[a, b], [-b, a]]
    a, bb, tx, ty = (th_paper[..., j][:, :, None, None] for j in range(4))
    x, y = u[:, None, ..., 0], u[:, None, ..., 1]  # (T, 1, R, C)
    paper = np.stack([a * x + bb * y + tx, -bb * x + a * y + ty], axis=-1)
    np.testing.assert_allclose(ours, paper, rtol=0, atol=1e-9)


def test_same_energy_and_same_minimum():
    block = _block()
    A, b = assemble(block, CFG)
    Ap, bp, Q, h = paper_parameters(A, b, block)
    y_paper = np.random.default_rng(1).normal(size=A.shape[1])
    e_ours = np.linalg.norm(A @ _to_ours(Q, h, y_paper) - b)
    e_paper = np.linalg.norm(Ap @ y_paper - bp)
    assert abs(e_ours - e_paper) <= 1e-12 * e_ours

    y_ours = spla.spsolve((A.T @ A).tocsc(), A.T @ b)
    yp = spla.spsolve((Ap.T @ Ap).tocsc(), Ap.T @ bp)
    np.testing.assert_allclose(_to_ours(Q, h, yp), y_ours, rtol=0, atol=1e-6)

    # what solve_meshes reports as the paper's (a, b, t) is the paper-variable minimum
    _, th_ours = unflatten(y_ours, block)
    _, th_paper = unflatten(yp, block)
    cen = np.asarray(block.fcen)
    for t in range(th_ours.shape[0]):
        for k in range(th_ours.shape[1]):
            np.testing.assert_allclose(paper_similarity(th_ours[t, k], cen[t, k]),
                                       th_paper[t, k], rtol=0, atol=1e-6)
