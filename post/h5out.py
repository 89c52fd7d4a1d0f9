"""Writing analysis results into an HDF5 file, one group per analysis (``rattle modes``,
``rattle response``, ``rattle campbell``, ``rattle report``'s /orders): the group is replaced,
the rest of the file kept; every dataset carries ``units`` (CF spelling: ``N m``, not
``N*m``) and ``long_name``."""
from contextlib import contextmanager

import numpy as np


def replace_group(f, name):
    """The group ``name`` of the open file ``f``, new: an existing one is deleted first."""
    if name in f:
        del f[name]
    return f.create_group(name)


@contextmanager
def group(path, name):
    """Open ``path`` for appending and yield its group ``name``, replaced (see
    :func:`replace_group`)."""
    import h5py

    with h5py.File(path, "a") as f:
        yield replace_group(f, name)


def dataset(g, name, data, unit, doc):
    """A dataset ``name`` in group ``g`` with its ``units`` and ``long_name`` attributes."""
    d = g.create_dataset(name, data=data)
    d.attrs["units"] = unit.replace("*", " ")
    d.attrs["long_name"] = doc
    return d


def strings(g, name, items):
    """A dataset of variable-length strings (names of bodies, blocks, ...)."""
    import h5py

    return g.create_dataset(name, data=np.array(list(items), dtype=object),
                            dtype=h5py.string_dtype())
