"""One trace from an ASAM MDF4 file, for a table read from a measured file
(:mod:`rattle.core.tablefile`). asammdf is an optional extra (``pip install 'rattle[mdf]'``)
and is imported only here, when a model names an MDF4 file."""
import difflib

import numpy as np

from .tablefile import TableFileError

MDF_EXTRA = "pip install 'rattle[mdf]'"


def _asammdf(file):
    try:
        import asammdf
    except ImportError:
        raise TableFileError("file", f"{file}: reading an MDF4 file needs asammdf: "
                                     f"{MDF_EXTRA}") from None
    return asammdf


def read_mdf(path, file, names, group):
    """(names, (x, y), units, where) of channel ``names[1]`` of the MDF file at ``path``
    (``file``: as the model names it), against its group's time axis or the channel
    ``names[0]`` of the same group."""
    asammdf = _asammdf(file)
    x_name, y_name = names
    try:
        mdf = asammdf.MDF(path)
    except Exception as exc:  # asammdf raises several types for a damaged file
        raise TableFileError("file", f"{file}: cannot read it as MDF: {exc}") from None
    try:
        channels = [n for n in mdf.channels_db]
        if y_name is None:
            raise TableFileError("y", f"{file}: name the channel (y: NAME); channels: "
                                      f"{_listing(channels)}")
        g, i = _locate(mdf, file, "y", y_name, group)
        master = _master(mdf, g)
        sig = mdf.get(y_name, group=g, index=i)
        ys = _samples(file, "y", y_name, sig.samples)
        if x_name is None or master is not None and x_name == master[0]:
            xs = np.asarray(sig.timestamps, dtype=np.float64)
            x_name = master[0] if master else "time"
            x_unit = (master[1] if master else None) or "s"
        else:
            gx, ix = _locate(mdf, file, "x", x_name, g)
            xsig = mdf.get(x_name, group=gx, index=ix)
            if not np.array_equal(xsig.timestamps, sig.timestamps):
                raise TableFileError("x", f"{file}: channels {x_name!r} and {y_name!r} are "
                                          f"not sampled at the same times")
            xs, x_unit = _samples(file, "x", x_name, xsig.samples), xsig.unit
        if len(xs) < 2:
            raise TableFileError("y", f"{file}: channel {y_name!r} has {len(xs)} samples; "
                                      f"a table needs at least two")
        from .tablefile import _unit

        return ((x_name, y_name), (xs, ys), (_unit(x_unit), _unit(sig.unit)),
                _Samples())
    finally:
        mdf.close()


class _Samples:
    """Row -> 'sample N' (picklable)."""

    def __call__(self, row):
        return f"sample {int(row)}"


def _listing(channels, n=20):
    shown = ", ".join(channels[:n])
    return shown + (f", ... ({len(channels)} in all)" if len(channels) > n else "")


def _locate(mdf, file, key, name, group):
    """(group, index) of the channel ``name``; ``group`` picks one where it occurs twice."""
    where = mdf.channels_db.get(name)
    if not where:
        channels = list(mdf.channels_db)
        close = difflib.get_close_matches(name, channels, n=3)
        hint = f" (did you mean {', '.join(map(repr, close))}?)" if close else ""
        raise TableFileError(key, f"{file}: no channel {name!r}{hint}; channels: "
                                  f"{_listing(channels)}")
    if group is not None:
        where = [w for w in where if w[0] == group]
        if not where:
            raise TableFileError("group", f"{file}: channel {name!r} is not in group "
                                          f"{group}")
    if len(where) > 1:
        groups = ", ".join(str(w[0]) for w in where)
        raise TableFileError("group" if key == "y" else key,
                             f"{file}: channel {name!r} is in groups {groups}; pick one "
                             f"with group: N")
    return where[0]


def _master(mdf, g):
    """(name, unit) of group ``g``'s master channel, or None."""
    i = mdf.masters_db.get(g)
    if i is None:
        return None
    ch = mdf.groups[g].channels[i]
    return ch.name, ch.unit


def _samples(file, key, name, samples):
    """A channel's samples as float64; refused if not numbers or not finite."""
    samples = np.asarray(samples)
    if samples.ndim != 1 or samples.dtype.kind not in "fiub":
        raise TableFileError(key, f"{file}: channel {name!r} does not hold numbers "
                                  f"({samples.dtype}, shape {samples.shape})")
    out = samples.astype(np.float64)
    bad = np.flatnonzero(~np.isfinite(out))
    if len(bad):
        raise TableFileError(key, f"{file}: channel {name!r}: sample {int(bad[0])} is "
                                  f"{out[bad[0]]!r}, not a finite number")
    return out
