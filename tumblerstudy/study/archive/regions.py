"""Regions of netCDF variables: flat index ranges as hyperslabs, bounded block reads
and copies, damaged-chunk detection, the HDF5 chunk cache and initial fills.  The
helpers of :class:`~.writer.ArchiveWriter` that touch the file a block at a time."""

from __future__ import annotations

import itertools
import math

import numpy as np


def slabs(a, b, shape):
    """Split the C-order flat range ``[a, b)`` over ``shape`` into hyperslabs.

    Yields ``(slices, count)``: one slice per dim, ``count`` flat elements, in order.
    At most ``2 * len(shape) - 1`` slabs.
    """
    if a >= b:
        return
    if len(shape) == 0:
        yield (), 1
        return
    if len(shape) == 1:
        yield (slice(a, b),), b - a
        return
    inner = math.prod(shape[1:])
    i0, r0 = divmod(a, inner)
    i1, r1 = divmod(b, inner)
    if i0 == i1:
        for s, n in slabs(r0, r1, shape[1:]):
            yield (slice(i0, i0 + 1),) + s, n
        return
    if r0:
        for s, n in slabs(r0, inner, shape[1:]):
            yield (slice(i0, i0 + 1),) + s, n
        i0 += 1
    if i1 > i0:
        yield (slice(i0, i1),) + tuple(slice(0, k) for k in shape[1:]), (i1 - i0) * inner
    if r1:
        for s, n in slabs(0, r1, shape[1:]):
            yield (slice(i1, i1 + 1),) + s, n


def runs(idx):
    """Runs of consecutive integers in sorted ``idx``: ``[(start, stop, offset)]``."""
    idx = np.asarray(idx, dtype=np.int64)
    if idx.size == 0:
        return []
    cut = np.flatnonzero(np.diff(idx) != 1) + 1
    starts = np.concatenate(([0], cut))
    stops = np.concatenate((cut, [idx.size]))
    return [(int(idx[s]), int(idx[e - 1]) + 1, int(s)) for s, e in zip(starts, stops)]


def as_slice(ix):
    """A contiguous ascending index array as a slice (netCDF reads slices much faster)."""
    if ix.size and (ix.size == 1 or (np.diff(ix) == 1).all()):
        return slice(int(ix[0]), int(ix[-1]) + 1)
    return ix


def index_len(k, n):
    return len(range(*k.indices(n))) if isinstance(k, slice) else len(k)


def as_index(k, n):
    return np.arange(*k.indices(n)) if isinstance(k, slice) else k


#: Largest read of the damage checks (:meth:`ArchiveWriter.verify`, ``done_mask``).
READ_BLOCK_BYTES = 64 * 2**20


def read_blocks(var, limit=None):
    """Keys (tuples of slices) that cover ``var`` in chunk-aligned blocks of at most
    ``limit`` bytes (or one chunk); ``()`` once for a scalar or tiny variable."""
    limit = READ_BLOCK_BYTES if limit is None else limit
    shape = tuple(var.shape)
    if not shape or 0 in shape:
        yield ()
        return
    ch = var.chunking()
    chunks = tuple(shape) if not isinstance(ch, (list, tuple)) else tuple(int(c) for c in ch)
    isz = var.dtype.itemsize
    nd = len(shape)
    d = nd - 1
    for j in range(nd):
        if math.prod(chunks[:j + 1]) * math.prod(shape[j + 1:]) * isz <= limit:
            d = j
            break
    per = math.prod(chunks[:d + 1]) * math.prod(shape[d + 1:]) * isz
    steps = list(chunks[:d]) + [chunks[d] * max(1, limit // max(per, 1))]
    for start in itertools.product(*[range(0, shape[j], steps[j]) for j in range(d + 1)]):
        yield (tuple(slice(s, min(s + steps[j], shape[j])) for j, s in enumerate(start))
               + tuple(slice(0, shape[j]) for j in range(d + 1, nd)))


def copy_region(dst, src, kn, ko, limit=None):
    """``dst[kn] = src[ko]`` (keys of slices or index arrays, one per dim, paired) in
    blocks of at most about ``limit`` bytes: one index at a time along the leading dims
    and a run of indices along the first dim where the rest fits."""
    limit = READ_BLOCK_BYTES if limit is None else limit
    idx_n = [as_index(k, n) for k, n in zip(kn, dst.shape)]
    idx_o = [as_index(k, n) for k, n in zip(ko, src.shape)]
    sizes = [len(i) for i in idx_o]
    isz = src.dtype.itemsize
    nd = len(sizes)
    d = nd - 1
    for j in range(nd):
        if math.prod(sizes[j + 1:]) * isz <= limit:
            d = j
            break
    step = max(1, limit // max(1, math.prod(sizes[d + 1:]) * isz))
    for combo in itertools.product(*[range(n) for n in sizes[:d]]):
        for s0 in range(0, sizes[d], step):
            key_n = tuple(slice(int(idx_n[j][c]), int(idx_n[j][c]) + 1) for j, c in enumerate(combo))
            key_o = tuple(slice(int(idx_o[j][c]), int(idx_o[j][c]) + 1) for j, c in enumerate(combo))
            key_n += (as_slice(np.asarray(idx_n[d][s0:s0 + step])),) + tuple(kn[d + 1:])
            key_o += (as_slice(np.asarray(idx_o[d][s0:s0 + step])),) + tuple(ko[d + 1:])
            dst[key_n] = src[key_o]


def bad_chunks(var):
    """Keys of the chunks of ``var`` that fail to read (fletcher32), in bounded reads: a
    failing block is re-read one chunk at a time."""
    for key in read_blocks(var):
        try:
            var[key] if key else var[...]
        except Exception:
            if not key:
                yield tuple(slice(0, n) for n in var.shape)
                continue
            ch = var.chunking()
            chunks = tuple(var.shape) if not isinstance(ch, (list, tuple)) else tuple(ch)
            starts = [range(s.start, s.stop, c) for s, c in zip(key, chunks)]
            for st in itertools.product(*starts):
                sub = tuple(slice(a, min(a + c, s.stop)) for a, c, s in zip(st, chunks, key))
                try:
                    var[sub]
                except Exception:
                    yield sub


#: HDF5 chunk cache per variable of the work file: a chunk that a task fills only in part
#: waits here for the next task instead of being compressed, evicted, re-read and
#: re-compressed (the cache holds uncompressed chunks: this bounds the client's extra memory).
CHUNK_CACHE_BYTES = 4 * 2**20


def chunk_cache(var):
    try:
        if var.chunking() != "contiguous":
            var.set_var_chunk_cache(size=CHUNK_CACHE_BYTES, nelems=1009, preemption=0.75)
    except Exception:  # pragma: no cover - older netCDF4
        pass


def fill_var(var, shape, value, dtype):
    if not shape:
        var[...] = value
        return
    lead = shape[0]
    inner = max(1, math.prod(shape[1:]))
    step = max(1, (8 << 20) // inner)
    for i in range(0, lead, step):
        n = min(step, lead - i)
        var[i:i + n] = np.full((n,) + tuple(shape[1:]), value, dtype=dtype)

