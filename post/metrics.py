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


def impact_threshold(ev, e_min=None):
    """The impact-energy threshold (J) for a pair's records: ``e_min`` if given, else the one
    the run counted with (``solver.impact_energy``); 0 for the files of rattle before
    contact records (format 2), whose events were impacts already."""
    if e_min is not None:
        return float(e_min)
    if "impact_energy_threshold" in ev:
        return float(ev["impact_energy_threshold"])
    return DEFAULT_IMPACT_ENERGY if "exit_time" in ev else 0.0


def _window_stats(t, force, contact, ev, t0, t1, m_eq, e_min):
    signal = _SignalStats(t0, t1)
    signal.add(t, force, contact)
    return _window_row(ev, t0, t1, m_eq, e_min, signal)


def _window_row(ev, t0, t1, m_eq, e_min, signal):
    """Every metric of the window [t0, t1): its contacts' and its samples' (``signal``, a
    :class:`_SignalStats` given all of them)."""
    out = _event_stats(ev, t0, t1, m_eq, e_min)
    out.update(signal.result(out["impacts"]))
    return out


def _event_stats(ev, t0, t1, m_eq, e_min):
    """The metrics of the contacts whose entry lies in [t0, t1)."""
    v_all = np.asarray(ev["velocity"], dtype=float)
    t_in = np.asarray(ev["time"], dtype=float)
    flank = np.asarray(ev["flank"])
    inside = (t_in >= t0) & (t_in < t1)
    entry = inside & _impacts.is_entry(v_all)
    impact = inside & _impacts.is_impact(v_all, m_eq, e_min)
    v = np.abs(v_all[impact])
    n = int(impact.sum())
    dur = t1 - t0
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
    if "peak_force" not in ev:
        out["contact_force_peak"] = math.nan  # a file without contact records
    else:
        out["contact_force_peak"] = float(peaks.max()) if peaks.size else 0.0
    return out


class _SignalStats:
    """The sampled-force metrics of the window [t0, t1], from its samples given in blocks
    (consecutive, in time order), so that a long window is never held whole: peak |F|,
    RMS, standard deviation (blocks combined by Chan et al.'s pairwise update, as accurate
    as two passes), the integral of |F| dt (trapezoids, across block boundaries too) and
    the fraction of samples in the gap (contact state 0)."""

    def __init__(self, t0, t1):
        self.t0, self.t1 = t0, t1
        self.n = 0
        self.peak = 0.0
        self.sum_sq = 0.0
        self.mean = 0.0
        self.m2 = 0.0  # sum of squared deviations from the mean
        self.impulse = 0.0
        self.last = None  # (t, |F|) of the last sample in the window so far
        self.n_contact = 0
        self.n_gap = 0

    def add(self, t, force, contact):
        m = (t >= self.t0) & (t <= self.t1)
        if force is not None:
            F = force[m]
            if F.size:
                tm = t[m]
                a = np.abs(F)
                self.peak = float(np.maximum(self.peak, a.max()))  # NaN stays NaN
                self.sum_sq += float(np.sum(F ** 2))
                mean_b = float(F.mean())
                m2_b = float(np.sum((F - mean_b) ** 2))
                n = self.n + F.size
                delta = mean_b - self.mean
                self.m2 += m2_b + delta * delta * self.n * F.size / n
                self.mean += delta * F.size / n
                self.n = n
                if self.last is not None:  # the trapezoid between the blocks
                    self.impulse += 0.5 * (self.last[1] + a[0]) * (tm[0] - self.last[0])
                if F.size > 1:
                    self.impulse += float(np.trapezoid(a, tm))
                self.last = (tm[-1], a[-1])
        if contact is not None:
            c = contact[m]
            self.n_contact += c.size
            self.n_gap += int(np.sum(c == 0))

    def result(self, impacts):
        out = {}
        if self.n:
            out["force_peak"] = self.peak
            out["force_rms"] = math.sqrt(self.sum_sq / self.n)
            out["force_std"] = math.sqrt(self.m2 / self.n)
            impulse = self.impulse if self.n > 1 else 0.0
            out["impulse_per_impact"] = impulse / impacts if impacts else 0.0
        if self.n_contact:
            out["separation_fraction"] = self.n_gap / self.n_contact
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


def pair_metrics(result, t0=None, t1=None, e_min=None, masses=None, peaks=None):
    """Whole-run (or [t0, t1]) metrics per pair: {pair: {metric: value}} (see the module
    doc). ``e_min`` (J) overrides the run's impact threshold; ``masses`` ({pair: m_eq}) and
    ``peaks`` ({signal: (max, min)}) those the result carries."""
    t = result.time
    t0 = t[0] if t0 is None else t0
    t1 = t[-1] if t1 is None else t1
    masses = _masses(result) if masses is None else masses
    peaks = _peaks(result) if peaks is None else peaks
    out = {}
    for name, ev in result.events.items():
        force = result.signals.get(f"{name}.force")
        contact = result.signals.get(f"{name}.contact")
        stats = _window_stats(t, force, contact, ev, t0, t1, masses[name],
                              impact_threshold(ev, e_min))
        if t0 <= t[0] and t1 >= t[-1]:  # the whole run: the solver's peaks and contact times
            mx, mn = peaks.get(f"{name}.force", (None, None))
            if mx is not None:
                stats["force_peak"] = max(abs(mx), abs(mn))
            if "time_contact_drive" in ev:
                dur = t1 - t0
                tc = ev["time_contact_drive"] + ev["time_contact_coast"]
                stats["separation_fraction"] = 1.0 - tc / dur if dur > 0 else math.nan
        out[name] = stats
    return out


DEFAULT_WINDOWS = 20  # windows of a run, when no window length is given


def window_edges(t, window=None, theta=None):
    """Window edges (s) over the sample times ``t``: one window per revolution of ``theta``
    (rad) if given, else fixed windows of ``window`` seconds (default: the run in
    DEFAULT_WINDOWS parts); at least one window."""
    if theta is not None:
        rev = np.floor((theta - theta[0]) / (2 * math.pi))
        edges = np.concatenate([[t[0]], t[np.nonzero(np.diff(rev) > 0)[0] + 1]])
    else:
        window = window or (t[-1] - t[0]) / DEFAULT_WINDOWS
        edges = np.arange(t[0], t[-1] + 1e-12, window)
    if edges.size < 2:
        edges = np.array([t[0], t[-1]])
    return edges


def windowed_metrics(result, window=None, per_revolution_of=None, speed_of=None, e_min=None,
                     masses=None, angle=None):
    """Metrics per window: fixed windows of ``window`` seconds, or one window per revolution
    of the body named ``per_revolution_of`` (from its recorded angle or the DOF state).

    Returns {pair: {metric: array}} plus the key ``"_window"`` with t_start, t_end,
    t_mid and, when per revolution or ``speed_of`` names a body, that body's mean speed
    (rad/s) in each window, (theta(t_end) - theta(t_start)) / (t_end - t_start).
    ``e_min`` and ``masses`` as in :func:`pair_metrics`; ``angle(body)`` returns the angle
    of a body (rad) at the samples where the result cannot (a file of an older rattle).
    """
    speed_of = speed_of or per_revolution_of
    angle = angle or (lambda body: _angle(result, body))
    t = result.time
    theta = angle(speed_of) if speed_of is not None else None
    edges = window_edges(t, window, theta if per_revolution_of is not None else None)
    masses = _masses(result) if masses is None else masses
    out = {"_window": {"t_start": edges[:-1], "t_end": edges[1:],
                       "t_mid": 0.5 * (edges[:-1] + edges[1:])}}
    if theta is not None:
        out["_window"]["speed"] = np.diff(np.interp(edges, t, theta)) / np.diff(edges)
    for name, ev in result.events.items():
        force = result.signals.get(f"{name}.force")
        contact = result.signals.get(f"{name}.contact")
        rows = [_window_stats(t, force, contact, ev, a, b, masses[name],
                              impact_threshold(ev, e_min))
                for a, b in zip(edges[:-1], edges[1:])]
        out[name] = {k: np.array([r.get(k, math.nan) for r in rows]) for k in rows[0]}
    return out


def _angle(result, body):
    for key in (f"{body}.theta",):
        if key in result.signals:
            return result.signals[key]
    lay = getattr(result, "layout", None)
    if lay is None:
        if f"{body}.theta" in result.states:
            return result.states[f"{body}.theta"]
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
ENGINE_TYPES = ("engine", "crank_engine", "speed_source", "electric_machine")
ENGINE_NAMES = ("flywheel", "engine", "crank")


def engine_body(layout):
    """The body an engine (or speed source, or electric machine) block drives; else the first
    body named like an engine's (flywheel, engine, crank); else the first body of a
    rotational DOF; or None."""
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


#: below this many values (8 B each), store_windowed reads the signals it needs at once;
#: above, a block of READ_BLOCK samples at a time, so that its memory does not grow with
#: the run (compressed chunks are then decompressed more than once)
WHOLE_READ = 1_000_000
READ_BLOCK = 1 << 16


class _Window:
    """A block of samples (time and the signals ``_SignalStats`` reads), from the file or
    from arrays read whole."""

    def __init__(self, sources, t, i0, i1):
        self.time = t[i0:i1]
        self.signals = {key: ds[i0:i1] for key, ds in sources.items()}


def _window_sources(f, pairs):
    """{PAIR.force / PAIR.contact: dataset} (a backlash block's torque is its force); read
    whole when small (:data:`WHOLE_READ`)."""
    sources = {}
    for name in pairs:
        for out, key in (("force", "force"), ("torque", "force"), ("contact", "contact")):
            path = f"signals/{name}/{out}"
            if path in f and f"{name}.{key}" not in sources:
                sources[f"{name}.{key}"] = f[path]
    if sum(ds.shape[0] for ds in sources.values()) <= WHOLE_READ:
        sources = {key: ds[()] for key, ds in sources.items()}
    return sources


def _cuts(t, edges, block=None):
    """``np.searchsorted(t, edges)`` for a dataset of increasing sample times ``t``, read
    ``block`` (default :data:`READ_BLOCK`) samples at a time: the count of the samples
    before each edge is the sum of the counts in every block."""
    block = block or READ_BLOCK
    cuts = np.zeros(len(edges), dtype=np.int64)
    for i0 in range(0, t.shape[0], block):
        cuts += np.searchsorted(t[i0:i0 + block], edges)
    return cuts


def store_windowed(path, layout, windows=DEFAULT_WINDOWS):
    """Write the windowed metrics of a finished result file (a ``.part`` before its rename)
    into it, group ``/metrics``: ``/metrics/window/{t_start, t_end, t_mid, engine_speed}``
    and ``/metrics/PAIR/METRIC`` (:data:`STORED`), each with ``units`` and ``long_name``,
    for ``windows`` equal windows; the engine speed is the mean speed of
    :func:`engine_body`. A long run's time and signals are read a block at a time, so the
    memory needed does not grow with the run. Returns {pair: {metric: array}} and
    ``"_window"``, or None (no pair)."""
    import h5py

    from ..core.reading import read_events

    # a small chunk cache: the samples are read once, in order (the default cache grew the
    # memory by tens of MB on a long run)
    with h5py.File(path, "r+", rdcc_nbytes=1 << 18) as f:
        if "events" not in f or not len(f["events"]) or f["time"].shape[0] < 2:
            return None
        t = f["time"]  # read a window at a time, as the signals (a long run's is large)
        ends = np.array([t[0], t[t.size - 1]])
        edges = window_edges(ends, (ends[1] - ends[0]) / windows)
        pairs = {name: read_events(g) for name, g in f["events"].items()}
        cuts = _cuts(t, edges)
        rows = {name: [] for name in pairs}
        sources = _window_sources(f, pairs)
        for k, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
            i0, i1 = max(cuts[k] - 1, 0), min(cuts[k + 1] + 1, t.size)
            signal = {name: _SignalStats(a, b) for name in pairs}
            for j0 in range(i0, i1, READ_BLOCK):  # a window's samples in blocks
                view = _Window(sources, t, j0, min(j0 + READ_BLOCK, i1))
                for name in pairs:
                    signal[name].add(view.time, view.signals.get(f"{name}.force"),
                                     view.signals.get(f"{name}.contact"))
            for name, ev in pairs.items():
                rows[name].append(_window_row(ev, a, b, float(ev["m_eq"]),
                                              impact_threshold(ev), signal[name]))
        out = {"_window": {"t_start": edges[:-1], "t_end": edges[1:],
                           "t_mid": 0.5 * (edges[:-1] + edges[1:])}}
        body = engine_body(layout)
        if body is not None:
            bi = layout.body_index[body]
            group, _, leaf = layout.state_names[layout.body_dof[bi]].rpartition(".")
            theta = f[f"states/{group}/{leaf}"]
            # the angle at each edge, from the two samples around it
            lo = np.clip(cuts - 1, 0, t.size - 2)
            th = np.array([np.interp(e, t[i:i + 2], layout.body_ratio[bi] * theta[i:i + 2])
                           for e, i in zip(edges, lo)])
            out["_window"]["speed"] = np.diff(th) / np.diff(edges)
        for name, stats in rows.items():
            out[name] = {k: np.array([r.get(k, math.nan) for r in stats]) for k in stats[0]}
        _write_windows(f, out, layout, body)
        return out


def _write_windows(f, w, layout, body):
    """``/metrics``: the coordinate ``window`` (the windows' numbers), each window's
    ``t_start``, ``t_mid``, ``t_end`` and ``engine_speed`` beside it, and a group per pair
    of its metrics, all on the dimension ``window``."""
    from ..core.ncdim import attach, index, udunits

    if "metrics" in f:
        del f["metrics"]
    g = f.create_group("metrics")
    g.attrs["long_name"] = "rattle metrics per time window (rattle.post.metrics)"
    n = len(w["_window"]["t_start"])
    window = index(g, "window", n, "number of the time window (0: the first)")
    columns = []
    for key, unit, text in (("t_start", "s", "start of the window"),
                            ("t_end", "s", "end of the window"),
                            ("t_mid", "s", "middle of the window"),
                            ("speed", "rad/s", f"mean speed of {body} (the engine)")):
        if key in w["_window"]:
            ds = g.create_dataset("engine_speed" if key == "speed" else key,
                                  data=w["_window"][key])
            ds.attrs["units"] = udunits(unit)
            ds.attrs["long_name"] = text
            if key == "speed":
                ds.attrs["body"] = body
            columns.append(ds)
    angular = {layout.kernels[i].name for i in layout.clearances
               if layout.kernels[i].spec.cls.clearance_unit == "rad"}
    for pair, stats in w.items():
        if pair == "_window":
            continue
        units = ANGULAR_METRIC_UNITS if pair in angular else METRIC_UNITS
        pg = g.create_group(pair)
        for key in STORED:
            if key in stats:
                ds = pg.create_dataset(key, data=stats[key])
                ds.attrs["units"] = udunits(units[key])
                ds.attrs["long_name"] = f"{key.replace('_', ' ')} of {pair} per window"
                columns.append(ds)
    attach(window, columns)