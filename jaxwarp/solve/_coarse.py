"""A coarse correction in time for full mode's block Gauss-Seidel on long clips.

Block Gauss-Seidel alone converges slowly on a long clip: its slowest error is smooth in time
over hundreds of frames (with lambda_t 128 on the default mesh, a mesh-wide horizontal breathing
of the vertices that neither the faces nor the lines resist), and each block is held on both
sides by neighbours that carry the same error. The energy's minimiser satisfies A x = b (A the
normal operator, b its data); with the clip's gradient g = A x - b at the current meshes, the
error e = x* - x solves A e = -g. A two-grid step solves that on every k-th frame (the nodes)
with the same energy, its temporal and coherence weights divided by k^2 (k frames of first
differences between neighbouring nodes: sum_k lambda_t |e / k|^2 = lambda_t / k |e|^2, and each
node stands for k frames of the spatial terms), the right-hand side restricted with the hat
weights of linear interpolation, and adds the node corrections back, interpolated linearly in
time. A Gauss-Seidel sweep after it removes what the nodes cannot see.

The second-difference term (`Config.accel`, ours) is divided by k^4: a smooth error of curvature
e'' has second differences e'' over the frames and e'' k^2 over the nodes, so lambda_a / k^3 per
node gives the clip's sum_n lambda_a |e''|^2 over the k frames a node stands for, and the same
1 / k as the other terms makes k^4. (The Galerkin product of the hat interpolation would give
k^3: a piecewise linear correction puts all of its curvature in kinks at the nodes, (D2 e_c / k)^2
at each, which overstates a smooth error's by the factor k; the coarse step is for smooth error.) On the 400-frame test clip
two such cycles take the largest vertex difference from the joint solve from 9 px to 0.01 px,
where plain sweeps need about 15 (bench/full_segments.py).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from .._config import Config
from ..energy import bucket, rows_bucket, stack_block
from ._core import compile_count, solve_linear
from ._driver import MIN_SLOTS

__all__ = ["COARSE_NODES", "ACCEL_POWER", "coarse_step", "nodes", "hat_weights", "coarse_correction"]

COARSE_NODES = 128  # the most nodes of one coarse problem (its padded block length)
ACCEL_POWER = 4  # lambda_a / k^ACCEL_POWER on the nodes (module docstring)


def coarse_step(n: int, cap: int = COARSE_NODES) -> int:
    """k for n frames: the smallest power of two with at most `cap` nodes."""
    k = 2
    while (n - 1 + k - 1) // k + 1 > cap:
        k *= 2
    return k


def nodes(n: int, k: int) -> np.ndarray:
    """The node frames 0, k, 2k, ... and the last frame n - 1."""
    out = list(range(0, n, k))
    if out[-1] != n - 1:
        out.append(n - 1)
    return np.array(out)


def hat_weights(n: int, nd: np.ndarray) -> np.ndarray:
    """(n, len(nd)) linear interpolation in time from the nodes to every frame."""
    P = np.zeros((n, len(nd)))
    for c in range(len(nd) - 1):
        a0, a1 = int(nd[c]), int(nd[c + 1])
        u = (np.arange(a0, a1 + 1) - a0) / (a1 - a0)
        P[a0:a1 + 1, c] = 1 - u
        P[a0:a1 + 1, c + 1] = u
    P[nd] = np.eye(len(nd))
    return P


def coarse_correction(cfg: Config, node_frames, slots, grad_X: np.ndarray,
                      grad_theta: np.ndarray, k: int, *, held_before: bool, F: int,
                      held_before2: bool = False):
    """The two-grid correction (module docstring) of the meshes of n frames from the clip's
    gradient at them, ((n, R, C, 2), (n, F, 4)); `slots` are the n frames' face slots and
    `node_frames` the `FrameData` of the frames `nodes(n, k)`.

    `held_before`: frame 0 is linked to a frame held before (its correction is 0);
    `held_before2`: and to one two before (the second-difference term's). Returns the
    correction ((n, R, C, 2), (n, F, 4)) float32, the CG steps and the compiles it took.
    """
    n = len(slots)
    nd = nodes(n, k)
    P = hat_weights(n, nd).astype(np.float32)
    coarse = cfg.replace(temporal=cfg.temporal / k**2, coherence=cfg.coherence / k**2,
                         accel=cfg.accel / k**ACCEL_POWER,
                         tol_px=min(cfg.tol_px, 1e-3), max_iters=max(cfg.max_iters, 1000))
    cf = list(node_frames)
    cs = [slots[i] for i in nd]
    T = COARSE_NODES if len(nd) <= COARSE_NODES else bucket(len(nd))
    Fc = max(F, bucket(max([max(s.values(), default=-1) + 1 for s in cs] + [0]), MIN_SLOTS))
    kw = {}
    if held_before:
        kw = dict(prev_x=np.zeros((cfg.rows, cfg.cols, 2)), prev_theta=np.zeros((Fc, 4)),
                  prev_tracks=cs[0],
                  prev2_x=np.zeros((cfg.rows, cfg.cols, 2)) if held_before2 else None)
    block = stack_block(coarse, cf, cs, T, Fc, rows_bucket(cf), **kw)
    rX = np.zeros((T, cfg.rows, cfg.cols, 2))
    rT = np.zeros((T, Fc, 4))
    rX[:len(nd)] = -np.einsum("ic,i...->c...", P, grad_X) / k
    rT[:len(nd), :grad_theta.shape[1]] = -np.einsum("ic,i...->c...", P, grad_theta) / k
    c0 = compile_count()
    ex, et, steps = solve_linear(block, (jnp.asarray(rX, block.fw.dtype),
                                         jnp.asarray(rT, block.fw.dtype)), coarse)
    ex = np.asarray(ex, np.float32)[:len(nd)]
    et = np.asarray(et, np.float32)[:len(nd), :F]
    dX = np.einsum("ic,c...->i...", P, ex)
    dT = np.einsum("ic,c...->i...", P, et)
    for i, sl in enumerate(slots):  # an empty slot's similarity stays the identity
        used = np.zeros(F, bool)
        used[[s for s in sl.values() if s < F]] = True
        dT[i, ~used] = 0.0
    return dX, dT, int(steps), compile_count() - c0
