"""Whole HDF5 chunks of the sample datasets, compressed here and stored as they are.

A dataset written with ``compression="gzip", shuffle=True`` is filtered by HDF5 (byte
shuffle, then zlib's deflate) inside h5py's lock, one chunk after the other; for the
reference launch (16,001 samples of 172 series, 22 MB) that took 0.45-0.65 s, longer than
the 0.3 s solve it runs beside. The same two filters applied here and the chunk stored
with ``write_direct_chunk`` make a file that every HDF5 reader decodes the same way (the
dataset keeps its filter pipeline; only the writing skips it), and the deflate can be
ISA-L's (python-isal): on those samples 0.04 s for all chunks against zlib's 0.26 s at
level 1, for a file 5 % larger (13.8 vs 13.2 MB). Without python-isal (a platform it has no
wheel for), zlib does it.
"""
import numpy as np

try:
    from isal import isal_zlib as _deflate  # zlib-format streams, as HDF5's filter writes
except ImportError:  # pragma: no cover - python-isal is a dependency where it has wheels
    import zlib as _deflate

LEVEL = 1  # the deflate level (ISA-L's are 0-3, zlib's 0-9)


def shuffle(values):
    """HDF5's shuffle filter: byte 0 of every value, then byte 1, and so on."""
    return np.ascontiguousarray(values).view(np.uint8).reshape(
        -1, values.itemsize).T.tobytes()


def fits(ds, block):
    """Can ``ds`` take chunks compressed here: float64, chunks of ``block``, and exactly
    the filters shuffle then deflate (the pipeline a reader will undo)?"""
    if ds.dtype != np.float64 or ds.chunks != (block,):
        return False
    from h5py import h5z

    dcpl = ds.id.get_create_plist()
    filters = [dcpl.get_filter(i)[0] for i in range(dcpl.get_nfilters())]
    return filters == [h5z.FILTER_SHUFFLE, h5z.FILTER_DEFLATE]


def deflate(shuffled):
    """The deflate stream HDF5's filter would store for ``shuffled`` (bytes, or a
    contiguous uint8 array: the shuffled values of one chunk)."""
    return _deflate.compress(shuffled, LEVEL)


def write_chunks(ds, start, values, block):
    """Store ``values`` in ``ds`` from sample ``start`` (a multiple of the chunk length
    ``block``), chunk by chunk, shuffled and deflated here; a last, partial chunk (the end
    of the run) is padded with zeros beyond the dataset's extent, which no reader sees. The
    dataset must have been created with ``chunks=(block,)``, ``shuffle=True`` and gzip
    compression, and be long enough already."""
    if start % block or values.dtype != np.float64:
        raise ValueError("write_chunks: float64 values from a chunk boundary expected")
    for k in range(0, values.size, block):
        part = values[k:k + block]
        if part.size < block:
            part = np.concatenate([part, np.zeros(block - part.size, dtype=part.dtype)])
        ds.id.write_direct_chunk((start + k,), deflate(shuffle(part)))
