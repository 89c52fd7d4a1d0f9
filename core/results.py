"""HDF5 result files: written chunk by chunk during a run, read back without rattle too.

Layout (every dataset carries ``unit`` and ``description`` attributes)::

    /                       attrs: format, rattle_version, created, model_name, complete,
                                   status, t_start, t_end
    /time                   (n,) s
    /signals/BLOCK/OUTPUT   (n,) recorded outputs; attrs also max / min over solver steps
    /states/NAME/STATE      (n,) the state vector (DOF positions and speeds, internal states,
                                 energy ledger)
    /events/PAIR/time       (m,) s, impact times of a clearance element (backlash pair)
    /events/PAIR/flank      (m,) +1 drive flank, -1 coast flank
    /events/PAIR/velocity   (m,) m/s, Xdot at the impact (signed)
                            attrs: impacts_drive, impacts_coast, time_contact_drive,
                                   time_contact_coast (s), m_eq (kg, equivalent mass of
                                   the pair, 1 / (R_a^2 / J_a + R_b^2 / J_b))
    /solver                 attrs: settings and statistics (steps, rejected, rhs_evaluations,
                                   events, wall_time, compile_time, cache)
    /model/yaml             the model file's text; attrs: overrides
    /model/parameters/BLOCK/PARAM   resolved parameter values in SI, attr unit

The file is created with ``complete = False`` and marked complete only at the end of a run.
"""
from dataclasses import dataclass, field
import datetime as _dt

import numpy as np

FORMAT = "rattle-result/1"


def _split(name):
    head, _, tail = name.partition(".")
    return head, tail or "value"


class ResultWriter:
    def __init__(self, path, model, layout, recorded, version, chunk):
        import h5py

        self.path = path
        self.f = h5py.File(path, "w")
        f = self.f
        f.attrs["format"] = FORMAT
        f.attrs["rattle_version"] = version
        f.attrs["created"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        f.attrs["model_name"] = model.name
        f.attrs["complete"] = False
        f.attrs["status"] = "running"
        f.attrs["t_start"] = model.scenario["t_start"]
        f.attrs["t_end"] = model.scenario["t_end"]
        opts = dict(maxshape=(None,), chunks=(max(16, chunk),), compression="gzip",
                    compression_opts=4, shuffle=True)
        self.time = f.create_dataset("time", shape=(0,), dtype="f8", **opts)
        self.time.attrs["unit"] = "s"
        self.time.attrs["description"] = "time axis of the samples"
        self.sig = []
        for s in recorded:
            g, n = _split(s.name)
            ds = f.require_group("signals").require_group(g).create_dataset(
                n, shape=(0,), dtype="f8", **opts)
            ds.attrs["unit"] = s.unit
            ds.attrs["description"] = s.description
            self.sig.append(ds)
        self.states = []
        for name, unit in zip(layout.state_names, layout.state_units):
            g, n = _split(name)
            ds = f.require_group("states").require_group(g).create_dataset(
                n, shape=(0,), dtype="f8", **opts)
            ds.attrs["unit"] = unit
            ds.attrs["description"] = f"state {name}"
            self.states.append(ds)
        self.events = []
        ev = f.require_group("events")
        for i in layout.clearances:
            kb = layout.kernels[i]
            g = ev.require_group(kb.name)
            g.attrs["description"] = f"impacts of clearance element {kb.name} ({kb.spec.cls.name})"
            t = g.create_dataset("time", shape=(0,), dtype="f8", **opts)
            t.attrs["unit"] = "s"
            t.attrs["description"] = "time of entry into contact"
            fl = g.create_dataset("flank", shape=(0,), dtype="i1", **opts)
            fl.attrs["unit"] = "1"
            fl.attrs["description"] = "+1 drive flank (X = +b/2), -1 coast flank (X = -b/2)"
            v = g.create_dataset("velocity", shape=(0,), dtype="f8", **opts)
            v.attrs["unit"] = "m/s"
            v.attrs["description"] = "impact velocity Xdot at the entry (signed)"
            self.events.append((g, t, fl, v))
        mg = f.require_group("model")
        mg.create_dataset("yaml", data=model.text)
        mg["yaml"].attrs["description"] = "text of the model file as run"
        mg.attrs["overrides"] = list(model.overrides)
        pg = mg.require_group("parameters")
        for name, spec in model.blocks.items():
            bg = pg.require_group(name)
            bg.attrs["type"] = spec.cls.name
            for prm in spec.cls.params:
                v = spec.values.get(prm.name)
                if v is None:
                    continue
                if isinstance(v, str):
                    bg.attrs[prm.name] = v
                    continue
                try:
                    arr = np.asarray(v, dtype=float)
                except (TypeError, ValueError):
                    bg.attrs[prm.name] = repr(v)
                    continue
                ds = bg.create_dataset(prm.name, data=arr)
                ds.attrs["unit"] = prm.unit
                ds.attrs["description"] = prm.doc
        f.flush()

    @staticmethod
    def _append(ds, data):
        n = ds.shape[0]
        ds.resize((n + len(data),))
        ds[n:] = data

    def append(self, t, states, sigs):
        if len(t) == 0:
            return
        self._append(self.time, t)
        for j, ds in enumerate(self.sig):
            self._append(ds, sigs[:, j])
        for j, ds in enumerate(self.states):
            self._append(ds, states[:, j])

    def append_events(self, ev_t, ev_pair, ev_flank, ev_v):
        for c, (_, t, fl, v) in enumerate(self.events):
            m = ev_pair == c
            if m.any():
                self._append(t, ev_t[m])
                self._append(fl, ev_flank[m])
                self._append(v, ev_v[m])
        self.f.flush()

    def finish(self, status, solver_attrs, peaks, contact_stats, complete, masses=()):
        f = self.f
        sg = f.require_group("solver")
        for k, v in solver_attrs.items():
            sg.attrs[k] = v if v is not None else "none"
        for ds, (mx, mn) in zip(self.sig, peaks):
            if mx is not None:
                ds.attrs["max"] = mx
                ds.attrs["min"] = mn
        for (g, *_), row in zip(self.events, contact_stats):
            g.attrs["impacts_drive"] = int(row[0])
            g.attrs["impacts_coast"] = int(row[1])
            g.attrs["time_contact_drive"] = float(row[2])
            g.attrs["time_contact_coast"] = float(row[3])
        for (g, *_), m in zip(self.events, masses):
            g.attrs["m_eq"] = float(m)
        f.attrs["status"] = status
        f.attrs["complete"] = bool(complete)
        f.close()

    def close(self):
        try:
            self.f.close()
        except Exception:
            pass


@dataclass
class Results:
    """A result file read into numpy arrays."""

    path: str
    attrs: dict
    time: np.ndarray
    signals: dict
    units: dict
    states: dict
    events: dict
    solver: dict
    model_yaml: str
    parameters: dict = field(default_factory=dict)

    def __getitem__(self, name):
        if name in self.signals:
            return self.signals[name]
        return self.states[name]


def load_results(path):
    """Read a result file: signals, states and events as numpy arrays (see module doc)."""
    import h5py

    def walk(group):
        out = {}
        for g in group:
            for n in group[g]:
                out[f"{g}.{n}"] = group[g][n]
        return out

    with h5py.File(path, "r") as f:
        attrs = dict(f.attrs)
        sig = walk(f["signals"]) if "signals" in f else {}
        sts = walk(f["states"]) if "states" in f else {}
        units = {k: v.attrs.get("unit", "") for k, v in {**sts, **sig}.items()}
        signals = {k: v[()] for k, v in sig.items()}
        states = {k: v[()] for k, v in sts.items()}
        events = {}
        for name, g in f.get("events", {}).items():
            events[name] = {k: g[k][()] for k in g}
            events[name].update({k: g.attrs[k] for k in g.attrs if k != "description"})
        solver = dict(f["solver"].attrs) if "solver" in f else {}
        params = {}
        for name, g in f["model/parameters"].items():
            params[name] = {k: g[k][()] for k in g}
            params[name].update({k: g.attrs[k] for k in g.attrs})
        return Results(path=str(path), attrs=attrs, time=f["time"][()], signals=signals,
                       units=units, states=states, events=events, solver=solver,
                       model_yaml=f["model/yaml"][()].decode()
                       if isinstance(f["model/yaml"][()], bytes) else f["model/yaml"][()],
                       parameters=params)
