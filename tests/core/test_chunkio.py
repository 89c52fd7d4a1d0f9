"""Chunks compressed by rattle (core/chunkio.py) read back as HDF5's own filters wrote them."""
import zlib

import h5py
import numpy as np
import pytest

from rattle.core import chunkio


def test_shuffle_is_hdf5s_byte_shuffle():
    values = np.array([1.0, -2.5, 3e300])
    raw = values.view(np.uint8).reshape(3, 8)
    assert chunkio.shuffle(values) == b"".join(bytes(raw[:, j]) for j in range(8))


@pytest.mark.parametrize("deflate", ["default", "zlib"])
def test_direct_chunks_read_back_by_the_filter_pipeline(tmp_path, monkeypatch, deflate):
    if deflate == "zlib":  # the fallback where python-isal has no wheel
        monkeypatch.setattr(chunkio, "_deflate", zlib)
    rng = np.random.default_rng(7)
    block = 64
    values = np.cumsum(rng.normal(size=5 * block - 9))  # ends in a part of a chunk
    opts = dict(maxshape=(None,), chunks=(block,), compression="gzip", compression_opts=1,
                shuffle=True, dtype="f8")
    path = tmp_path / "chunks.h5"
    with h5py.File(path, "w") as f:
        ours = f.create_dataset("ours", shape=(0,), **opts)
        assert chunkio.fits(ours, block)
        ours.resize((3 * block,))
        chunkio.write_chunks(ours, 0, values[:3 * block], block)
        ours.resize((values.size,))  # a second store, from a chunk boundary, to the end
        chunkio.write_chunks(ours, 3 * block, values[3 * block:], block)
        with pytest.raises(ValueError):  # not from a chunk boundary
            chunkio.write_chunks(ours, 5, values[:block], block)
    with h5py.File(path, "r") as f:
        np.testing.assert_array_equal(f["ours"][:], values)  # bit for bit
        # the chunks are really compressed (a smooth series shrinks)
        nbytes = sum(f["ours"].id.get_chunk_info(i).size for i in range(5))
        assert nbytes < values.nbytes


def test_only_gzip_shuffled_float64_chunks_are_compressed_here(tmp_path):
    with h5py.File(tmp_path / "x.h5", "w") as f:
        base = dict(shape=(0,), maxshape=(None,), chunks=(64,))
        assert chunkio.fits(f.create_dataset("a", dtype="f8", compression="gzip",
                                             shuffle=True, **base), 64)
        assert not chunkio.fits(f.create_dataset("b", dtype="f8", compression="gzip",
                                                 **base), 64)  # no shuffle
        assert not chunkio.fits(f.create_dataset("c", dtype="i1", compression="gzip",
                                                 shuffle=True, **base), 64)
        assert not chunkio.fits(f.create_dataset("d", dtype="f8", **base), 64)
        assert not chunkio.fits(f["a"], 128)


def test_the_results_do_not_depend_on_the_chunk_length(tmp_path):
    """The loop returns to Python at every full buffer (solver.chunk samples): the file's
    samples and contact records are the same bit for bit whatever the chunk length."""
    from rattle.core.model import load_model
    from rattle.core.run import simulate
    from rattle.models import builtin

    data = {}
    for chunk in (512, 4096):
        path = tmp_path / f"c{chunk}.h5"
        simulate(load_model(builtin("demo"), overrides=[f"solver.chunk={chunk}"]),
                 out=path, t_end=0.06, keep=False)
        with h5py.File(path, "r") as f:
            data[chunk] = {name: f[name][()] for name in
                           ["time", "signals/rattle2/force", "states/idler/omega",
                            "events/rattle2/entry_time", "events/rattle2/velocity"]}
    for name, a in data[512].items():
        np.testing.assert_array_equal(a, data[4096][name], err_msg=name)


def test_a_dataset_with_another_filter_is_not_compressed_here(tmp_path):
    with h5py.File(tmp_path / "y.h5", "w") as f:
        ds = f.create_dataset("a", shape=(0,), maxshape=(None,), chunks=(64,), dtype="f8",
                              compression="gzip", shuffle=True, fletcher32=True)
        assert not chunkio.fits(ds, 64)
