"""Reading a run's result file back: :func:`load_results` and the :class:`Results` it gives.

Every format rattle has written reads: format 4 (netCDF dimensions for the contact records
and the metric windows), 3 (contact records whose entry time was named ``time``), 2 (impacts
only) and 1; an unfinished run's ``.part`` reads as far as it was safely flushed
(``samples_written``, each event group's ``written``). The layout is in
:mod:`rattle.core.results`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .ncdim import udunits

if TYPE_CHECKING:
    import os

    import h5py
    import pandas
    import xarray
    from numpy.typing import NDArray

#: the names of a contact record's columns in the file that differ from the in-memory ones
#: (format 4: ``entry_time``; the column keeps the loop's name ``time`` in ``events``)
_EVENT_NAMES = {"entry_time": "time"}

#: coordinate variables of a file that are not data (contact and window numbers)
_INDEX = ("contact_record", "window")


@dataclass
class Results:
    """A result file read into numpy arrays.

    ``time`` (s); ``signals`` and ``states``: {``BLOCK.OUTPUT``: array}; ``units`` and
    ``long_names`` of both; ``peaks``: {signal: (max, min)} over the solver's steps;
    ``events``: {pair: {column: array, count: value}} (columns ``time`` (the entry),
    ``velocity``, ``exit_time``, ``exit_velocity``, ``peak_force``, ``flank``); ``solver``,
    ``attrs``: the ``/solver`` and root attributes; ``parameters``: {block: {name: value}}
    in SI; ``metrics``: {``window``: {t_start, t_mid, t_end, engine_speed}, pair: {metric:
    array}} per time window (``rattle run``'s ``/metrics``); ``orders``: the order map of
    ``rattle report`` (``/orders``) or None; ``metric_units``: {group.name: unit};
    ``analyses``: the groups ``rattle modes``, ``response`` or ``campbell`` wrote into the
    file (:func:`read_group`)."""

    path: str
    attrs: dict[str, Any]
    time: NDArray[np.float64]
    signals: dict[str, NDArray[np.float64]]
    units: dict[str, str]
    states: dict[str, NDArray[np.float64]]
    events: dict[str, dict[str, Any]]
    solver: dict[str, Any]
    model_yaml: str
    parameters: dict[str, dict[str, Any]] = field(default_factory=dict)
    long_names: dict[str, str] = field(default_factory=dict)
    # signal -> (max, min) over the solver's steps
    peaks: dict[str, tuple[float, float]] = field(default_factory=dict)
    metrics: dict[str, dict[str, NDArray[Any]]] = field(default_factory=dict)
    orders: dict[str, Any] | None = None
    metric_units: dict[str, str] = field(default_factory=dict)
    # /modes, /response, /campbell: read_group
    analyses: dict[str, dict[str, Any]] = field(default_factory=dict)

    def __getitem__(self, name: str) -> NDArray[np.float64]:
        if name in self.signals:
            return self.signals[name]
        return self.states[name]

    def __repr__(self) -> str:
        n = len(self.time)
        span = f"{self.time[0]:g}..{self.time[-1]:g} s" if n else "no sample"
        status = "complete" if self.attrs.get("complete", 1) else \
            f"incomplete: {self.attrs.get('status', '?')}"
        contacts = sum(len(ev.get("velocity", ())) for ev in self.events.values())
        return (f"<rattle result of model {self.attrs.get('model_name', '?')!r} ({status}): "
                f"{n} samples, {span}; {len(self.signals)} signals, {len(self.states)} "
                f"states, {len(self.events)} clearance pairs ({contacts} contacts); "
                f"{self.path}>")

    def to_xarray(self, states: bool = False) -> xarray.Dataset:
        """One ``xarray.Dataset``: every signal (and, with ``states=True``, every state) as
        a variable named ``BLOCK.OUTPUT`` on the ``time`` coordinate, with ``units`` and
        ``long_name``; each pair's contact records as ``PAIR.entry_time``, ``PAIR.flank``,
        ``PAIR.velocity``, ``PAIR.exit_time``, ``PAIR.exit_velocity``, ``PAIR.peak_force``
        on a dimension ``PAIR.contact_record`` (numbered from 0); the file's attributes.
        Needs xarray (``pip install 'rattle[xarray]'``). The whole file as it is, group by
        group: ``xarray.open_datatree(path)``."""
        try:
            import xarray as xr
        except ImportError:  # pragma: no cover
            raise ImportError("to_xarray needs xarray: pip install 'rattle[xarray]'") \
                from None
        data: dict[str, Any] = {}
        series = {**self.signals, **(self.states if states else {})}
        for name, values in series.items():
            data[name] = ("time", values, {"units": udunits(self.units.get(name, "")),
                                           "long_name": self.long_names.get(name, name)})
        coords: dict[str, Any] = {
            "time": ("time", self.time, {"units": "s", "standard_name": "time"})}
        for pair, ev in self.events.items():
            dim = f"{pair}.contact_record"
            coords[dim] = (dim, np.arange(len(ev["time"])), {"units": "1"})
            xdot = {"units": ev.get("velocity_units", "m/s")}
            for key, name, attrs in (
                    ("time", "entry_time", {"units": "s"}), ("flank", "flank", {"units": "1"}),
                    ("velocity", "velocity", xdot), ("exit_time", "exit_time", {"units": "s"}),
                    ("exit_velocity", "exit_velocity", xdot),
                    ("peak_force", "peak_force", {"units": ev.get("peak_force_units", "")})):
                if key in ev:
                    data[f"{pair}.{name}"] = (dim, ev[key], attrs)
        attrs = {k: (v.item() if hasattr(v, "item") else v) for k, v in self.attrs.items()}
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def to_dataframe(self, states: bool = False) -> pandas.DataFrame:
        """A ``pandas.DataFrame`` of the signals (and states) indexed by time (s); the units
        are in ``df.attrs["units"]``. Needs pandas."""
        import pandas as pd

        series = {**self.signals, **(self.states if states else {})}
        df = pd.DataFrame(series, index=pd.Index(self.time, name="time"))
        df.attrs["units"] = {n: self.units.get(n, "") for n in series}
        return df


def units_of(ds: h5py.Dataset) -> str:
    """The unit of a dataset: ``units`` (format 2 on), ``unit`` (format 1)."""
    a = ds.attrs
    u = a["units"] if "units" in a else a.get("unit", "")
    return u.decode() if isinstance(u, bytes) else str(u)


def read_events(group: h5py.Group, m: int | None = None) -> dict[str, Any]:
    """One pair's contact records from its group ``/events/PAIR`` (the first ``m`` rows):
    {column: array} with the in-memory names (``time`` for the entry), the ``*_units`` of
    velocity and peak force, and the group's counts."""
    ev = {_EVENT_NAMES.get(k, k): group[k][:m] for k in group if k not in _INDEX}
    for key in ("velocity", "peak_force"):
        if key in group:
            ev[f"{key}_units"] = units_of(group[key])
    ev.update({k: group.attrs[k] for k in group.attrs
               if k not in ("description", "long_name", "written")})
    return ev


def read_metrics(f: h5py.Group) -> tuple[dict[str, dict[str, NDArray[Any]]], dict[str, str]]:
    """``/metrics`` as {``window``: {t_start, t_mid, t_end, engine_speed}, pair: {metric:
    array}} and {``group.metric``: unit}; format 3 kept the window's times in the group
    ``/metrics/window``, format 4 has them beside the coordinate ``/metrics/window``."""
    out: dict[str, dict[str, NDArray[Any]]] = {}
    units: dict[str, str] = {}
    if "metrics" not in f:
        return out, units
    g = f["metrics"]
    window = {}
    for name, item in g.items():
        if name == "window" and not hasattr(item, "shape"):  # format 3: a group
            for k, ds in item.items():
                window[k] = ds[()]
                units[f"window.{k}"] = units_of(ds)
        elif hasattr(item, "shape"):
            if name != "window":
                window[name] = item[()]
                units[f"window.{name}"] = units_of(item)
        else:
            out[name] = {k: ds[()] for k, ds in item.items()}
            units.update({f"{name}.{k}": units_of(ds) for k, ds in item.items()})
    out["window"] = window
    return out, units


def read_orders(f: h5py.Group) -> dict[str, Any] | None:
    """``/orders`` (``rattle report``'s order map) as {name: array, attribute: value}, or
    None."""
    if "orders" not in f:
        return None
    g = f["orders"]
    out = {k: g[k][()] for k in g if k not in _INDEX}
    out.update(dict(g.attrs))
    return out


#: the groups of the analysis commands (``-o``): rattle modes, response, campbell
ANALYSES = ("modes", "response", "campbell")


def read_group(g: h5py.Group) -> dict[str, Any]:
    """A group as {name: array (strings as str), subgroup: {...}, ``attrs``: {...},
    ``units``: {name: unit}}: the plain reading of an analysis group."""
    out: dict[str, Any] = {"attrs": dict(g.attrs), "units": {}}
    for name, item in g.items():
        if hasattr(item, "shape"):
            out[name] = item.asstr()[()] if item.dtype.kind == "O" else item[()]
            if "units" in item.attrs:
                out["units"][name] = units_of(item)
        else:
            out[name] = read_group(item)
    return out


@dataclass(repr=False)
class Analyses:
    """A file that holds analysis groups only (``rattle modes -o m.h5``): {group:
    :func:`read_group`} in ``groups``."""

    path: str
    groups: dict[str, dict[str, Any]]

    def __getitem__(self, name: str) -> dict[str, Any]:
        return self.groups[name]

    def __repr__(self) -> str:
        return f"<rattle analyses {', '.join(self.groups) or '(none)'}; {self.path}>"


def _series(group: h5py.Group, n: int | None, out_units: dict[str, str],
            out_names: dict[str, str],
            peaks: dict[str, tuple[float, float]] | None = None
            ) -> dict[str, NDArray[np.float64]]:
    """{``GROUP.NAME``: first ``n`` values} of ``/signals`` or ``/states`` (each dataset
    opened once: a large model's file has tens of thousands); their units, long names and,
    into ``peaks``, the true peaks (attributes ``max``, ``min``) of the signals."""
    out: dict[str, NDArray[np.float64]] = {}
    for g in group:
        for name, ds in group[g].items():
            key = f"{g}.{name}"
            out[key] = ds[()] if n is None else ds[:n]
            out_units[key] = units_of(ds)
            a = ds.attrs
            out_names[key] = str(a["long_name"] if "long_name" in a else
                                 a.get("description", key))
            if peaks is not None and "max" in a and "min" in a:
                peaks[key] = (float(a["max"]), float(a["min"]))
    return out


def load_results(path: str | os.PathLike[str]) -> Results:
    """Read a result file (or the ``.part`` of an unfinished run) into numpy arrays.

    Returns :class:`Results`: ``time`` (s), ``signals`` and ``states`` (name -> array),
    ``units``, ``events`` (pair -> time, flank, velocity and counts), ``solver``, ``attrs``,
    ``parameters``, ``model_yaml``, ``metrics``, ``orders``; ``.to_xarray()`` and
    ``.to_dataframe()`` convert it. An incomplete file is read as far as it was safely
    flushed (``samples_written``)."""
    import h5py

    with h5py.File(path, "r") as f:
        attrs = dict(f.attrs)
        # an incomplete file (a .part) is read as far as it was flushed
        n = None if attrs.get("complete", True) else (
            attrs.get("samples_written", 0) if "Conventions" in attrs  # format 2
            else attrs.get("samples_written"))
        units: dict[str, str] = {}
        long_names: dict[str, str] = {}
        states = _series(f["states"], n, units, long_names) if "states" in f else {}
        peaks: dict[str, tuple[float, float]] = {}
        signals = (_series(f["signals"], n, units, long_names, peaks) if "signals" in f
                   else {})
        events = {name: read_events(g, None if n is None else g.attrs.get("written"))
                  for name, g in f.get("events", {}).items()}
        params = {}
        for name, g in f["model/parameters"].items():
            params[name] = {k: ds[()] for k, ds in g.items() if not _is_axis(ds)}
            params[name].update({k: g.attrs[k] for k in g.attrs})
        metrics, metric_units = read_metrics(f)
        text = f["model/yaml"][()]
        return Results(path=str(path), attrs=attrs, time=f["time"][:n], signals=signals,
                       units=units, states=states, events=events,
                       solver=dict(f["solver"].attrs) if "solver" in f else {},
                       model_yaml=text.decode() if isinstance(text, bytes) else text,
                       parameters=params, long_names=long_names, peaks=peaks,
                       metrics=metrics, orders=read_orders(f), metric_units=metric_units,
                       analyses={k: read_group(f[k]) for k in ANALYSES if k in f})


def _is_axis(ds: h5py.Dataset) -> bool:
    """A parameter's axis numbering (format 4: ``table_row``, ...), not a parameter."""
    return bool(getattr(ds, "is_scale", False))
