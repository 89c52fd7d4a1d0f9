"""Chunks compressed by rattle (core/chunkio.py) read back as HDF5's own filters wrote them."""
import h5py
import numpy as np

from rattle.core import chunkio


def test_shuffle_is_hdf5s_byte_shuffle():
    values = np.array([1.0, -2.5, 3e300])
    raw = values.view(np.uint8).reshape(3, 8)
    assert chunkio.shuffle(values) == b"".join(bytes(raw[:, j]) for j in range(8))


def test_direct_chunks_read_back_by_the_filter_pipeline(tmp_path):
    rng = np.random.default_rng(7)
    block = 64
    values = np.cumsum(rng.normal(size=5 * block - 9))  # ends in a part of a chunk
    opts = dict(maxshape=(None,), chunks=(block,), compression="gzip", compression_opts=1,
                shuffle=True, dtype="f8")
    path = tmp_path / "chunks.h5"
    with h5py.File(path, "w") as f:
        ours = f.create_dataset("ours", shape=(0,), **opts)
        theirs = f.create_dataset("theirs", shape=(0,), **opts)
        ours.resize((3 * block,))
        chunkio.write_chunks(ours, 0, values[:3 * block], block)
        ours.resize((values.size,))  # a second store, from a chunk boundary, to the end
        chunkio.write_chunks(ours, 3 * block, values[3 * block:], block)
        theirs.resize((values.size,))
        theirs[:] = values
    with h5py.File(path, "r") as f:
        assert f["ours"].compression == "gzip" and f["ours"].shuffle
        np.testing.assert_array_equal(f["ours"][:], values)  # bit for bit
        np.testing.assert_array_equal(f["ours"][:], f["theirs"][:])
        # the chunks are really compressed (a smooth series shrinks)
        nbytes = sum(f["ours"].id.get_chunk_info(i).size for i in range(5))
        assert nbytes < values.nbytes
