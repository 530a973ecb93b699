"""The temporal FIR filter on meshes (Shih et al. + FIR): batch and streaming agree."""

import numpy as np
import pytest

from jaxwarp import baselines as B


def _meshes(n=20, seed=1):
    return np.random.default_rng(seed).normal(size=(n, 3, 4, 2))


def test_constant_sequence_is_unchanged_with_same_length():
    m = np.tile(np.arange(24.0).reshape(1, 3, 4, 2), (5, 1, 1, 1))
    out = B.fir_filter_meshes(m)
    assert out.shape == m.shape and np.allclose(out, m)


def test_interior_is_the_convolution_with_the_taps():
    m = _meshes()
    taps = [1, 2, 3, 2, 1]
    out = B.fir_filter_meshes(m, taps)
    w = np.array(taps, float) / 9
    ref = np.apply_along_axis(lambda s: np.convolve(s, w[::-1], mode="valid"), 0, m)
    assert np.allclose(out[2:-2], ref)


def test_ends_renormalise_the_taps_that_fall_inside():
    m = _meshes(6)
    out = B.fir_filter_meshes(m, 3)  # 3-tap box
    assert np.allclose(out[0], (m[0] + m[1]) / 2)
    assert np.allclose(out[-1], (m[-2] + m[-1]) / 2)
    assert np.allclose(out[2], (m[1] + m[2] + m[3]) / 3)


def test_filter_reduces_frame_to_frame_jitter():
    rng = np.random.default_rng(0)
    base = np.zeros((40, 3, 4, 2))
    noisy = base + rng.normal(scale=1.0, size=base.shape)
    out = B.fir_filter_meshes(noisy)
    assert np.abs(np.diff(out, axis=0)).mean() < 0.4 * np.abs(np.diff(noisy, axis=0)).mean()


@pytest.mark.parametrize("taps", [None, 1, 5, [1, 4, 6, 4, 1]])
@pytest.mark.parametrize("n", [1, 3, 12])
def test_streaming_filter_matches_batch(taps, n):
    m = _meshes(n)
    f = B.FIRMeshFilter(taps)
    got = []
    for i in range(n):
        out = f.push(i, m[i])
        assert all(j <= i - f.delay for j, _ in out)
        got.extend(out)
    got.extend(f.finish())
    assert [j for j, _ in got] == list(range(n))
    assert np.allclose(np.stack([g for _, g in got]), B.fir_filter_meshes(m, taps))


def test_bad_taps_are_rejected():
    with pytest.raises(ValueError):
        B.fir_taps([1, 1])
    with pytest.raises(ValueError):
        B.fir_taps(0)
    with pytest.raises(ValueError):
        B.FIRMeshFilter().push(3, np.zeros((2, 2, 2)))
