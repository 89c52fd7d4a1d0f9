"""Rattle metrics of backlash pairs, from the located impacts and the recorded mesh force.

Impact sequences are chaotic: compare these statistics over windows or ensembles, never
impact by impact (docs/physics.md section 11).

Per pair (clearance element) over the whole run or per window:

- ``impacts``, ``impacts_drive``, ``impacts_coast``: located entries into contact;
- ``impact_rate`` (1/s);
- ``v_impact_mean``, ``v_impact_max``, ``v_impact_rms`` (m/s): |Xdot| at the impacts;
- ``impact_energy`` (J): sum of 1/2 m_eq v^2 over the impacts, with the pair's equivalent
  mass m_eq = 1 / (R_a^2 / J_a + R_b^2 / J_b) (the kinetic energy of the relative motion
  that each impact has to absorb); ``rattle_power`` (W) = impact_energy / duration;
- ``force_peak`` (N, from the solver's steps when whole-run, else from the samples),
  ``force_rms``, ``force_std`` (N, from the samples);
- ``impulse_per_impact`` (N s): integral of |F| dt over the window divided by the impacts;
- ``separation_fraction``: fraction of the time spent in the gap (from the located contact
  times when whole-run, else from the sampled contact state).
"""
import math

import numpy as np

from ..core.system import pair_masses  # noqa: F401 (part of the metrics' API)


def _window_stats(t, force, contact, ev_t, ev_v, t0, t1, m_eq):
    sel = (ev_t >= t0) & (ev_t < t1)
    v = np.abs(ev_v[sel])
    n = int(sel.sum())
    dur = t1 - t0
    m = (t >= t0) & (t <= t1)
    F = force[m] if force is not None else np.zeros(0)
    out = {
        "impacts": n,
        "impact_rate": n / dur if dur > 0 else math.nan,
        "v_impact_mean": float(v.mean()) if n else 0.0,
        "v_impact_max": float(v.max()) if n else 0.0,
        "v_impact_rms": float(np.sqrt(np.mean(v ** 2))) if n else 0.0,
        "impact_energy": float(0.5 * m_eq * np.sum(v ** 2)),
    }
    out["rattle_power"] = out["impact_energy"] / dur if dur > 0 else math.nan
    if F.size:
        out["force_peak"] = float(np.max(np.abs(F)))
        out["force_rms"] = float(np.sqrt(np.mean(F ** 2)))
        out["force_std"] = float(np.std(F))
        impulse = float(np.trapezoid(np.abs(F), t[m])) if F.size > 1 else 0.0
        out["impulse_per_impact"] = impulse / n if n else 0.0
    if contact is not None and m.any():
        out["separation_fraction"] = float(np.mean(contact[m] == 0))
    return out


def pair_metrics(result, t0=None, t1=None):
    """Whole-run metrics per pair: {pair: {metric: value}} (see the module doc)."""
    lay = result.layout
    t = result.time
    t0 = t[0] if t0 is None else t0
    t1 = t[-1] if t1 is None else t1
    masses = pair_masses(lay)
    out = {}
    for name, ev in result.events.items():
        force = result.signals.get(f"{name}.force")
        contact = result.signals.get(f"{name}.contact")
        stats = _window_stats(t, force, contact, ev["time"], ev["velocity"], t0, t1,
                              masses[name])
        flank = ev["flank"][(ev["time"] >= t0) & (ev["time"] < t1)]
        stats["impacts_drive"] = int(np.sum(flank > 0))
        stats["impacts_coast"] = int(np.sum(flank < 0))
        whole = t0 <= t[0] and t1 >= t[-1]
        if whole:
            mx, mn = result.peaks.get(f"{name}.force", (None, None))
            if mx is not None:
                stats["force_peak"] = max(abs(mx), abs(mn))
            dur = t1 - t0
            tc = ev["time_contact_drive"] + ev["time_contact_coast"]
            stats["separation_fraction"] = 1.0 - tc / dur if dur > 0 else math.nan
        out[name] = stats
    return out


def windowed_metrics(result, window=None, per_revolution_of=None):
    """Metrics per window: fixed windows of ``window`` seconds, or one window per revolution
    of the body named ``per_revolution_of`` (from its recorded angle or the DOF state).

    Returns {pair: {metric: array}} plus the key ``"_window"`` with t_start, t_end,
    t_mid and, when per revolution, the body's mean speed (rad/s) in each window.
    """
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
    lay = result.layout
    masses = pair_masses(lay)
    out = {"_window": {"t_start": edges[:-1], "t_end": edges[1:],
                       "t_mid": 0.5 * (edges[:-1] + edges[1:])}}
    if per_revolution_of is not None:
        theta = _angle(result, per_revolution_of)
        th_e = np.interp(edges, t, theta)
        out["_window"]["speed"] = np.diff(th_e) / np.diff(edges)
    for name, ev in result.events.items():
        force = result.signals.get(f"{name}.force")
        contact = result.signals.get(f"{name}.contact")
        rows = [_window_stats(t, force, contact, ev["time"], ev["velocity"], a, b,
                              masses[name]) for a, b in zip(edges[:-1], edges[1:])]
        out[name] = {k: np.array([r.get(k, math.nan) for r in rows]) for k in rows[0]}
    return out


def _angle(result, body):
    for key in (f"{body}.theta",):
        if key in result.signals:
            return result.signals[key]
    lay = result.layout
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
