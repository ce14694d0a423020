"""The numpy grid operations of ``dynamics.grid_ops`` against ``scipy.ndimage`` (the
independent reference; the package itself does not need scipy)."""

import numpy as np
import pytest

from tumblerstudy.dynamics.grid_ops import dilate, label

ndimage = pytest.importorskip("scipy.ndimage")


@pytest.mark.parametrize("seed,density", [(0, 0.3), (1, 0.55), (2, 0.6), (3, 0.8)])
def test_label_equals_scipy(seed, density):
    m = np.random.default_rng(seed).random((61, 47)) < density
    ref, nref = ndimage.label(m)
    got, n = label(m)
    assert n == nref and np.array_equal(got, ref)


def test_label_long_snake():
    m = np.zeros((40, 40), bool)
    m[::2, :] = True
    m[1::4, -1] = True
    m[3::4, 0] = True
    ref, nref = ndimage.label(m)
    got, n = label(m)
    assert n == nref == 1 and np.array_equal(got, ref)


@pytest.mark.parametrize("r", [1, 2, 4])
def test_dilate_equals_scipy(r):
    m = np.random.default_rng(r).random((50, 33)) < 0.05
    yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
    disk = xx * xx + yy * yy <= r * r
    assert np.array_equal(dilate(m, disk), ndimage.binary_dilation(m, structure=disk))
    odd = np.zeros((3, 5), bool)
    odd[0, 4] = odd[2, 0] = odd[1, 2] = True
    assert np.array_equal(dilate(m, odd), ndimage.binary_dilation(m, structure=odd))
