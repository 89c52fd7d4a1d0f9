"""Writing analysis results into an HDF5 file, one group per analysis (``rattle modes``,
``rattle response``, ``rattle campbell``, ``rattle report``'s /orders): the group is replaced,
the rest of the file kept; every dataset carries ``units`` (CF spelling: ``N m``, not
``N*m``) and ``long_name``, and every axis a named netCDF dimension (the group's modes,
speeds, orders, bodies...), so that ``xarray.open_datatree`` reads the file as it is."""
from contextlib import contextmanager

import numpy as np

from ..core.ncdim import LIBVER, attach_dims, coordinate, index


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

    with h5py.File(path, "a", libver=LIBVER) as f:
        yield replace_group(f, name)


def dataset(g, name, data, unit, doc, dims=()):
    """A dataset ``name`` in group ``g`` with its ``units`` and ``long_name`` attributes, on
    the dimensions named ``dims`` (one per axis, defined in ``g`` or above it)."""
    d = g.create_dataset(name, data=data)
    d.attrs["units"] = unit.replace("*", " ")
    d.attrs["long_name"] = doc
    attach_dims(d, dims)
    return d


def strings(g, name, items, doc="", dims=()):
    """A dataset of variable-length strings (names of bodies, blocks, ...)."""
    import h5py

    d = g.create_dataset(name, data=np.array(list(items), dtype=object),
                         dtype=h5py.string_dtype())
    if doc:
        d.attrs["long_name"] = doc
    attach_dims(d, dims)
    return d


def axis(g, name, data, unit, doc):
    """A dimension ``name`` of group ``g`` with its coordinate variable ``data``."""
    return coordinate(g, name, np.asarray(data), unit.replace("*", " "), doc)


def names(g, name, items, doc):
    """A dimension ``name`` whose coordinate is a list of names (bodies, blocks, ...)."""
    d = strings(g, name, items, doc)
    d.make_scale(name)
    return d


def numbered(g, name, size, doc):
    """A dimension ``name`` numbered 1, 2, ... (modes, crossings: as the text output)."""
    return coordinate(g, name, np.arange(1, size + 1, dtype=np.int64), "1", doc)


__all__ = ["axis", "dataset", "group", "index", "names", "numbered", "replace_group",
           "strings"]
