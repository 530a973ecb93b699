"""relax / prevent_folds: a local fold is smoothed away where it is, the rest of the mesh and the
border's normal coordinates stay as they were."""

import numpy as np

from jaxwarp.projection import uniform_grid
from jaxwarp.solve import FOLD_MARGIN, corner_jacobians, prevent_folds, relax

G = uniform_grid(100, 100, 11, 11)  # 10 x 10 quads of 10 x 10 px: the grid's Jacobians are 100


def _smooth_field():
    """A smooth correction that folds nothing: (11, 11, 2), at most 2 px."""
    r, c = np.meshgrid(np.arange(11), np.arange(11), indexing="ij")
    X = np.stack([np.sin(r / 3.0), np.cos(c / 4.0)], axis=-1) * 2.0
    X[:, 0, 0] = X[:, -1, 0] = 0.0  # the border's normal coordinates on the border
    X[0, :, 1] = X[-1, :, 1] = 0.0
    return X


def test_a_mesh_that_does_not_fold_is_returned_as_it_is():
    X = _smooth_field()
    assert corner_jacobians(G + X).min() > FOLD_MARGIN * 100
    out, k = relax(G, X)
    assert k == 0 and np.array_equal(out, X)
    out, s, scaled = prevent_folds(G, X)
    assert s == 1.0 and not scaled and np.array_equal(out, X)


def test_a_local_fold_is_relaxed_where_it_is():
    X = _smooth_field()
    X[5, 5] += (13.0, 0.0)  # the middle vertex pushed past its right neighbour: four quads fold
    assert corner_jacobians(G + X).min() < 0
    out, k = relax(G, X)
    assert k > 0
    assert corner_jacobians(G + out).min() >= FOLD_MARGIN * 100 * (1 - 1e-9)
    changed = np.abs(out - X).max(axis=-1) > 0
    assert changed[5, 5]
    # only the fold's neighbourhood moved: nothing 4 or more vertices away from (5, 5)
    r, c = np.nonzero(changed)
    assert np.max(np.maximum(np.abs(r - 5), np.abs(c - 5))) <= 3
    out2, s, scaled = prevent_folds(G, X)
    np.testing.assert_array_equal(out2, out)  # relax was enough: nothing scaled
    assert not scaled
    # strength: 1 - the largest change over the largest displacement
    assert s == 1.0 - np.abs(out - X).max() / np.abs(X).max() and 0 < s < 1


def test_a_fold_at_the_border_keeps_the_border():
    # two left-border vertices slide along the border toward each other (what a head leaving
    # through a corner did in sequential mode): the quad between them folds
    X = _smooth_field()
    X[4, 0, 1] += 8.0
    X[5, 0, 1] -= 7.0
    assert corner_jacobians(G + X).min() < FOLD_MARGIN * 100
    out, s, scaled = prevent_folds(G, X)
    assert corner_jacobians(G + out).min() >= FOLD_MARGIN * 100 * (1 - 1e-9) and not scaled
    np.testing.assert_array_equal(out[:, 0, 0], 0.0)  # the left column stays on the border
    np.testing.assert_array_equal(out[:, -1, 0], 0.0)
    np.testing.assert_array_equal(out[0, :, 1], 0.0)
    np.testing.assert_array_equal(out[-1, :, 1], 0.0)
    assert np.abs(out - X).max(axis=-1)[:, 6:].max() == 0.0  # the far side did not move
    assert 0 < s < 1
