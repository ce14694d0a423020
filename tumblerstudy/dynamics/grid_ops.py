"""Two operations on boolean grids that the island and transport partitions need:
connected components (4-connectivity) and dilation by a structuring element.

Written in numpy so that the package needs no scipy at run time (scipy is a test
dependency only; ``tests/test_grid_ops.py`` checks both against ``scipy.ndimage``).
"""

from __future__ import annotations

import numpy as np


def label(mask):
    """Components of ``mask`` (2-D bool) under 4-connectivity: ``(labels, n)``.

    ``labels`` is 0 off the mask and ``1..n`` on it, numbered in raster order of each
    component's first cell (as ``scipy.ndimage.label`` numbers them).  Each cell starts
    with its own linear index; the minimum is propagated to the four neighbours until
    nothing changes, so each component ends holding its first cell's index.
    """
    mask = np.asarray(mask, bool)
    if mask.ndim != 2:
        raise ValueError(f"label: a 2-D grid is needed, got {mask.ndim} dimensions")
    big = np.iinfo(np.int64).max
    lab = np.where(mask, np.arange(mask.size, dtype=np.int64).reshape(mask.shape), big)
    while True:
        new = lab.copy()
        np.minimum(new[1:, :], lab[:-1, :], out=new[1:, :])
        np.minimum(new[:-1, :], lab[1:, :], out=new[:-1, :])
        np.minimum(new[:, 1:], lab[:, :-1], out=new[:, 1:])
        np.minimum(new[:, :-1], lab[:, 1:], out=new[:, :-1])
        new = np.where(mask, new, big)
        if np.array_equal(new, lab):
            break
        lab = new
    roots = np.unique(lab[mask])
    out = np.zeros(mask.shape, np.int64)
    out[mask] = np.searchsorted(roots, lab[mask]) + 1
    return out, int(roots.size)


def dilate(mask, structure):
    """``mask`` dilated by ``structure`` (odd-sized 2-D bool, centred), zero outside the grid."""
    mask = np.asarray(mask, bool)
    st = np.asarray(structure, bool)
    if st.ndim != 2 or st.shape[0] % 2 == 0 or st.shape[1] % 2 == 0:
        raise ValueError(f"dilate: the structure must be 2-D with odd sides, got {st.shape}")
    ci, cj = st.shape[0] // 2, st.shape[1] // 2
    n0, n1 = mask.shape
    out = np.zeros_like(mask)
    for di, dj in np.argwhere(st):
        a, b = di - ci, dj - cj
        # out[i, j] |= mask[i - a, j - b]
        src = mask[max(0, -a):n0 - max(0, a), max(0, -b):n1 - max(0, b)]
        out[max(0, a):n0 - max(0, -a), max(0, b):n1 - max(0, -b)] |= src
    return out
