"""Export a result's signals to CSV or ASAM MDF4, for the tools of test-bench data.

``rattle export RESULT.h5 --to csv|mdf [--signals NAME|PATTERN ...] [--states] [-o OUT]``

Built on :func:`rattle.core.results.load_results` (time, signals, states, units, long
names), never on the file's layout; a ``.part`` exports the samples it safely holds.

**CSV** (``OUT.csv``): one header row, ``time [s],mesh.force [N],idler.omega [rad/s]``:
each column's name with its unit (UDUNITS spelling) in brackets, then one row per sample,
comma separated, every number in the shortest text that reads back to the same float64
(Python's ``repr``). pandas reads it as it is (``pd.read_csv(f)``: the columns are named
``"mesh.force [N]"``), so do spreadsheets and plotting tools; a table source reads it back
(``table: {file: OUT.csv, y: mesh.force}``, :mod:`rattle.core.tablefile`).

**MDF4** (``OUT.mf4``, version 4.10, needs asammdf: ``pip install 'rattle[mdf]'``): one
channel group on the time master channel (s), one channel per signal, its unit (UDUNITS)
and long name (the channel's comment); the file's comment names the model and the run.
MDF viewers (asammdf's GUI, Vector CANape, ETAS MDA) open it; values are float64 as stored.

``--signals`` takes names and shell patterns (``mesh*.force``, ``'*.omega'``; several, or
comma separated; the series keep the result's order); a name or pattern that matches
nothing is an error listing near matches.
``--states`` adds the state vector (a state whose name is also a signal's, a body's
``omega``, is exported once). The file is written as ``OUT.part`` and renamed when
complete, so an earlier ``OUT`` survives a failed export.
"""
import difflib
import fnmatch
import os
from pathlib import Path

import numpy as np

from ..core.errors import ModelError
from ..core.results import udunits

FORMATS = {"csv": ".csv", "mdf": ".mf4"}
MDF_EXTRA = "pip install 'rattle[mdf]'"


def default_output(result, to):
    """``RESULT.h5`` (or ``RESULT.h5.part``) -> ``RESULT.csv`` / ``RESULT.mf4`` beside it."""
    path = Path(result)
    name = path.name
    for suffix in (".part", ".h5", ".hdf5", ".nc"):
        if name.endswith(suffix) and len(name) > len(suffix):
            name = name[:-len(suffix)]
    return path.with_name(name + FORMATS[to])


def read_result(path, option="RESULT"):
    """The :class:`~rattle.core.results.Results` of ``path``; a ModelError (exit 2) naming
    it where it is missing or not a rattle result."""
    from ..core.results import load_results

    p = Path(path)
    if not p.is_file():
        raise ModelError("not found" if not p.exists() else "not a regular file", str(path),
                         None, option)
    try:
        res = load_results(p)
    except (OSError, KeyError, ValueError) as exc:
        raise ModelError(f"cannot read it as a rattle result ({exc})", str(path), None,
                         option) from None
    if getattr(res, "time", None) is None or not hasattr(res, "signals"):
        raise ModelError("not a run's result (no time series)", str(path), None, option)
    return res


def series(res, states=False):
    """Every exportable series, name -> (values, unit, long name): the signals, then (with
    ``states``) the states whose names no signal has."""
    out = {}
    pool = dict(res.signals)
    if states:
        pool.update({k: v for k, v in res.states.items() if k not in res.signals})
    for name, values in pool.items():
        out[name] = (np.asarray(values, dtype=np.float64),
                     udunits(res.units.get(name, "")), res.long_names.get(name, name))
    return out


def select(names, patterns):
    """The names that ``patterns`` (names or shell patterns; None: all) pick, in the
    order of ``names``, each once. An unmatched pattern is a ModelError with near matches."""
    if not patterns:
        return list(names)
    picked = set()
    for pat in patterns:
        hits = [n for n in names if n == pat or fnmatch.fnmatchcase(n, pat)]
        if not hits:
            close = difflib.get_close_matches(pat, list(names), n=5, cutoff=0.5)
            near = f"; near: {', '.join(close)}" if close else ""
            raise ModelError(f"{pat!r} matches no signal{near} (the result has "
                             f"{len(names)}: {_listing(list(names))})", None, None,
                             "--signals")
        picked.update(hits)
    return [n for n in names if n in picked]


def _listing(names, n=12):
    return ", ".join(names[:n]) + (", ..." if len(names) > n else "")


def write_csv(path, time, columns):
    """CSV at ``path``: header ``time [s],NAME [UNIT],...``, then one row per sample."""
    header = ["time [s]"] + [f"{name} [{unit}]" for name, (_, unit, _) in columns.items()]
    data = np.column_stack([time] + [v for v, _, _ in columns.values()])
    with open(path, "w", newline="") as fh:
        fh.write(",".join(header) + "\n")
        for row in data.tolist():  # Python floats: repr is the shortest exact text
            fh.write(",".join(map(repr, row)) + "\n")


def write_mdf(path, time, columns, comment):
    """MDF4 (4.10) at ``path``: one channel group, one channel per column."""
    try:
        from asammdf import MDF, Signal
    except ImportError:
        raise ModelError(f"writing MDF4 needs asammdf: {MDF_EXTRA}", None, None,
                         "--to") from None
    mdf = MDF(version="4.10")
    try:
        mdf.header.comment = comment
        sigs = [Signal(values, time, name=name, unit=unit, comment=long_name)
                for name, (values, unit, long_name) in columns.items()]
        if sigs:
            mdf.append(sigs, comment=comment)
        with open(path, "wb") as fh:
            mdf.save(fh, overwrite=True)
    finally:
        mdf.close()


def export(result, to, out=None, patterns=None, states=False):
    """Export ``result`` (a result file) to ``out`` (default :func:`default_output`) as
    ``to`` (``csv`` or ``mdf``); returns (out, number of series, number of samples)."""
    from ..core.outpath import check_output

    if to not in FORMATS:
        raise ModelError(f"unknown format {to!r}; one of {', '.join(FORMATS)}", None, None,
                         "--to")
    out = Path(out) if out is not None else default_output(result, to)
    check_output(out, "-o")
    if out.exists() and Path(result).exists() and out.samefile(result):
        raise ModelError(f"{str(out)!r} is the result itself; name another file", None,
                         None, "-o")
    if to == "mdf":
        try:
            import asammdf  # noqa: F401 (an optional extra): before any work
        except ImportError:
            raise ModelError(f"writing MDF4 needs asammdf: {MDF_EXTRA}", None, None,
                             "--to") from None
    res = read_result(result)
    pool = series(res, states)
    columns = {n: pool[n] for n in select(list(pool), patterns)}
    time = np.asarray(res.time, dtype=np.float64)
    part = Path(f"{out}.part")
    try:
        if to == "csv":
            write_csv(part, time, columns)
        else:
            status = res.attrs.get("status", "")
            write_mdf(part, time, columns,
                      f"rattle export of {Path(result).name} (model "
                      f"{res.attrs.get('model_name', '?')}, {status}, rattle "
                      f"{res.attrs.get('rattle_version', '?')})")
        os.replace(part, out)
    except OSError as exc:  # a full disk, a folder gone meanwhile
        part.unlink(missing_ok=True)
        raise ModelError(f"cannot write {str(out)!r}: {exc.strerror or exc}", None, None,
                         "-o") from None
    except BaseException:  # Ctrl-C: no half-written file left beside the result
        part.unlink(missing_ok=True)
        raise
    return out, len(columns), len(time)
