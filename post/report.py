"""``rattle report RESULT.h5``: figures (PNG) and a summary page, from a result file alone.

Nothing is re-run: every number comes from the HDF5 file (see the README's layout). The
report writes into OUTDIR (default ``RESULT_report/``):

- ``engine_speed.png``      engine speed (rpm) vs time (seed Fig. 9);
- ``vehicle_speed.png``     vehicle speed (km/h) vs time, if a translational body exists
  (seed Fig. 10);
- ``rattle_force.png``      mesh force (N) of every backlash pair vs time, one subplot per
  pair (seed Fig. 11);
- ``metrics_vs_speed.png``  impact rate, peak force, RMS force and rattle power per window
  against the mean engine speed in the window, per pair;
- ``impact_velocity.png``   histograms of |Xdot| at the impacts, per pair, drive and coast
  flank apart;
- ``order_map.png``         orders 0.5 to 8 of the engine's angular acceleration
  (d omega / dt of the file's engine speed, central differences), resampled on its
  crank angle (:func:`rattle.post.orders.order_map`, windows of 2 revolutions), against the
  mean engine speed of each window; its numbers go into the result file's ``/orders`` group
  (append mode, that group alone replaced; a file that cannot be written gets a note). It
  needs the engine body's angle in the file (a recorded ``BODY.theta`` or its DOF's state)
  and an angle that increases; otherwise a note replaces it;
- ``summary.md``            run information, a table of whole-run metrics per pair, links to
  the figures (also printed).

Metrics from a file (:func:`file_metrics`) are those of :mod:`rattle.post.metrics`
(``pair_metrics``, ``windowed_metrics``) with the masses below; the impact threshold is the
run's (``solver.impact_energy``) unless ``rattle report --impact-energy`` gives another; a
file of rattle before contact records (format 2) holds impacts only. The equivalent mass of a pair,
m_eq = 1 / (R_a^2 / J_a + R_b^2 / J_b), needs the inertia of the degree of freedom at each
port, reflected to the port's body (bodies joined by rigid couplings or ideal gears move as
one DOF with M = sum ratio^2 J). It is found, in this order:

1. an attribute ``m_eq`` of ``/events/PAIR`` (if a writer stores one);
2. ``"file"``: the topology (which bodies merge, with which ratios) from the model text in
   ``/model/yaml`` with the overrides of ``/model`` re-applied (parsed and graphed, never
   compiled or run), the values (J or m of each body, the base radii) from
   ``/model/parameters``;
3. ``"single body"``: if the model text cannot be loaded again (a plugin that is not found,
   say), the ``connect`` of the pair from the raw YAML and each port body's own J, ignoring
   rigid merges (the summary says so);
4. NaN (impact energy and rattle power are then NaN, and with a threshold above 0 no entry
   can be called an impact).

A pair counts as *loaded* when its contact state (``/signals/PAIR/contact``) is nonzero for
more than 90 % of the samples (else from the located contact times); every pair is plotted,
and the summary says which are loaded.

matplotlib (the optional extra ``rattle[plot]``) is imported only when figures are drawn,
with the Agg canvas (no display needed).
"""
from dataclasses import dataclass, field
import math
from pathlib import Path
import re

import numpy as np

from ..core.impacts import is_impact
from .metrics import ENGINE_NAMES, impact_threshold, pair_metrics, windowed_metrics
from .orders import order_map
from ..core.errors import ModelError, RattleError

VEHICLE_NAMES = ("vehicle", "car", "body")
LOADED_FRACTION = 0.9
RPM = 30.0 / math.pi  # rad/s -> rpm
MIN_REVOLUTIONS = 8  # below this many engine revolutions, the default windows are fixed
DPI = 120
SEPARATION_TOLERANCE = 0.05  # gap fraction: located vs sampled, beyond this a note
MAP_ORDERS = np.arange(1, 17) / 2.0  # 0.5 .. 8: a four-stroke's half orders included
MAP_REVOLUTIONS = 2  # per window: order resolution 1/2
MAP_SAMPLES_PER_REV = 64  # on the angle; above twice the highest order
MAP_LINES = 4  # orders drawn as lines against speed: the strongest ones

FIGURES = {
    "engine_speed": "engine speed vs time",
    "vehicle_speed": "vehicle speed vs time",
    "rattle_force": "rattle force of each backlash pair vs time",
    "metrics_vs_speed": "rattle metrics per window vs engine speed",
    "metrics_vs_time": "rattle metrics per window vs time (a transient)",
    "impact_velocity": "impact-velocity histograms",
    "order_map": "order map of the engine's angular acceleration (vs time for a transient)",
}


# --------------------------------------------------------------------------------------
# topology and equivalent masses from the file
# --------------------------------------------------------------------------------------

@dataclass
class Topology:
    """What the report needs to know about the model's bodies and pairs."""

    bodies: list  # free body names, file order
    kinds: dict  # body -> "rotational" | "translational"
    dof_of: dict  # body -> (DOF name, ratio theta_body / q_dof); empty when unknown
    masses: dict  # pair -> m_eq (kg)
    mass_source: dict  # pair -> "attribute" | "file" | "single body" | "unknown"
    notes: list = field(default_factory=list)


def _h5_extras(path):
    """What a loaded result does not carry: the model's overrides, and the body whose speed
    ``rattle run`` stored as the engine speed of its windows (``/metrics/engine_speed``,
    ``/metrics/window/engine_speed`` before format 4; attribute ``body``; None without
    one)."""
    overrides, engine = [], None
    try:
        import h5py

        with h5py.File(path, "r") as f:
            if "model" in f:
                overrides = [o.decode() if isinstance(o, bytes) else str(o)
                             for o in f["model"].attrs.get("overrides", [])]
            for where in ("metrics/engine_speed", "metrics/window/engine_speed"):
                if where in f:
                    engine = f[where].attrs.get("body")
                    engine = engine.decode() if isinstance(engine, bytes) else engine
                    break
    except (OSError, KeyError):
        pass
    return overrides, engine


def _reload_graph(res, overrides):
    """The system graph of the model text stored in the file (no compile, no run)."""
    from ..core.graph import build_graph
    from ..core.model import load_model

    name = f"{res.path}:/model/yaml"
    last = None
    for base in (res.path, None):  # plugins relative to the result file, then to the cwd
        try:
            model = load_model(path=base, text=res.model_yaml, overrides=overrides,
                               filename=name)
            return build_graph(model)
        except RattleError as exc:
            last = exc
    raise last


def _raw_blocks(res):
    """The ``blocks`` mapping of the stored model text, or {} if it does not parse."""
    import yaml

    try:
        data = yaml.safe_load(res.model_yaml) or {}
    except yaml.YAMLError:
        return {}
    blocks = data.get("blocks") if isinstance(data, dict) else None
    return blocks if isinstance(blocks, dict) else {}


def _body_inertia(res, spec):
    """Inertia (or mass) of a body from /model/parameters, else from the reloaded model."""
    cls = spec.cls
    if cls.fixed:
        return 0.0
    vals = res.parameters.get(spec.name, {})
    if cls.inertia_param in vals:
        return cls.inertia(vals)
    return cls.inertia(spec.values)


def _masses_from_graph(res, sg):
    """m_eq per pair with the DOF structure of ``sg`` and the values of the file."""
    model = sg.model
    bodies = model.bodies()
    inertia = {}
    for d in sg.free_dofs:
        inertia[d.name] = sum(d.ratios[n] ** 2 * _body_inertia(res, bodies[n])
                              for n in d.bodies)
    out = {}
    for pair in res.events:
        spec = model.blocks.get(pair)
        if spec is None:
            out[pair] = math.nan
            continue
        inv = 0.0
        for port, key in zip(spec.cls.ports, ("base_radius_a", "base_radius_b")):
            d = sg.body_dof[spec.connect[port.name]]
            if d.index < 0:
                continue
            J = inertia[d.name] / d.ratios[spec.connect[port.name]] ** 2
            R = float(res.parameters.get(pair, {}).get(key, spec.values.get(key, 1.0)))
            inv += R * R / J
        out[pair] = 1.0 / inv if inv > 0 else math.nan
    return out


def _masses_single_body(res, raw):
    """m_eq per pair from each port body's own J (rigid merges ignored)."""
    out = {}
    for pair in res.events:
        conn = (raw.get(pair) or {}).get("connect") or {}
        inv = 0.0
        for body, key in zip(conn.values(), ("base_radius_a", "base_radius_b")):
            vals = res.parameters.get(str(body), {})
            J = vals.get("J", vals.get("m"))
            if J is None or not float(J) > 0:
                continue
            R = float(res.parameters.get(pair, {}).get(key, 1.0))
            inv += R * R / float(J)
        out[pair] = 1.0 / inv if inv > 0 else math.nan
    return out


def _has_speed(res, body):
    return any(f"{body}.{q}" in src for q in ("omega", "v")
               for src in (res.signals, res.states))


def file_topology(res, overrides=None):
    """Bodies, DOF membership and pair masses of a loaded result (see the module doc)."""
    if overrides is None:
        overrides = _h5_extras(res.path)[0]
    notes = []
    try:
        sg = _reload_graph(res, overrides)
    except Exception as exc:  # noqa: BLE001 - any failure (a plugin, say) means: fall back
        sg = None
        notes.append(f"the model text in the file could not be loaded again ({exc}); "
                     f"m_eq from single bodies, rigid merges ignored")
    if sg is not None:
        model = sg.model
        bodies = [b for b in model.bodies() if sg.body_dof[b].index >= 0]
        kinds = {b: sg.body_dof[b].kind for b in bodies}
        dof_of = {b: (sg.body_dof[b].name, sg.body_dof[b].ratios[b]) for b in bodies}
        masses = _masses_from_graph(res, sg)
        source = {p: "file" for p in masses}
    else:
        raw = _raw_blocks(res)
        order = [str(n) for n in raw] + sorted(res.parameters)
        bodies = list(dict.fromkeys(
            b for b in order if _has_speed(res, b)
            and res.parameters.get(b, {}).get("type") != "ground"))
        kinds = {b: "rotational" if (f"{b}.omega" in res.signals or f"{b}.omega" in res.states)
                 else "translational" for b in bodies}
        dof_of = {}
        masses = _masses_single_body(res, raw)
        source = {p: "single body" for p in masses}
    for pair, ev in res.events.items():
        if "m_eq" in ev:
            masses[pair] = float(ev["m_eq"])
            source[pair] = "attribute"
        elif not math.isfinite(masses.get(pair, math.nan)):
            masses[pair] = math.nan
            source[pair] = "unknown"
    return Topology(bodies, kinds, dof_of, masses, source, notes)


def pair_masses_from_file(res):
    """m_eq (kg) of every backlash pair of a loaded result: {pair: m_eq}."""
    return file_topology(res).masses


# --------------------------------------------------------------------------------------
# body motion from the file
# --------------------------------------------------------------------------------------

def _lookup(res, body, rot_q, trans_q, topo):
    """A body's position or speed: recorded signal, own DOF state, or DOF state x ratio."""
    for q in (rot_q, trans_q):
        for src in (res.signals, res.states):
            if f"{body}.{q}" in src:
                return src[f"{body}.{q}"]
    dof, ratio = topo.dof_of.get(body, (None, None))
    if dof is not None:
        for q in (rot_q, trans_q):
            if f"{dof}.{q}" in res.states:
                return ratio * res.states[f"{dof}.{q}"]
    return None


def body_speed(res, body, topo):
    """Speed of a body (rad/s or m/s) from the file."""
    w = _lookup(res, body, "omega", "v", topo)
    if w is None:
        raise ModelError(f"no speed of body {body!r} in {res.path}", res.path, None, body)
    return w


def body_angle(res, body, topo):
    """Angle of a rotational body (rad): recorded, from its DOF, else the integrated speed."""
    th = _lookup(res, body, "theta", "x", topo)
    if th is not None:
        return th
    w = body_speed(res, body, topo)
    dt = np.diff(res.time)
    return np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * dt)])


def _check_body(topo, body, kind, what):
    if body in topo.bodies and topo.kinds.get(body) == kind:
        return body
    import difflib

    options = [b for b in topo.bodies if topo.kinds.get(b) == kind]
    close = difflib.get_close_matches(body, options, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else f" ({kind} bodies: {', '.join(options)})"
    raise ModelError(f"{what}: no {kind} body {body!r}{hint}", field=what)


def engine_body(topo, name=None, file=None):
    """The body whose speed is "engine speed": ``name``, else the first body named like
    flywheel / engine / crank, else the first rotational body (file order). ``file``: the
    result, named when it has no rotational body at all."""
    if name:
        return _check_body(topo, name, "rotational", "--engine")
    rot = [b for b in topo.bodies if topo.kinds.get(b) == "rotational"]
    if not rot:
        raise ModelError("the result has no rotational body: rattle report draws the rattle "
                         "metrics against an engine speed", file)
    pat = re.compile("|".join(ENGINE_NAMES), re.IGNORECASE)
    return next((b for b in rot if pat.search(b)), rot[0])


def vehicle_body(res, topo):
    """The translational body that is "the vehicle", or None: among the model's translational
    bodies and any ``NAME.v`` in the file's signals or states, one named like vehicle/car,
    else the first."""
    trans = [b for b in topo.bodies if topo.kinds.get(b) == "translational"]
    blocks = {n for n, v in res.parameters.items() if v.get("type") not in (None, "mass")}
    trans += sorted({k[:-2] for src in (res.signals, res.states) for k in src
                     if k.endswith(".v") and k[:-2] not in blocks | {"system"}})
    trans = list(dict.fromkeys(trans))
    pat = re.compile("|".join(VEHICLE_NAMES), re.IGNORECASE)
    return next((b for b in trans if pat.search(b)), trans[0] if trans else None)


def contact_fractions(res):
    """Fraction of the time each pair spends in contact, {pair: fraction}."""
    out = {}
    dur = res.time[-1] - res.time[0]
    for pair, ev in res.events.items():
        c = res.signals.get(f"{pair}.contact")
        if c is not None and c.size:
            out[pair] = float(np.mean(c != 0))
        elif dur > 0:
            out[pair] = float((ev.get("time_contact_drive", 0.0)
                               + ev.get("time_contact_coast", 0.0)) / dur)
        else:
            out[pair] = math.nan
    return out


def loaded_pairs(res):
    """Pairs in contact for more than 90 % of the time (they carry load, they do not rattle)."""
    return {p for p, f in contact_fractions(res).items() if f > LOADED_FRACTION}


# --------------------------------------------------------------------------------------
# metrics
# --------------------------------------------------------------------------------------

def _whole_run(res, topo, peaks, e_min=None):
    """Whole-run metrics per pair: :func:`rattle.post.metrics.pair_metrics` with the file's
    masses and peaks."""
    return pair_metrics(res, e_min=e_min, masses=topo.masses, peaks=peaks)


def _windowed(res, topo, window, per_revolution_of, e_min=None):
    """Metrics per window: :func:`rattle.post.metrics.windowed_metrics` on the file."""
    if per_revolution_of is not None:
        _check_body(topo, per_revolution_of, "rotational", "--per-revolution")
    return windowed_metrics(res, window, per_revolution_of, e_min=e_min, masses=topo.masses,
                            angle=lambda body: body_angle(res, body, topo))


def file_metrics(res, window=None, per_revolution_of=None, topo=None, e_min=None):
    """Rattle metrics of a loaded result file (:func:`rattle.core.results.load_results`).

    With neither ``window`` nor ``per_revolution_of``: whole-run metrics
    {pair: {metric: value}}, the quantities of ``analysis.pair_metrics`` (force_peak from the
    solver's steps, the ``max``/``min`` attributes of ``/signals/PAIR/force``; separation from
    the located contact times). With ``window`` (s) or ``per_revolution_of`` (a body): the
    windowed metrics of ``analysis.windowed_metrics``, {pair: {metric: array}} plus
    ``"_window"``. m_eq of each pair: see the module doc.
    """
    topo = topo or file_topology(res, _h5_extras(res.path)[0])
    if window is None and per_revolution_of is None:
        return _whole_run(res, topo, res.peaks, e_min)
    return _windowed(res, topo, window, per_revolution_of, e_min)


def window_speed(res, body, topo, t_start, t_end):
    """Mean speed (rad/s) of a rotational body in each window [t_start, t_end]."""
    theta = body_angle(res, body, topo)
    th0 = np.interp(t_start, res.time, theta)
    th1 = np.interp(t_end, res.time, theta)
    return (th1 - th0) / (t_end - t_start)


# --------------------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------------------

def require_matplotlib():
    """matplotlib's Figure and Agg canvas, or a clear error when it is not installed."""
    try:
        import matplotlib  # noqa: F401  (the package itself first: submodules may be cached)
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise RattleError("rattle report draws its figures with matplotlib, which is not "
                          "installed: pip install 'rattle[plot]'") from None
    return Figure, FigureCanvasAgg


def _new_figure(width=8.0, height=4.0):
    Figure, Canvas = require_matplotlib()
    fig = Figure(figsize=(width, height), layout="constrained")
    Canvas(fig)
    return fig


def _save(fig, outdir, name):
    import matplotlib

    path = Path(outdir) / f"{name}.png"
    with matplotlib.rc_context({"agg.path.chunksize": 20000}):
        fig.savefig(path, dpi=DPI)
    return path


def plot_engine_speed(res, body, topo, outdir, model_name):
    """Engine speed (rpm) vs time (seed Fig. 9)."""
    fig = _new_figure()
    ax = fig.add_subplot()
    ax.plot(res.time, body_speed(res, body, topo) * RPM, lw=0.8)
    ax.set(xlabel="time t (s)", ylabel="engine speed (rpm)",
           title=f"{model_name}: engine speed ({body})")
    ax.grid(alpha=0.3)
    return _save(fig, outdir, "engine_speed")


def plot_vehicle_speed(res, body, topo, outdir, model_name):
    """Vehicle speed (km/h) vs time (seed Fig. 10)."""
    fig = _new_figure()
    ax = fig.add_subplot()
    ax.plot(res.time, body_speed(res, body, topo) * 3.6, lw=0.8, color="C2")
    ax.set(xlabel="time t (s)", ylabel="vehicle speed (km/h)",
           title=f"{model_name}: vehicle speed ({body})")
    ax.grid(alpha=0.3)
    return _save(fig, outdir, "vehicle_speed")


def _pair_label(pair, fraction, loaded):
    state = "loaded" if pair in loaded else "unloaded"
    return f"{pair} ({state}, in contact {100 * fraction:.0f} % of the time)"


def plot_rattle_force(res, fractions, loaded, outdir, model_name):
    """Mesh force (N) of every pair vs time, one subplot per pair (seed Fig. 11)."""
    pairs = list(res.events)
    fig = _new_figure(8.0, 1.2 + 1.9 * len(pairs))
    axes = fig.subplots(len(pairs), 1, sharex=True, squeeze=False)[:, 0]
    for ax, pair in zip(axes, pairs):
        F = res.signals.get(f"{pair}.force")
        if F is None:
            ax.text(0.5, 0.5, "force not recorded", ha="center", va="center",
                    transform=ax.transAxes)
        else:
            ax.plot(res.time, F, lw=0.6, color="C3" if pair in loaded else "C0")
        ax.set_ylabel("force F (N)")
        ax.set_title(_pair_label(pair, fractions[pair], loaded), fontsize=9, loc="left")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time t (s)")
    fig.suptitle(f"{model_name}: rattle force of the backlash pairs")
    return _save(fig, outdir, "rattle_force")


METRIC_PANELS = (
    ("impact_rate", "impact rate (1/s)"),
    ("force_peak", "peak |force| (N)"),
    ("force_rms", "RMS force (N)"),
    ("rattle_power", "rattle power (W)"),
)


def _scale_wide_range(ax, arrays, label, decades=2.0):
    """Label the axis; a symmetric-log scale (zero stays visible) when the positive values
    span more than ``decades`` decades, e.g. a loaded pair beside the rattling ones."""
    vals = np.concatenate([np.ravel(a) for a in arrays if a is not None] or [np.zeros(0)])
    pos = vals[np.isfinite(vals) & (vals > 0)]
    if pos.size and pos.max() > 10 ** decades * pos.min():
        ax.set_yscale("symlog", linthresh=10 ** math.floor(math.log10(pos.min())))
        ax.set_ylim(bottom=0.0)
        label += " (symlog)"
    ax.set_ylabel(label)


def speed_bins(rpm, n_max=12, per_bin=4):
    """Edges of equal-width engine-speed bins (rpm): at most ``n_max``, about ``per_bin``
    windows each, so that each bin's mean and spread rest on several windows."""
    rpm = np.asarray(rpm, dtype=float)
    rpm = rpm[np.isfinite(rpm)]
    if rpm.size == 0:
        return np.zeros(0)
    n = int(min(n_max, max(1, rpm.size // per_bin)))
    lo, hi = float(rpm.min()), float(rpm.max())
    if hi <= lo:
        hi = lo + 1.0
    return np.linspace(lo, hi, n + 1)


def binned(rpm, values, edges):
    """(bin centre, mean, 25 % quantile, 75 % quantile, count) of ``values`` per speed
    bin (empty bins left out). The quartiles, not +- std: a rate or a force never goes below
    zero, and a few violent windows do not widen the band for all."""
    rpm = np.asarray(rpm, dtype=float)
    values = np.asarray(values, dtype=float)
    idx = np.clip(np.searchsorted(edges, rpm, side="right") - 1, 0, len(edges) - 2)
    out = []
    for k in range(len(edges) - 1):
        v = values[(idx == k) & np.isfinite(values) & np.isfinite(rpm)]
        if v.size:
            q25, q75 = np.quantile(v, [0.25, 0.75])
            out.append((0.5 * (edges[k] + edges[k + 1]), v.mean(), q25, q75, v.size))
    return np.array(out).reshape(-1, 5)


def plot_metrics_vs_speed(wm, speed, how, outdir, model_name, loaded):
    """Impact rate, peak force, RMS force and rattle power vs engine speed: the windows
    binned by speed, each bin's mean (line) and spread (quartiles, band), the windows
    themselves faint; the idle pairs and the loaded ones (forces 100x larger) apart."""
    pairs = [p for p in wm if p != "_window"]
    groups = [("idle pairs", [p for p in pairs if p not in loaded]),
              ("loaded pairs", [p for p in pairs if p in loaded])]
    groups = [g for g in groups if g[1]]
    fig = _new_figure(4.8 * len(groups) + 0.6, 9.0)
    axes = np.array(fig.subplots(len(METRIC_PANELS), len(groups), sharex=True,
                                 squeeze=False))
    rpm = speed * RPM
    edges = speed_bins(rpm)
    for col, (title, members) in enumerate(groups):
        for row, (key, label) in enumerate(METRIC_PANELS):
            ax = axes[row, col]
            for pair in members:
                y = wm[pair].get(key)
                if y is None:
                    continue
                color = f"C{pairs.index(pair)}"
                ax.plot(rpm, y, ".", ms=2, alpha=0.2, color=color)
                b = binned(rpm, y, edges)
                if len(b):
                    ax.plot(b[:, 0], b[:, 1], "-o", ms=3, color=color, label=pair)
                    ax.fill_between(b[:, 0], b[:, 2], b[:, 3], color=color, alpha=0.2,
                                    lw=0)
            _scale_wide_range(ax, [wm[p].get(key) for p in members], label)
            ax.grid(alpha=0.3)
        axes[0, col].set_title(title, fontsize=10)
        axes[0, col].legend(fontsize=8)
        axes[-1, col].set_xlabel("mean engine speed in the window (rpm)")
    from .transient import fit_title

    fit_title(fig, f"{model_name}: rattle metrics per window ({how}) vs engine speed, "
                   f"{max(len(edges) - 1, 0)} speed bins: mean, quartiles")
    return _save(fig, outdir, "metrics_vs_speed")


def plot_impact_velocity(res, outdir, model_name, loaded, masses, e_min=None):
    """Histograms of |Xdot| (mm/s) at the impacts per pair (the entries of at least the
    impact energy; ``masses`` {pair: m_eq}), drive and coast flank apart."""
    from matplotlib.ticker import MaxNLocator

    pairs = list(res.events)
    ncol = min(2, len(pairs))
    nrow = math.ceil(len(pairs) / ncol)
    fig = _new_figure(4.5 * ncol, 1.0 + 2.8 * nrow)
    axes = fig.subplots(nrow, ncol, squeeze=False).ravel()
    for ax, pair in zip(axes, pairs):
        ev = res.events[pair]
        impact = is_impact(ev["velocity"], masses.get(pair, math.nan),
                           impact_threshold(ev, e_min))
        v = np.abs(ev["velocity"][impact]) * 1e3
        fl = ev["flank"][impact]
        if v.size == 0:
            ax.text(0.5, 0.5, "no impacts", ha="center", va="center", transform=ax.transAxes)
        else:
            bins = np.histogram_bin_edges(v, bins=min(40, max(5, int(np.sqrt(v.size)))))
            drive, coast = v[fl > 0], v[fl < 0]  # side by side in each bin
            ax.hist([drive, coast], bins=bins, color=["C0", "C1"],
                    label=[f"drive flank ({drive.size})", f"coast flank ({coast.size})"])
            ax.legend(fontsize=8)
        ax.set(xlabel="impact velocity |Xdot| (mm/s)", ylabel="impacts (count)")
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_title(pair + (" (loaded)" if pair in loaded else ""), fontsize=10)
        ax.grid(alpha=0.3)
    for ax in axes[len(pairs):]:
        ax.set_visible(False)
    fig.suptitle(f"{model_name}: impact velocities")
    return _save(fig, outdir, "impact_velocity")


# --------------------------------------------------------------------------------------
# order map of the engine speed
# --------------------------------------------------------------------------------------

@dataclass
class OrderMap:
    """Orders of a signal per window of whole engine revolutions (see the module doc)."""

    signal: str  # e.g. "flywheel.alpha"
    unit: str  # of the signal, so of the amplitudes
    body: str  # the engine body whose angle is the crank angle
    orders: np.ndarray
    speed: np.ndarray  # (window,) mean engine speed, rad/s
    amplitude: np.ndarray  # (window, order), unit
    revolutions: int
    samples_per_rev: int
    notes: list = field(default_factory=list)
    t_mid: np.ndarray = None  # (window,) s, the middle of each window


def engine_order_map(res, body, topo, orders=MAP_ORDERS, revolutions=MAP_REVOLUTIONS,
                     samples_per_rev=MAP_SAMPLES_PER_REV):
    """(OrderMap or None, notes): the orders of the engine's angular acceleration on its
    angle, from the file; None, with the reason in the notes, when there is no figure.

    The acceleration, not the speed: a run-up's mean acceleration falls on order 0, where a
    speed ramp would leak into every order of a window, and it is the quantity the rattle
    onset compares with the drag (post/response.py). alpha = np.gradient(omega, t): on
    uniform samples a cosine at f comes out times sin(x) / x, x = 2 pi f dt (1 % at 800 Hz
    sampled at 20 kHz)."""
    theta = _lookup(res, body, "theta", "x", topo)
    if theta is None:
        return None, [f"order map skipped: the angle of the engine body {body!r} is not in "
                      f"the file (record {body}.theta)"]
    if not np.all(np.diff(theta) > 0):
        return None, [f"order map skipped: the angle of {body!r} does not increase strictly "
                      f"(the engine stands or turns back)"]
    revs = (theta[-1] - theta[0]) / (2 * math.pi)
    if revs < revolutions:
        return None, [f"order map skipped: the run covers {revs:.2f} revolutions of {body!r}, "
                      f"fewer than one window of {revolutions}"]
    omega = body_speed(res, body, topo)
    alpha = np.gradient(omega, res.time)
    speed, amps = order_map(res.time, alpha, theta, orders, revolutions, samples_per_rev)
    notes = []
    # samples of the file per revolution at the top speed: below 2 per order, it aliases
    per_rev = 2 * math.pi / (np.max(omega) * np.min(np.diff(res.time)))
    if per_rev < 2 * np.max(orders):
        notes.append(f"order map: the file has {per_rev:.1f} samples per revolution at the "
                     f"top speed, too few for order {np.max(orders):g} (aliasing)")
    edges = theta[0] + 2 * math.pi * revolutions * np.arange(len(speed) + 1)
    t_edges = np.interp(edges, theta, res.time)  # the windows of post.orders.order_map
    return OrderMap(f"{body}.alpha", "rad/s^2", body, np.asarray(orders, float), speed, amps,
                    revolutions, samples_per_rev, notes,
                    0.5 * (t_edges[:-1] + t_edges[1:])), notes


def write_order_map(path, om):
    """Write the order map into the result file's ``/orders`` group (append mode; nothing
    else is touched), on the dimensions ``window`` (numbered from 0) and ``order``. Returns
    a note if the file cannot be written, else None."""
    from .h5out import axis, dataset as ds, group as h5group, index

    try:
        with h5group(path, "orders") as g:
            g.attrs["signal"] = om.signal
            g.attrs["engine_body"] = om.body
            g.attrs["revolutions_per_window"] = om.revolutions
            g.attrs["samples_per_revolution"] = om.samples_per_rev
            index(g, "window", len(om.speed), f"number of the window of {om.revolutions:g} "
                  f"revolutions (0: the first)")
            axis(g, "order", om.orders, "1", f"order per revolution of {om.body}")
            ds(g, "speed", om.speed, "rad/s", "mean engine speed of each window", ("window",))
            ds(g, "speed_rpm", om.speed * RPM, "rpm", "mean engine speed of each window",
               ("window",))
            if om.t_mid is not None:
                ds(g, "t_mid", om.t_mid, "s", "time of the middle of each window",
                   ("window",))
            ds(g, "amplitude", om.amplitude, om.unit,
               f"amplitude of each order of {om.signal} (window, order)", ("window", "order"))
    except OSError as exc:  # read-only, open elsewhere, not writable
        return f"order map numbers not written into {path}: {exc}"
    return None


def plot_order_map(om, outdir, model_name):
    """The orders' amplitudes vs mean engine speed per window: a map (colour: amplitude,
    log scale) and the strongest orders as lines."""
    from .transient import order_scatter

    fig = _new_figure(8.0, 7.5)
    ax_map, ax_lines = fig.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    rpm = om.speed * RPM
    A = om.amplitude
    order_scatter(fig, ax_map, rpm, om, f"amplitude of {om.signal} ({om.unit})")
    ax_map.set(ylabel=f"order (per revolution of {om.body})",
               title=f"{model_name}: orders of {om.signal}, windows of {om.revolutions} "
                     f"revolutions")
    ax_map.set_yticks(om.orders[1::2])
    ax_map.grid(alpha=0.3)
    strongest = np.argsort(np.max(A, axis=0))[::-1][:MAP_LINES] if A.size else []
    for j in sorted(strongest, key=lambda j: om.orders[j]):
        ax_lines.plot(rpm, A[:, j], "-o", ms=2, lw=0.8, label=f"order {om.orders[j]:g}")
    ax_lines.set(xlabel="mean engine speed in the window (rpm)",
                 ylabel=f"amplitude ({om.unit})")
    ax_lines.grid(alpha=0.3)
    if len(strongest):
        ax_lines.legend(fontsize=8)
    return _save(fig, outdir, "order_map")


def _order_map_for_report(res, path, topo, engine, outdir, name):
    """The order-map figure and its numbers in the file; (figure path or None, notes)."""
    from .transient import is_transient, plot_order_map_vs_time

    om, notes = engine_order_map(res, engine, topo)
    if om is None:
        return None, notes
    if is_transient(om.speed):  # windows joined by a speed that goes up and down zig-zag
        figure = plot_order_map_vs_time(om, outdir, name, _new_figure, _save)
        notes = notes + ["order map drawn against time: the engine speed goes up and down"]
    else:
        figure = plot_order_map(om, outdir, name)
    j = np.unravel_index(np.argmax(om.amplitude), om.amplitude.shape)
    lines = [f"order map: {om.signal} on the angle of {om.body}, orders "
             f"{om.orders[0]:g} to {om.orders[-1]:g}, {len(om.speed)} windows of "
             f"{om.revolutions} revolutions; strongest: order {om.orders[j[1]]:g}, "
             f"{om.amplitude[j]:.4g} {om.unit} at {om.speed[j[0]] * RPM:.0f} rpm"]
    failed = write_order_map(path, om)
    lines.append(failed or f"order map numbers written into {path}:/orders")
    return figure, lines + notes


# --------------------------------------------------------------------------------------
# the summary page
# --------------------------------------------------------------------------------------

def _g(v, fmt=".4g"):
    try:
        v = float(v)
    except (TypeError, ValueError):
        return str(v)
    return "-" if math.isnan(v) else format(v, fmt)


def _run_info(res, overrides):
    a, s = res.attrs, res.solver
    t = res.time
    status = a.get("status", "?")
    if not a.get("complete"):
        status = f"INCOMPLETE: {status}"
    lines = [f"- file: `{res.path}` ({status}), rattle {a.get('rattle_version', '?')}, "
             f"created {a.get('created', '?')}",
             f"- time: {_g(t[0])} s to {_g(t[-1])} s (t_end {_g(a.get('t_end'))} s), "
             f"{t.size} samples"]
    if overrides:
        lines.append("- overrides: " + ", ".join(f"`{o}`" for o in overrides))
    if s:
        lines.append(
            f"- solver {s.get('method', '?')} (rtol {_g(s.get('rtol'))}): "
            f"{s.get('steps', '?')} steps ({s.get('rejected', '?')} rejected), "
            f"{s.get('rhs_evaluations', '?')} rhs evaluations, {s.get('events', '?')} "
            f"contacts located; solve {_g(s.get('solve_time'), '.3f')} s, wall "
            f"{_g(s.get('wall_time'), '.3f')} s, cache {s.get('cache', '?')}")
        if s.get("warnings"):
            lines.append(f"- solver warnings: {s['warnings']}")
    return lines


PAIR_COLUMNS = ("pair", "state", "entries", "impacts drive", "impacts coast", "impact rate (1/s)",
                "mean / max impact velocity (mm/s)", "peak force (N)", "RMS force (N)",
                "std force (N)", "impulse per impact (N s)", "rattle power (W)",
                "time in the gap (%)", "m_eq (kg)")


def _pair_row(pair, ev, st, fraction, loaded, m_eq):
    state = f"{'loaded' if pair in loaded else 'unloaded'} ({100 * fraction:.0f} % contact)"
    cells = [pair, state, str(int(st["entries"])),
             str(int(ev.get("impacts_drive", st["impacts_drive"]))),
             str(int(ev.get("impacts_coast", st["impacts_coast"]))), _g(st["impact_rate"]),
             f"{_g(1e3 * st['v_impact_mean'])} / {_g(1e3 * st['v_impact_max'])}",
             _g(st.get("force_peak", math.nan)), _g(st.get("force_rms", math.nan)),
             _g(st.get("force_std", math.nan)), _g(st.get("impulse_per_impact", math.nan)),
             _g(st["rattle_power"]), _g(100 * st.get("separation_fraction", math.nan), ".1f"),
             _g(m_eq)]
    return "| " + " | ".join(cells) + " |"


def _notes(res, ctx):
    """Warnings of the summary: event counts, contact-time bookkeeping, m_eq source."""
    lines = []
    for pair, st in ctx["metrics"].items():
        ev = res.events[pair]
        if "impacts_drive" in ev and (st["impacts_drive"], st["impacts_coast"]) != (
                int(ev["impacts_drive"]), int(ev["impacts_coast"])):
            lines.append(f"- note: {pair}: {st['impacts_drive']} / {st['impacts_coast']} "
                         f"impacts stored in /events, the counters say "
                         f"{ev['impacts_drive']} / {ev['impacts_coast']}")
        gap = st.get("separation_fraction", math.nan)
        sampled = 1.0 - ctx["fractions"][pair]
        if abs(gap - sampled) > SEPARATION_TOLERANCE:
            lines.append(f"- note: {pair}: time in the gap from the located contact times "
                         f"({100 * gap:.1f} %) differs from the sampled contact state "
                         f"({100 * sampled:.1f} %); a contact that is still open at the end "
                         f"of the run is not booked in time_contact_drive/coast")
    for note in ctx["topo"].notes:
        lines.append(f"- note: {note}")
    return lines


def summary_markdown(res, ctx):
    """The summary page (markdown) from the report's context (see :func:`make_report`)."""
    name = res.attrs.get("model_name", "?")
    topo = ctx["topo"]
    lines = [f"# rattle report: {name}", ""]
    lines += _run_info(res, ctx["overrides"])
    w = ctx["engine_speed"] * RPM
    lines.append(f"- engine speed ({ctx['engine']}): {w[0]:.0f} rpm at the start, "
                 f"{w.min():.0f} to {w.max():.0f} rpm, {w[-1]:.0f} rpm at the end")
    if ctx["vehicle"]:
        v = ctx["vehicle_speed"] * 3.6
        lines.append(f"- vehicle speed ({ctx['vehicle']}): {v[0]:.1f} to {v[-1]:.1f} km/h")
    lines.append(f"- windows of the metrics vs engine speed: {ctx['how']}, "
                 f"{ctx['n_windows']} windows")
    lines += [f"- {line}" for line in ctx.get("orders", [])]
    lines += ["", "## Backlash pairs, whole run", ""]
    lines.append(f"A pair is *loaded* when it is in contact for more than "
                 f"{100 * LOADED_FRACTION:.0f} % of the time; all pairs are shown.")
    lines.append("")
    lines.append("| " + " | ".join(PAIR_COLUMNS) + " |")
    lines.append("|" + "---|" * len(PAIR_COLUMNS))
    for pair, st in ctx["metrics"].items():
        lines.append(_pair_row(pair, res.events[pair], st, ctx["fractions"][pair],
                               ctx["loaded"], topo.masses[pair]))
    lines.append("")
    sources = sorted(set(topo.mass_source.values()))
    lines.append("m_eq = 1 / (R_a^2/J_a + R_b^2/J_b) with J the inertia of the degree of "
                 "freedom at each port (rigidly merged bodies together); source: "
                 + ", ".join(sources) + ". Rattle power = sum of 1/2 m_eq v^2 over the "
                 "impacts / duration.")
    notes = _notes(res, ctx)
    if notes:
        lines += ["", *notes]
    lines += ["", "## Figures", ""]
    for key, path in ctx["figures"].items():
        lines.append(f"- [{FIGURES[key]}]({path.name})")
        lines.append(f"  ![{FIGURES[key]}]({path.name})")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------
# the report and the command
# --------------------------------------------------------------------------------------

def _windows_for_report(res, topo, engine, window, per_revolution, e_min=None):
    """Windowed metrics for the metrics-vs-speed figure, the engine speed in each window,
    and a description. Default: per engine revolution if the run covers at least
    MIN_REVOLUTIONS of them, else 20 fixed windows."""
    if window is None and per_revolution is None:
        theta = body_angle(res, engine, topo)
        revs = abs(theta[-1] - theta[0]) / (2 * math.pi)
        if revs >= MIN_REVOLUTIONS:
            per_revolution = engine
    wm = _windowed(res, topo, window, per_revolution, e_min)
    ws = wm["_window"]
    if per_revolution is not None:
        how = f"one per revolution of {per_revolution}"
    else:
        how = f"fixed, {_g(ws['t_end'][0] - ws['t_start'][0])} s each"
    speed = window_speed(res, engine, topo, ws["t_start"], ws["t_end"])
    return wm, speed, how


def is_file(path):
    """True if ``path`` is a file; False also for a name the file system refuses."""
    try:
        return Path(path).is_file()
    except OSError:  # a name too long for the file system, a loop of links
        return False


def report_folder(path, outdir=None):
    """The folder of a report of ``path`` (a result or a study archive): ``outdir``, or
    RESULT_report beside the file."""
    path = Path(path)
    return Path(outdir) if outdir else path.parent / f"{path.stem}_report"


def make_folder(folder, option="-o"):
    """Create the report's folder (ModelError, exit 2, if the system refuses)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ModelError(f"cannot create the folder {str(folder)!r}: {exc.strerror}", option) \
            from None
    return folder


def make_report(path, outdir=None, window=None, per_revolution=None, engine=None, e_min=None):
    """Write the figures and ``summary.md`` of a result file; return the summary text and
    {figure key: path}. ``e_min`` (J): the impact-energy threshold instead of the run's."""
    from ..core.results import load_results

    path = Path(path)
    if not is_file(path):
        raise ModelError(f"result file {str(path)[:200]!r} not found")
    require_matplotlib()  # fail early, before any work, when matplotlib is missing
    try:
        res = load_results(path)
    except (OSError, KeyError) as exc:
        raise ModelError(f"{path} is not a rattle result file ({exc})") from None
    if res.time.size < 2:  # a run stopped at once: its file is no input for a report
        raise ModelError("fewer than two samples, nothing to report", str(path))
    overrides, stored = _h5_extras(path)  # stored: the run's engine body (an engine block's)
    topo = file_topology(res, overrides)
    peaks = res.peaks
    if engine is None and topo.kinds.get(stored) == "rotational":
        engine = stored
    eng = engine_body(topo, engine, str(path))
    outdir = make_folder(report_folder(path, outdir))  # the input is known good: the folder
    veh = vehicle_body(res, topo)
    name = res.attrs.get("model_name", path.stem)
    fractions = contact_fractions(res)
    loaded = loaded_pairs(res)
    figures = {"engine_speed": plot_engine_speed(res, eng, topo, outdir, name)}
    if veh:
        figures["vehicle_speed"] = plot_vehicle_speed(res, veh, topo, outdir, name)
    ctx = {"topo": topo, "overrides": overrides, "engine": eng, "vehicle": veh,
           "engine_speed": body_speed(res, eng, topo), "fractions": fractions,
           "loaded": loaded, "metrics": _whole_run(res, topo, peaks, e_min), "figures": figures,
           "vehicle_speed": body_speed(res, veh, topo) if veh else None}
    if res.events:
        figures["rattle_force"] = plot_rattle_force(res, fractions, loaded, outdir, name)
        wm, speed, how = _windows_for_report(res, topo, eng, window, per_revolution, e_min)
        figures["metrics_vs_speed"] = plot_metrics_vs_speed(wm, speed, how, outdir, name,
                                                            loaded)
        from .transient import is_transient, plot_metrics_vs_time

        if is_transient(speed):
            figures["metrics_vs_time"] = plot_metrics_vs_time(
                wm, speed, METRIC_PANELS, outdir, name, loaded, _new_figure, _save)
        figures["impact_velocity"] = plot_impact_velocity(res, outdir, name, loaded,
                                                          topo.masses, e_min)
        ctx.update(how=how, n_windows=len(speed))
    else:
        ctx.update(how="none (no backlash pairs)", n_windows=0)
    fig_orders, ctx["orders"] = _order_map_for_report(res, path, topo, eng, outdir, name)
    if fig_orders is not None:
        figures["order_map"] = fig_orders
    text = summary_markdown(res, ctx)
    (outdir / "summary.md").write_text(text)
    return text, figures
