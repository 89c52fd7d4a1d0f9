"""Rattle metrics of backlash pairs, from the contact records and the recorded mesh force.

Impact sequences are chaotic: compare these statistics over windows or ensembles, never
impact by impact (docs/physics.md section 11). Every function here takes the result of a run
(``simulate``) or a loaded result file (``rattle.load``).

Per pair (clearance element) over the whole run or per window; a contact belongs to the
window of its entry:

- ``entries``, ``entries_drive``, ``entries_coast``, ``entry_rate`` (1/s): every located
  entry into contact;
- ``impacts``, ``impacts_drive``, ``impacts_coast``, ``impact_rate`` (1/s): the entries
  whose energy 1/2 m_eq Xdot^2 reaches the impact threshold (``solver.impact_energy``,
  :mod:`rattle.core.impacts`), with the pair's equivalent mass
  m_eq = 1 / (R_a^2 / J_a + R_b^2 / J_b);
- ``v_impact_mean``, ``v_impact_max``, ``v_impact_rms`` (m/s): |Xdot| at the impacts;
- ``impact_energy`` (J): sum of 1/2 m_eq v^2 over the impacts (the kinetic energy of the
  relative motion that each impact absorbs); ``rattle_power`` (W) = impact_energy / duration;
- ``contact_force_peak`` (N): the largest peak force of the window's contacts (from the
  solver's steps, see the loop's contact records);
- ``force_peak`` (N, from the solver's steps when whole-run, else from the samples),
  ``force_rms``, ``force_std`` (N, from the samples);
- ``impulse_per_impact`` (N s): integral of |F| dt over the window divided by the impacts;
- ``separation_fraction``: fraction of the time spent in the gap (from the located contact
  times when whole-run, else from the sampled contact state).
"""
import math

import numpy as np

from ..core import impacts as _impacts
from ..core.model import SOLVER_FIELDS
from ..core.system import pair_masses  # noqa: F401 (part of the metrics' API)
from .metric_units import ANGULAR_METRIC_UNITS, METRIC_UNITS  # noqa: F401

DEFAULT_IMPACT_ENERGY = SOLVER_FIELDS["impact_energy"][1]


def impact_threshold(ev):
    """The impact-energy threshold (J) a pair's records were counted with."""
    return float(ev.get("impact_energy_threshold", DEFAULT_IMPACT_ENERGY))


def _window_stats(t, force, contact, ev, t0, t1, m_eq, e_min):
    v_all = np.asarray(ev["velocity"], dtype=float)
    t_in = np.asarray(ev["time"], dtype=float)
    flank = np.asarray(ev["flank"])
    inside = (t_in >= t0) & (t_in < t1)
    entry = inside & _impacts.is_entry(v_all)
    impact = inside & _impacts.is_impact(v_all, m_eq, e_min)
    v = np.abs(v_all[impact])
    n = int(impact.sum())
    dur = t1 - t0
    m = (t >= t0) & (t <= t1)
    F = force[m] if force is not None else np.zeros(0)
    out = {
        "entries": int(entry.sum()),
        "entries_drive": int(np.sum(entry & (flank > 0))),
        "entries_coast": int(np.sum(entry & (flank < 0))),
        "entry_rate": int(entry.sum()) / dur if dur > 0 else math.nan,
        "impacts": n,
        "impacts_drive": int(np.sum(impact & (flank > 0))),
        "impacts_coast": int(np.sum(impact & (flank < 0))),
        "impact_rate": n / dur if dur > 0 else math.nan,
        "v_impact_mean": float(v.mean()) if n else 0.0,
        "v_impact_max": float(v.max()) if n else 0.0,
        "v_impact_rms": float(np.sqrt(np.mean(v ** 2))) if n else 0.0,
        "impact_energy": float(0.5 * m_eq * np.sum(v ** 2)),
    }
    out["rattle_power"] = out["impact_energy"] / dur if dur > 0 else math.nan
    peaks = np.asarray(ev.get("peak_force", np.full(t_in.size, np.nan)), dtype=float)[inside]
    peaks = peaks[np.isfinite(peaks)]
    out["contact_force_peak"] = float(peaks.max()) if peaks.size else 0.0
    if F.size:
        out["force_peak"] = float(np.max(np.abs(F)))
        out["force_rms"] = float(np.sqrt(np.mean(F ** 2)))
        out["force_std"] = float(np.std(F))
        impulse = float(np.trapezoid(np.abs(F), t[m])) if F.size > 1 else 0.0
        out["impulse_per_impact"] = impulse / n if n else 0.0
    if contact is not None and m.any():
        out["separation_fraction"] = float(np.mean(contact[m] == 0))
    return out


def _masses(result):
    """m_eq of every pair: from the layout of a run, else from the file's records."""
    lay = getattr(result, "layout", None)
    if lay is not None:
        return pair_masses(lay)
    out = {}
    for name, ev in result.events.items():
        if "m_eq" not in ev:
            raise ValueError(f"the records of {name!r} carry no m_eq (a file of an older "
                             "rattle): use rattle.post.report.file_metrics")
        out[name] = float(ev["m_eq"])
    return out


def _peaks(result):
    """{signal: (max, min)} over the solver's steps, of a run or a loaded file."""
    return getattr(result, "peaks", None) or {}


def pair_metrics(result, t0=None, t1=None):
    """Whole-run metrics per pair: {pair: {metric: value}} (see the module doc)."""
    t = result.time
    t0 = t[0] if t0 is None else t0
    t1 = t[-1] if t1 is None else t1
    masses = _masses(result)
    out = {}
    for name, ev in result.events.items():
        force = result.signals.get(f"{name}.force")
        contact = result.signals.get(f"{name}.contact")
        stats = _window_stats(t, force, contact, ev, t0, t1, masses[name],
                              impact_threshold(ev))
        whole = t0 <= t[0] and t1 >= t[-1]
        if whole:
            mx, mn = _peaks(result).get(f"{name}.force", (None, None))
            if mx is not None:
                stats["force_peak"] = max(abs(mx), abs(mn))
            dur = t1 - t0
            tc = ev["time_contact_drive"] + ev["time_contact_coast"]
            stats["separation_fraction"] = 1.0 - tc / dur if dur > 0 else math.nan
        out[name] = stats
    return out


def windowed_metrics(result, window=None, per_revolution_of=None, speed_of=None):
    """Metrics per window: fixed windows of ``window`` seconds, or one window per revolution
    of the body named ``per_revolution_of`` (from its recorded angle or the DOF state).

    Returns {pair: {metric: array}} plus the key ``"_window"`` with t_start, t_end,
    t_mid and, when per revolution or ``speed_of`` names a body, that body's mean speed
    (rad/s) in each window, (theta(t_end) - theta(t_start)) / (t_end - t_start).
    """
    speed_of = speed_of or per_revolution_of
    t = result.time
    if per_revolution_of is not None:
        theta = _angle(result, per_revolution_of)
        rev = np.floor((theta - theta[0]) / (2 * math.pi))
        edges_idx = np.nonzero(np.diff(rev) > 0)[0] + 1
        edges = np.concatenate([[t[0]], t[edges_idx]])
    else:
        window = window or (t[-1] - t[0]) / 20
        edges = np.arange(t[0], t[-1] + 1e-12, window)
    if edges.size < 2:
        edges = np.array([t[0], t[-1]])
    masses = _masses(result)
    out = {"_window": {"t_start": edges[:-1], "t_end": edges[1:],
                       "t_mid": 0.5 * (edges[:-1] + edges[1:])}}
    if speed_of is not None:
        theta = _angle(result, speed_of)
        th_e = np.interp(edges, t, theta)
        out["_window"]["speed"] = np.diff(th_e) / np.diff(edges)
    for name, ev in result.events.items():
        force = result.signals.get(f"{name}.force")
        contact = result.signals.get(f"{name}.contact")
        rows = [_window_stats(t, force, contact, ev, a, b, masses[name], impact_threshold(ev))
                for a, b in zip(edges[:-1], edges[1:])]
        out[name] = {k: np.array([r.get(k, math.nan) for r in rows]) for k in rows[0]}
    return out


def _angle(result, body):
    for key in (f"{body}.theta",):
        if key in result.signals:
            return result.signals[key]
    lay = getattr(result, "layout", None)
    if lay is None:
        for key in (f"{body}.theta", f"{body}.phi"):
            if key in result.states:
                return result.states[key]
        raise ValueError(f"no angle of body {body!r} in the file (record {body}.theta)")
    bi = lay.body_index[body]
    d = lay.body_dof[bi]
    return lay.body_ratio[bi] * result.states[lay.state_names[d]]


def flat_metrics(result):
    """One flat dict {"PAIR.metric": value} of the whole-run metrics (for study tables)."""
    out = {}
    for pair, stats in pair_metrics(result).items():
        for k, v in stats.items():
            out[f"{pair}.{k}"] = float(v)
    return out


def onset_ratio(result, pair, drag_torque=None):
    """Rattle onset criterion of docs/sources.md section 4.1 as a signal, for one pair.

    In drive-flank contact the idle gear b follows the driver a, and it leaves the flank
    when the driver's deceleration referred to it exceeds the drag deceleration:
    ratio(t) = max(0, -(R_a / R_b) alpha_a) / (T_D / J_b). Rattle is expected where
    ratio > 1. ``alpha_a`` is differentiated from the recorded driver speed; ``T_D`` is the
    magnitude of ``drag_torque`` (an array, N m) or, if None, the sum of the recorded
    torques of every block whose name ends with the idle gear's name (e.g. bear_G2).
    Returns (t, ratio).
    """
    lay = result.layout
    kb = next(k for k in lay.kernels if k.name == pair)
    a, b = (lay.bodies[i] for i in kb.ports)
    Ra, Rb = kb.spec.values["base_radius_a"], kb.spec.values["base_radius_b"]
    t = result.time
    alpha_a = np.gradient(result.signals[f"{a}.omega"], t)
    bi = lay.body_index[b]
    Jb = lay.dofs[lay.body_dof[bi]].inertia / lay.body_ratio[bi] ** 2
    if drag_torque is None:
        drag_torque = np.zeros_like(t)
        for name, sig in result.signals.items():
            blk, _, out = name.partition(".")
            if out == "torque" and blk.endswith(b) and blk != b:
                drag_torque = drag_torque + np.abs(sig)
    T_D = np.abs(drag_torque)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.maximum(0.0, -(Ra / Rb) * alpha_a) * Jb / T_D
    return t, ratio


#: what ``rattle run`` stores of the windowed metrics (the issue's per-window quantities)
STORED = ("entries", "impacts", "impact_rate", "force_rms", "force_peak",
          "contact_force_peak", "rattle_power", "impact_energy")
ENGINE_TYPES = ("engine", "crank_engine", "speed_source")


ENGINE_NAMES = ("flywheel", "engine", "crank")


def engine_body(layout):
    """The body an engine (or speed source) block drives; else the first body named like an
    engine's (flywheel, engine, crank); else the first body of a rotational DOF; or None."""
    for kb in layout.kernels:
        if kb.spec.cls.name in ENGINE_TYPES and kb.ports:
            return layout.bodies[kb.ports[0]]
    rotational = [b for i, b in enumerate(layout.bodies) if layout.body_dof[i] >= 0
                  and layout.dofs[layout.body_dof[i]].kind == "rotational"]
    for word in ENGINE_NAMES:
        for b in rotational:
            if word in b.lower():
                return b
    return rotational[0] if rotational else None


class _FileView:
    """The parts of a result file the windowed metrics read, with the run's layout."""

    def __init__(self, f, layout, body):
        self.layout = layout
        self.time = f["time"][()]
        self.signals = {}
        self.states = {}
        self.events = {}
        for name, g in f["events"].items():
            self.events[name] = {k: g[k][()] for k in g}
            self.events[name].update({k: g.attrs[k] for k in g.attrs})
            for out in ("force", "contact", "torque"):
                if f"signals/{name}/{out}" in f:
                    self.signals[f"{name}.{out}"] = f[f"signals/{name}/{out}"][()]
            if f"{name}.force" not in self.signals and f"{name}.torque" in self.signals:
                self.signals[f"{name}.force"] = self.signals[f"{name}.torque"]
        if body is not None:
            bi = layout.body_index[body]
            state = layout.state_names[layout.body_dof[bi]]
            group, _, leaf = state.rpartition(".")
            self.signals[f"{body}.theta"] = (layout.body_ratio[bi]
                                             * f[f"states/{group}/{leaf}"][()])


def store_windowed(path, layout, window=None, windows=20):
    """Write the windowed metrics of a finished result file into it, group ``/metrics``:
    ``/metrics/window/{t_start, t_end, t_mid, engine_speed}`` and
    ``/metrics/PAIR/METRIC`` (:data:`STORED`), each with ``units`` and ``long_name``.
    Windows of ``window`` s (default: the run in ``windows`` equal parts); the engine speed
    is the mean speed of the body an engine block drives. Returns the metrics."""
    import h5py

    from ..core.results import udunits

    with h5py.File(path, "r+") as f:
        if "events" not in f or not len(f["events"]):
            return None
        body = engine_body(layout)
        view = _FileView(f, layout, body)
        t = view.time
        if t.size < 2:
            return None
        w = windowed_metrics(view, window=window or (t[-1] - t[0]) / windows,
                             speed_of=body)
        if "metrics" in f:
            del f["metrics"]
        g = f.create_group("metrics")
        g.attrs["long_name"] = "rattle metrics per time window (rattle.post.metrics)"
        wg = g.create_group("window")
        for key, unit, text in (("t_start", "s", "start of the window"),
                                ("t_end", "s", "end of the window"),
                                ("t_mid", "s", "middle of the window"),
                                ("speed", "rad/s", f"mean speed of {body} (the engine)")):
            if key in w["_window"]:
                ds = wg.create_dataset("engine_speed" if key == "speed" else key,
                                       data=w["_window"][key])
                ds.attrs["units"] = udunits(unit)
                ds.attrs["long_name"] = text
                if key == "speed":
                    ds.attrs["body"] = body
        angular = {layout.kernels[i].name for i in layout.clearances
                   if layout.kernels[i].spec.cls.clearance_unit == "rad"}
        for pair in view.events:
            units = ANGULAR_METRIC_UNITS if pair in angular else METRIC_UNITS
            pg = g.create_group(pair)
            for key in STORED:
                if key in w[pair]:
                    ds = pg.create_dataset(key, data=w[pair][key])
                    ds.attrs["units"] = udunits(units[key])
                    ds.attrs["long_name"] = f"{key.replace('_', ' ')} of {pair} per window"
        return w
