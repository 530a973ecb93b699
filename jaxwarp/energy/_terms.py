"""The energy's terms as pure residual functions.

Unknowns: the displacement X = V - P of every vertex from the uniform source grid P, shape
(T, R, C, 2), and one similarity theta = (a, b, t_x, t_y) per face slot per frame, shape (T, F, 4).
Each function returns the weighted residuals sqrt(lambda) * r of one term, so that the energy is
the sum of their squares. The weights are folded into the `Block` (see `stack_block`), except the
spatial weights, which come from the `Config`.

A similarity is written about its face's centre u_bar (DESIGN.md): the face's target is
S_k (u_i - u_bar_k) + u_bar_k + t_k with S_k = [[a, b], [-b, a]]. This is Eq. face_term with
t_paper = t_k + u_bar_k - S_k u_bar_k, and keeps the columns of a and b on the scale of a face's
radius instead of the scale of its distance from the image origin.
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from .._config import Config
from ._data import Block
from ._weights import anchor_weight

__all__ = [
    "face_residual",
    "scale_residual",
    "smoothness_residual",
    "edge_bending_residual",
    "boundary_residual",
    "anchor_residual",
    "temporal_residual",
    "accel_residual",
    "coherence_residual",
    "line_residual",
    "residuals",
    "similarity_target",
    "quad_corners",
]


def similarity_target(theta, stereo, fcen):
    """S_k (u_i - u_bar_k) + u_bar_k + t_k for every slot: (T, F, R, C, 2).

    theta (T, F, 4), stereo (T, R, C, 2) absolute stereographic positions u_i, fcen (T, F, 2).
    """
    a, b, tx, ty = (theta[..., j][:, :, None, None] for j in range(4))
    rel = stereo[:, None] - fcen[:, :, None, None, :]
    rx, ry = rel[..., 0], rel[..., 1]
    x = a * rx + b * ry + fcen[..., 0][:, :, None, None] + tx
    y = -b * rx + a * ry + fcen[..., 1][:, :, None, None] + ty
    return jnp.stack([x, y], axis=-1)


def face_residual(X, theta, block: Block):
    """Eq. face_term, first part: sqrt(lambda_f w_k m_ki) (v_i - (S_k u_i' + t_k)), (T, F, R, C, 2).

    v_i = p_i + X_i; u_i' = u_i - u_bar_k; m_ki is vertex i's membership in face k's region
    (binary in the paper; soft by default, see `Config.region_softness`). With
    `Config.normalise` the weight carries the vertex's area too (`face_vertex_weights`).
    """
    V = block.grid + X
    target = similarity_target(theta, block.grid + block.dstereo, block.fcen)
    return jnp.sqrt(block.fw)[..., None] * (V[:, None] - target)


def scale_residual(theta, block: Block):
    """Eq. face_term, second part: sqrt(lambda_f w_s) (a_k - s_t) with s_t = 1, (T, F).

    Empty slots get sqrt(1) (theta - identity) instead, which pins their unused similarity.
    With `Config.normalise` w_s carries the face region's second moment (`face_scale_weights`).
    """
    ident = jnp.array([1.0, 0.0, 0.0, 0.0], dtype=theta.dtype)
    scale = jnp.sqrt(block.fscale) * (theta[..., 0] - 1.0)
    pin = block.fempty[..., None] * (theta - ident)
    return jnp.concatenate([scale[..., None], pin], axis=-1)


def smoothness_residual(X, cfg: Config):
    """E_s = sum_i sum_{j in N(i)} ||(v_i - v_j) - (p_i - p_j)||^2 on the displacement.

    The paper prints ||v_i - v_j||^2, which pulls the mesh inward; on the displacement a video
    with no faces gives the identity exactly. The double sum counts each edge twice, hence
    sqrt(2 lambda_s). Returns (horizontal edges (T, R, C-1, 2), vertical edges (T, R-1, C, 2)).
    """
    w = math.sqrt(2.0 * cfg.smooth)
    return w * (X[:, :, 1:] - X[:, :, :-1]), w * (X[:, 1:] - X[:, :-1])


def edge_bending_residual(X, cfg: Config):
    """Eq. grid_edge_bending_term: sqrt(2 lambda_e) (v_i - v_j) x e_ij over 4-neighbours.

    For a horizontal edge e = (1, 0) the cross product is -(dy); for a vertical edge e = (0, 1)
    it is dx. Since p_i - p_j is parallel to e_ij, (v_i - v_j) x e = (X_i - X_j) x e.
    """
    w = math.sqrt(2.0 * cfg.edge)
    horiz = -(X[:, :, 1:, 1] - X[:, :, :-1, 1])
    vert = X[:, 1:, :, 0] - X[:, :-1, :, 0]
    return w * horiz, w * vert


def boundary_residual(X, cfg: Config):
    """Eq. boundary_cost: sqrt(lambda_b) (v_x - 0) on the left column, (v_x - W) on the right,
    (v_y - 0) on the top row and (v_y - H) on the bottom. On the grid those are X_x and X_y.
    Returns (T, 2, R) for left/right and (T, 2, C) for top/bottom.

    With `cfg.border == "exact"` the solver holds those coordinates at 0 exactly (the border
    cannot move), so the soft term is replaced by the constraint: its weight is 0 here.
    """
    w = 0.0 if getattr(cfg, "border", "soft") == "exact" else math.sqrt(cfg.boundary)
    lr = jnp.stack([X[:, :, 0, 0], X[:, :, -1, 0]], axis=1)
    tb = jnp.stack([X[:, 0, :, 1], X[:, -1, :, 1]], axis=1)
    return w * lr, w * tb


def anchor_residual(X, cfg: Config):
    """The anchor term (ours, `Config.anchor`): sqrt(lambda_0) (v_i - p_i) = sqrt(lambda_0) X_i
    on every vertex, (T, R, C, 2); lambda_0 per unit area with `normalise` (`anchor_weight`).

    The paper's terms leave a slow global shear of the mesh almost free, so that a block of a
    few frames settles elsewhere on it than the whole clip's solve; this weak pull toward the
    input positions stiffens that mode. 0 (the paper preset) leaves the paper's energy. On the
    exact border's fixed unknowns it is a constant (they stay 0).
    """
    return math.sqrt(anchor_weight(cfg)) * X


def temporal_residual(X, block: Block):
    """Eq. temporal_term: sqrt(lambda_t) (v_i^(n) - v_i^(n-1)), (T, R, C, 2).

    Row 0 links frame 0 to the mesh held fixed before the block (Eq. temporal_term_seq) when
    `tlink[0]` > 0; padded frames have zero links. With `Config.normalise` lambda_t carries the
    vertex's area (`temporal_weight`).
    """
    prev = jnp.concatenate([block.prev_x[None], X[:-1]], axis=0)
    return jnp.sqrt(block.tlink)[:, None, None, None] * (X - prev)


def accel_residual(X, block: Block):
    """The second-difference (acceleration) term, ours and not the paper's:
    E_a = lambda_a sum_n ||v_i^(n) - 2 v_i^(n-1) + v_i^(n-2)||^2, as
    sqrt(lambda_a) (X^(n) - 2 X^(n-1) + X^(n-2)), (T, R, C, 2) (the grid cancels: p - 2p + p = 0).

    Row t is the triple t-2, t-1, t; rows 0 and 1 reach the meshes held before the block,
    `prev2_x` and `prev_x` (frames -2 and -1), weighted by `alink[0]` and `alink[1]` (0 where the
    schedule holds no such frame). With `Config.normalise` lambda_a carries the vertex's area
    (`accel_weight`). Unlike Eq. temporal_term it does not penalise a steady motion, only its
    changes. None when the block has no such term (`Block.alink` None: lambda_a = 0).
    """
    if block.alink is None:
        return None
    before = jnp.stack([block.prev2_x, block.prev_x])
    ext = jnp.concatenate([before, X], axis=0)  # frames -2 .. T-1
    d2 = ext[2:] - 2.0 * ext[1:-1] + ext[:-2]
    return jnp.sqrt(block.alink)[:, None, None, None] * d2


def coherence_residual(theta, block: Block):
    """Eq. coherence_embedding_term: ||S^(n) - S^(n-1)||_F^2 + ||t^(n) - t^(n-1)||^2 where the
    same track holds slot k in both frames. ||S||_F^2 = 2(a^2 + b^2), hence sqrt(2) on a, b.
    """
    prev = jnp.concatenate([block.prev_theta[None], theta[:-1]], axis=0)
    d = theta - prev
    scale = jnp.array([math.sqrt(2.0), math.sqrt(2.0), 1.0, 1.0], dtype=theta.dtype)
    return jnp.sqrt(block.coh)[..., None] * d * scale


def quad_corners(X):
    """The four corners of every quad stacked, (T, R-1, C-1, 8) ordered (corner, coordinate)."""
    return jnp.concatenate([X[:, :-1, :-1], X[:, :-1, 1:], X[:, 1:, :-1], X[:, 1:, 1:]], axis=-1)


def line_residual(X, block: Block):
    """Eq. single_line_term with s_{l,q} at its optimum (l_hat^T l_hat)^{-1} l_hat^T l:
    ||l - s* l_hat||^2 = (n_hat . l)^2 with n_hat the unit normal of l_hat and l = Q_q k_{l,q}.
    Since the undeformed quad reproduces l_hat exactly, n_hat . (Q_q k) = n_hat . (X_q k).
    Returns sqrt(w) n_hat . (X_q k) per quad and row, (T, R-1, C-1, K), with the piece's weight
    w = lambda_l tau nu: the taper tau near faces and, with `Config.normalise`, nu = u / l per unit
    of length (`line_piece_weights`).
    """
    # one contraction: a broadcast product and a sum is 5x slower here, and so is its transpose
    return jnp.einsum("trcki,trci->trck", block.line_rows, quad_corners(X))


def residuals(y, block: Block, cfg: Config):
    """All terms of Eq. total_cost_video as a tuple of residual arrays; y = (X, theta). The
    second-difference term (ours, `accel_residual`) follows, where the block has it, and the
    anchor term (ours, `anchor_residual`) last, where `cfg.anchor` > 0."""
    X, theta = y
    accel = () if block.alink is None else (accel_residual(X, block),)
    anchor = (anchor_residual(X, cfg),) if cfg.anchor > 0 else ()
    return (
        face_residual(X, theta, block),
        scale_residual(theta, block),
        *smoothness_residual(X, cfg),
        *edge_bending_residual(X, cfg),
        *boundary_residual(X, cfg),
        temporal_residual(X, block),
        coherence_residual(theta, block),
        line_residual(X, block),
        *accel,
        *anchor,
    )
