"""netCDF-4 dimensions in plain HDF5: coordinate variables and their attachment, at any size.

netCDF-4 (and so xarray's ``open_datatree`` with the h5netcdf or the netCDF4 engine) reads
an HDF5 dataset's dimensions from HDF5 dimension scales: a dataset marked as a scale whose
name is the dimension's (a *coordinate variable*), and on every dataset that uses it a
``DIMENSION_LIST`` attribute that refers to the scale; the scale lists its users back in
``REFERENCE_LIST``. A dimension defined in a group is seen by all the groups below it, so
``/time`` serves every ``/signals/BLOCK/OUTPUT``; no two dimensions that a node sees may
share a name with different lengths, and no variable may take the name of a coordinate it
inherits (``open_datatree`` checks both).

HDF5's own ``H5DSattach_scale`` rewrites the whole ``REFERENCE_LIST`` at each attachment:
quadratic in the number of datasets (5 s for 4000 signals) and, beyond about 4000, larger
than an attribute of HDF5's earliest file format can be ("Unspecified error in
H5DSattach_scale"). :func:`attach` writes the two attributes itself, in one pass, with the
types HDF5 gives them, and files are created with :data:`LIBVER` (the 1.8 format, as
netCDF-4 itself writes: large attributes in dense storage).
"""
import numpy as np

#: HDF5 file-format bounds of every file rattle writes: the 1.8 format (object headers that
#: hold attributes of any size, groups of many links) and nothing newer than needed
LIBVER = ("v108", "latest")

def udunits(unit):
    """A unit in the UDUNITS spelling CF asks for: ``N*m*s/rad`` -> ``N m s/rad``,
    ``kg*m^2`` -> ``kg m^2``; dimensionless is ``1``."""
    return (unit or "1").replace("*", " ")


#: below this many datasets, HDF5's own H5DSattach_scale is as fast and needs no care
_BULK = 16


def coordinate(group, name, data, units, long_name, **opts):
    """A coordinate variable: the dataset ``group/name`` holding ``data``, marked as the
    dimension scale of the dimension ``name``, with ``units`` and ``long_name``."""
    ds = group.create_dataset(name, data=data, **opts)
    ds.make_scale(name)
    ds.attrs["units"] = units
    ds.attrs["long_name"] = long_name
    return ds


def index(group, name, size, long_name, **opts):
    """A coordinate variable that numbers the entries of a dimension: 0, 1, ..., size-1."""
    return coordinate(group, name, np.arange(size, dtype=np.int64), "1", long_name, **opts)


def find(group, name):
    """The dimension scale ``name`` that ``group`` sees: its own, or its nearest
    ancestor's (netCDF's rule for dimensions)."""
    g = group
    while True:
        ds = g.get(name)
        if ds is not None and getattr(ds, "is_scale", False):
            return ds
        if g.name == "/":
            raise KeyError(f"no dimension {name!r} above {group.name}")
        g = g.parent


def attach(scale, datasets, axis=0):
    """Attach the dimension scale ``scale`` to axis ``axis`` of every one of ``datasets``
    (none attached to anything yet when more than a few: the bulk path writes each
    dataset's ``DIMENSION_LIST`` whole)."""
    datasets = list(datasets)
    if len(datasets) < _BULK or any("DIMENSION_LIST" in d.attrs for d in datasets):
        for d in datasets:
            d.dims[axis].attach_scale(scale)
        return
    for d in datasets:
        dimension_list(d, scale, axis)
    reference_list(scale, [d.ref for d in datasets], axis)


def dimension_list(d, scale, axis=0):
    """The ``DIMENSION_LIST`` of a dataset not attached to anything yet: ``scale`` on axis
    ``axis``. The scale must list it back: :func:`reference_list`."""
    import h5py

    dims = np.empty(d.ndim, dtype=object)
    for k in range(d.ndim):  # an axis with no scale: an empty list, as HDF5 writes it
        dims[k] = np.array([scale.ref] if k == axis else [], dtype=h5py.ref_dtype)
    d.attrs.create("DIMENSION_LIST", dims, dtype=h5py.vlen_dtype(h5py.ref_dtype))


def reference_list(scale, refs, axis=0):
    """Add the datasets ``refs`` (object references), attached on axis ``axis``, to the
    ``REFERENCE_LIST`` of ``scale``, in one write."""
    import h5py

    rtype = np.dtype([("dataset", h5py.ref_dtype), ("dimension", "<u4")])
    old = scale.attrs["REFERENCE_LIST"] if "REFERENCE_LIST" in scale.attrs else \
        np.zeros(0, dtype=rtype)
    both = np.zeros(len(old) + len(refs), dtype=rtype)
    both[:len(old)] = old
    both["dataset"][len(old):] = refs
    both["dimension"][len(old):] = axis
    scale.attrs.create("REFERENCE_LIST", both, dtype=rtype)


def attach_dims(ds, dims):
    """Attach the dimensions named ``dims`` (one per axis; found with :func:`find` from the
    dataset's group) to ``ds``."""
    for axis, name in enumerate(dims):
        ds.dims[axis].attach_scale(find(ds.parent, name))
