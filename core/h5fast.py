"""HDF5 objects through HDF5's own calls, for the thousands a large model's result holds.

h5py's ``create_group``, ``create_dataset`` and ``attrs[...] =`` check and convert every
argument anew (0.2-0.3 ms a dataset with its two attributes); the same objects made here
from types and property lists built once cost about a third. The objects are what h5py
makes: text attributes are variable-length UTF-8 strings (read back as ``str``), numbers
float64 or int64 scalars.
"""
import numpy as np


class _Types:
    """HDF5 types and spaces made once, on first use (h5py is imported only then)."""

    def __getattr__(self, name):
        import h5py
        from h5py import h5p, h5s, h5t

        self.text = h5t.py_create(h5py.string_dtype(), logical=True)
        self.text_dtype = h5py.string_dtype()
        self.scalar = h5s.create(h5s.SCALAR)
        self.f8 = h5t.IEEE_F64LE
        self.i8 = h5t.STD_I64LE
        self.gcpl = h5p.create(h5p.GROUP_CREATE)
        return self.__dict__[name]


_T = _Types()


def group(parent, name):
    """A new group ``parent/name`` (h5py Group)."""
    import h5py
    from h5py import h5g

    return h5py.Group(h5g.create(parent.id, name.encode(), gcpl=_T.gcpl))


def text_attr(obj, name, text):
    """The text attribute ``name`` of the HDF5 object ``obj`` (an h5py object or its id)."""
    from h5py import h5a

    oid = obj.id if hasattr(obj, "attrs") else obj  # an h5py object, or its id
    h5a.create(oid, name.encode(), _T.text, _T.scalar).write(
        np.array(text, dtype=_T.text_dtype))


def number_attr(obj, name, value):
    """The scalar attribute ``name``: int64 for an integer, else float64."""
    from h5py import h5a

    oid = obj.id if hasattr(obj, "attrs") else obj  # an h5py object, or its id
    integer = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
    a = h5a.create(oid, name.encode(), _T.i8 if integer else _T.f8, _T.scalar)
    a.write(np.array(value, dtype=np.int64 if integer else np.float64))


def dataset_like(parent, name, like, units, long_name):
    """A dataset ``parent/name`` created as ``like`` is (type, shape, chunks, filters,
    fill value), with the text attributes ``units`` and ``long_name``."""
    import h5py
    from h5py import h5d

    did = h5d.create(parent.id, name.encode(), like.id.get_type(), like.id.get_space(),
                     dcpl=like.id.get_create_plist())
    text_attr(did, "units", units)
    text_attr(did, "long_name", long_name)
    return h5py.Dataset(did)


def array(parent, name, data, units, long_name):
    """A small float64 dataset ``parent/name`` holding ``data`` (a scalar or an array),
    with the text attributes ``units`` and ``long_name``."""
    import h5py
    from h5py import h5d, h5s

    data = np.require(np.asarray(data, dtype=np.float64), requirements="C")
    space = _T.scalar if data.ndim == 0 else h5s.create_simple(data.shape)
    did = h5d.create(parent.id, name.encode(), _T.f8, space)
    did.write(h5s.ALL, h5s.ALL, data)
    text_attr(did, "units", units)
    text_attr(did, "long_name", long_name)
    return h5py.Dataset(did)
