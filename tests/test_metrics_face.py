"""face_error and the similarity fit."""

import numpy as np

from jaxwarp.metrics import face_error, similarity_residual
from jaxwarp.projection import focal_from_fov, stereographic_mesh, stereographic_points, uniform_grid

H, W = 240, 320
FOCAL = focal_from_fov(110.0, H, W)


def _head(centre, radius, n=16):
    """A ring of n points plus the centre: (n + 1, 2)."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.stack([np.cos(t), np.sin(t)], -1) * radius
    return np.concatenate([[centre], centre + ring, centre + 0.5 * ring[::2]])


def test_similarity_residual_zero_for_similar_points():
    rng = np.random.default_rng(0)
    z = rng.normal(size=(10, 2))
    c, s = np.cos(0.7), np.sin(0.7)
    w = 2.5 * z @ np.array([[c, -s], [s, c]]).T + [3.0, -1.0]
    assert similarity_residual(z, w) < 1e-12


def test_similarity_residual_rejects_reflection():
    # A mirror image is not a similarity: the best fit of x -> -x on a symmetric square is a = 0
    # (points (+-1, +-1) mapped to (-+1, +-1)): the residual is the full RMS radius sqrt(2).
    z = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    w = z * [-1.0, 1.0]
    np.testing.assert_allclose(similarity_residual(z, w), np.sqrt(2.0))


def test_similarity_residual_hand_worked():
    # Three collinear points onto a bent copy: z = (-1,0),(0,0),(1,0); w = (-1,0),(0,h),(1,0).
    # Centred w' = (-1,-h/3),(0,2h/3),(1,-h/3); a = sum(conj z' w') / 2 = 1; residual = (0, -h/3,
    # 2h/3, -h/3) in y: RMS = h sqrt(6)/9... = sqrt((h^2/9 + 4h^2/9 + h^2/9) / 3) = h sqrt(2)/3.
    h = 0.6
    z = np.array([[-1.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
    w = np.array([[-1.0, 0.0], [0.0, h], [1.0, 0.0]])
    np.testing.assert_allclose(similarity_residual(z, w), h * np.sqrt(2) / 3)


def _two_heads(n_frames=3):
    centres = [np.array([0.82 * W, 0.2 * H]), np.array([0.15 * W, 0.8 * H])]
    lm = np.stack([np.stack([_head(c + 2.0 * t, 18.0) for c in centres]) for t in range(n_frames)])
    st = stereographic_points(lm, H, W, FOCAL)
    radius = np.full(lm.shape[:2], 18.0)
    return lm, st, radius


def test_identity_meshes_give_one():
    lm, st, radius = _two_heads()
    grid = uniform_grid(H, W, 17, 21)
    meshes = np.broadcast_to(grid, (3,) + grid.shape)
    out = face_error(meshes, H, W, lm, st, radius, np.ones(radius.shape, bool))
    assert np.all(out["perspective"] > 0.01)  # stereo differs from perspective there
    np.testing.assert_allclose(out["ratio"], 1.0, rtol=1e-9)
    np.testing.assert_allclose(out["per_frame"], 1.0, rtol=1e-9)
    np.testing.assert_allclose(out["per_head_frame"], 1.0, rtol=1e-9)


def test_stereographic_mesh_gives_near_zero():
    lm, st, radius = _two_heads()
    mesh = stereographic_mesh(uniform_grid(H, W, 33, 41), H, W, FOCAL)
    out = face_error(np.broadcast_to(mesh, (3,) + mesh.shape), H, W, lm, st, radius, np.ones((3, 2), bool))
    assert out["ratio"] < 0.02
    assert np.all(out["per_head_frame"] < 0.05)


def test_invisible_heads_are_nan_and_excluded():
    lm, st, radius = _two_heads()
    vis = np.array([[True, False], [False, False], [True, True]])
    grid = uniform_grid(H, W, 9, 9)
    out = face_error(np.broadcast_to(grid, (3,) + grid.shape), H, W, lm, st, radius, vis)
    assert np.isnan(out["warped"][0, 1]) and np.isnan(out["perspective"][1]).all()
    assert np.isnan(out["per_frame"][1]) and np.isfinite(out["per_frame"][[0, 2]]).all()
    np.testing.assert_allclose(out["ratio"], 1.0, rtol=1e-9)
