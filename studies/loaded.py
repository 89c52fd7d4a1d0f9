"""Reading back whatever rattle wrote: :func:`load` (``rattle.load``), and a study archive
whole: its summary, design, failed runs and saved series (:class:`StudyResults`; the layout
is in :mod:`rattle.studies.archive`)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.errors import ModelError
from ..core.reading import ANALYSES, Analyses, Results, load_results, read_events, \
    read_group, units_of
from .archive import READ_FORMATS, load_summary

if TYPE_CHECKING:
    import os

    import h5py
    import pandas
    from numpy.typing import NDArray

    from .archive import Summary


@dataclass(repr=False)
class StudyResults:
    """A ``rattle sweep`` archive in numpy arrays.

    ``table``: the summary, {column: array} in run_id order (``table.units``);
    ``summary``: the same as a pandas DataFrame (units in ``summary.attrs["units"]``);
    ``parameters``: the design, {parameter path: values per design point} in SI, with
    ``parameter_units``; ``failed``: the rows whose status is not ok, {run_id, status,
    error}; ``saved_runs``: the run_ids whose series the archive holds (``series(run_id)``
    reads one as a :class:`rattle.core.reading.Results`); ``attrs`` and ``study``: the
    root's and ``/study``'s attributes; ``study_yaml``, ``model_yaml``: the texts."""

    path: str
    attrs: dict[str, Any]
    study: dict[str, Any]
    table: Summary
    parameters: dict[str, NDArray[Any]]
    parameter_units: dict[str, str]
    study_yaml: str
    model_yaml: str
    saved_runs: list[int] = field(default_factory=list)

    @property
    def summary(self) -> pandas.DataFrame:
        """The summary table as a pandas DataFrame, one row per run (needs pandas)."""
        df = self.table.to_frame()
        df.attrs["units"] = dict(self.table.units)
        return df

    @property
    def failed(self) -> dict[str, NDArray[Any]]:
        """{run_id, status, error} of every run whose status is not ``ok``."""
        t = self.table
        if "status" not in t:
            return {"run_id": np.zeros(0, dtype=np.int64), "status": np.zeros(0, dtype=str),
                    "error": np.zeros(0, dtype=str)}
        bad = t["status"] != "ok"
        return {k: t[k][bad] for k in ("run_id", "status", "error") if k in t}

    def series(self, run_id: int) -> Results:
        """The saved time series and contact records of one run (``save_series``)."""
        import h5py

        with h5py.File(self.path, "r") as f:
            width = max(4, len(str(max(int(f.attrs.get("n_runs", 1)) - 1, 1))))
            name = f"runs/{int(run_id):0{width}d}"
            if name not in f:
                raise KeyError(f"the archive holds no series of run {run_id} (saved: "
                               f"{', '.join(map(str, self.saved_runs)) or 'none'})")
            g = f[name]
            signals: dict[str, NDArray[np.float64]] = {}
            units: dict[str, str] = {}
            names: dict[str, str] = {}
            for blk, sg in g.get("signals", {}).items():
                for out, ds in sg.items():
                    key = f"{blk}.{out}"
                    signals[key], units[key] = ds[()], units_of(ds)
                    names[key] = str(ds.attrs.get("long_name", key))
            events = {pair: read_events(eg) for pair, eg in g.get("events", {}).items()}
            return Results(path=f"{self.path}:{name}", attrs=dict(g.attrs), time=g["time"][()],
                           signals=signals, units=units, states={}, events=events, solver={},
                           model_yaml=self.model_yaml, long_names=names)

    def __repr__(self) -> str:
        st = self.table.get("status", np.zeros(0, dtype=str))
        counts = ", ".join(f"{np.sum(st == s)} {s}" for s in ("ok", "failed", "lost"))
        varied = ", ".join(f"{p} [{self.parameter_units.get(p) or '1'}]"
                           for p in self.parameters) or "none"
        state = "complete" if self.attrs.get("complete") else \
            f"incomplete: {self.attrs.get('status', '?')}"
        return (f"<rattle study {self.attrs.get('study_name', '?')!r} of model "
                f"{self.attrs.get('model_name', '?')!r} ({state}): {len(st)} of "
                f"{self.attrs.get('n_runs', '?')} runs ({counts}); varied: {varied}; "
                f"{self.path}>")


def _text(ds: h5py.Dataset) -> str:
    v = ds[()]
    return v.decode() if isinstance(v, bytes) else str(v)


def load_study_archive(path: str | os.PathLike[str]) -> StudyResults:
    """Read a study archive (``rattle sweep``'s ``ARCHIVE.h5``, or its ``.part``)."""
    import h5py

    table = load_summary(path)
    with h5py.File(path, "r") as f:
        if f.attrs.get("format") not in READ_FORMATS:
            raise ModelError("not a rattle study archive", str(path))
        sg = f["study"]
        points = sg.get("points", {})
        params: dict[str, NDArray[Any]] = {}
        units: dict[str, str] = {}
        for name, ds in points.items():
            if name == "point":  # the coordinate
                continue
            params[name] = ds.asstr()[()] if ds.dtype.kind == "O" else ds[()]
            units[name] = units_of(ds)
        saved = sorted(int(k) for k in f.get("runs", {}))
        return StudyResults(path=str(path), attrs=dict(f.attrs), study=dict(sg.attrs),
                            table=table, parameters=params, parameter_units=units,
                            study_yaml=_text(sg["yaml"]), model_yaml=_text(sg["model_yaml"]),
                            saved_runs=saved)


def load(path: str | os.PathLike[str]) -> Results | StudyResults | Analyses:
    """Read any file rattle writes, by what it holds: a run's result (``rattle run``,
    ``rattle.simulate``; also the ``.part`` of a run that did not finish) as
    :class:`rattle.core.reading.Results`, a study archive (``rattle sweep``) as
    :class:`StudyResults`, a file of analysis groups only (``rattle modes``, ``response``,
    ``campbell`` with ``-o``) as :class:`rattle.core.reading.Analyses`. ``.to_xarray()``
    and ``.to_dataframe()`` convert a run's result; ``xarray.open_datatree(path)`` opens any
    of them as it is. A file that is none of these raises ``ModelError``."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            fmt = str(f.attrs.get("format", ""))
            groups = [k for k in ANALYSES if k in f]
            analyses = {k: read_group(f[k]) for k in groups} if not fmt else None
    except OSError as exc:
        raise ModelError(f"cannot read it as HDF5 ({exc})", str(path)) from None
    if fmt.startswith("rattle-study"):
        return load_study_archive(path)
    if fmt.startswith("rattle-result") or (not fmt and not groups):
        return load_results(path)  # format 1 files had no format attribute
    if groups and analyses is not None:
        return Analyses(str(path), analyses)
    raise ModelError(f"not a file rattle wrote (format {fmt!r})", str(path))
