"""Campbell diagram: the natural frequencies of the linearised model against engine speed,
with the engine's order lines and their crossings (``rattle campbell``; docs/physics.md
section 14.1).

Engine speed is the speed of the model's steady motion (``initial.steady``: the speed that
``rattle modes --at`` sets, normally the flywheel's), and orders are per revolution of that
body, as the ``engine`` block counts them (blocks/engine.py: order o excites at o omega_e,
2, 4, 6, 8 for a four-stroke four-cylinder). Order o's line is f = o n / 60 (Hz, n in rpm).

At each speed of the grid the model is linearised about that steady motion exactly as
``rattle modes --at`` does (post/modes.py: the same Jacobian, the same eigen-analysis); the
system is compiled once. The modes are tracked across speeds by sorting: mode m at every
speed is the m-th oscillatory mode by increasing f_n. Where two modes' frequencies cross, the
sorted curves swap partners (they touch and part instead of crossing); where the count of
oscillatory modes changes with speed (a mode turns overdamped, a contact opens), the
missing entries are NaN.

Crossings. g(n) = f_m(n) - o n / 60 is evaluated on the grid; in each interval where g
changes sign (or is zero at a grid point) the crossing speed is found by linear
interpolation of g. A speed-independent f_m makes g linear in n and the crossing exact to
rounding; otherwise the error is O(h^2 g'') with h the grid step.
"""
from dataclasses import dataclass, field
import math

import numpy as np

from ..core.codegen import compile_system
from ..core.errors import ModelError
from ..core.run import prepare
from ..core.system import initial_state
from .contacts import place_contacts
from .modes import (ZERO_TOL, contact_states, engine_blocks, jacobian, linear_model, modes_of,
                    operating_point)

RPM = 30.0 / math.pi  # rad/s -> rpm
DEFAULT_ORDERS = (2.0, 4.0, 6.0, 8.0)


@dataclass
class Crossing:
    """Where order ``order``'s line meets mode ``mode``'s natural frequency."""

    order: float
    mode: int  # 0-based index of the sorted mode
    omega: float  # engine speed, rad/s
    frequency: float  # Hz, o omega / 2 pi

    @property
    def rpm(self):
        return self.omega * RPM


@dataclass
class Campbell:
    """Natural frequencies (speed, mode) over an engine-speed grid, and the crossings."""

    model: object
    body: str  # the steady motion's body, whose speed is the engine speed
    omega: np.ndarray  # rad/s
    f_n: np.ndarray  # (speed, mode) Hz, NaN where the speed has fewer modes
    f_d: np.ndarray  # (speed, mode) Hz
    zeta: np.ndarray  # (speed, mode) 1
    orders: np.ndarray
    crossings: list = field(default_factory=list)
    contacts: dict = field(default_factory=dict)  # at the first speed
    idle: str = "locked"  # idle gears locked on a flank or free (post/contacts.py)
    dominant: list = field(default_factory=list)  # per mode: its block of most strain

    @property
    def rpm(self):
        return self.omega * RPM


def order_frequency(order, omega):
    """Frequency (Hz) of engine order ``order`` at engine speed ``omega`` (rad/s)."""
    return order * np.asarray(omega, dtype=float) / (2 * math.pi)


def steady_body(model):
    """The body whose speed is the engine speed of the diagram: that of the model's steady
    motion, rotational (the order lines count per revolution); ModelError otherwise."""
    if not model.initial.get("steady"):
        raise ModelError("a Campbell diagram needs a model with initial.steady (the speed "
                         "grid sets the speed of its steady motion)", model.file, None,
                         "initial.steady")
    body = model.initial["steady"][0]
    kind = model.blocks[body].cls.kind
    if kind != "rotational":
        raise ModelError(f"the order lines count per revolution of the steady body, and "
                         f"{body!r} is {kind}: put initial.steady on the engine's body "
                         f"(e.g. --set initial.steady.body=flywheel)", model.file, None,
                         "initial.steady.body")
    return body


def natural_frequencies(model, omega, zero_tol=ZERO_TOL, idle="locked"):
    """(f_n, f_d, zeta, contacts at the first speed, dominant block per mode): the modes
    of ``model`` linearised at each steady speed in ``omega`` (rad/s), its contacts placed
    as ``rattle modes --idle`` places them, sorted by f_n, NaN-padded to a common count."""
    steady_body(model)
    # the meshes' tooth-passing variation and the engines' harmonics off, as rattle modes
    model = linear_model(model, engine_blocks(model))
    operating_point(model, float(omega[0]))  # an explicit omega of the body would override
    lay, mod = prepare(model)
    compile_system(mod)  # once: the operating point is only the initial state
    t = float(model.scenario.get("t_start", 0.0)) if hasattr(model, "scenario") else 0.0
    rows, contacts, blocks = [], {}, []
    for s, w in enumerate(omega):
        operating_point(model, float(w))
        y0, placement = place_contacts(model, lay, mod, t, initial_state(lay), idle)
        A, h = jacobian(lay, mod, y0, t)
        c = contact_states(lay, mod, y0, t)
        if s == 0:
            contacts = c
        res = modes_of(model, lay, mod, y0, A, h, c, zero_tol, t, placement)
        rows.append((res.f_n, res.f_d, res.zeta))
        blocks.append([res.dominant_block(m) for m in range(len(res.f_n))])
    width = max((len(r[0]) for r in rows), default=0)
    out = [np.full((len(rows), width), np.nan) for _ in range(3)]
    for s, r in enumerate(rows):
        for arr, vals in zip(out, r):
            arr[s, :len(vals)] = vals
    return (*out, contacts, dominant_blocks(blocks, width))


def dominant_blocks(per_speed, width):
    """Per sorted mode, the block that stores most of its strain energy at the most speeds
    of the grid ('-' where none does)."""
    from collections import Counter

    out = []
    for m in range(width):
        seen = Counter(row[m] for row in per_speed if m < len(row) and row[m] != "-")
        out.append(seen.most_common(1)[0][0] if seen else "-")
    return out


def crossings(omega, f_n, orders):
    """Every crossing of an order line with a mode's curve, by linear interpolation of
    g = f_n - o omega / 2 pi between grid speeds; sorted by speed."""
    omega = np.asarray(omega, dtype=float)
    out = []
    for o in orders:
        line = order_frequency(o, omega)
        for m in range(f_n.shape[1]):
            out += _crossings_of(omega, f_n[:, m] - line, o, m)
    return sorted(out, key=lambda c: (c.omega, c.order, c.mode))


def _crossings_of(omega, g, order, mode):
    found = []
    for i in range(len(omega) - 1):
        g0, g1 = g[i], g[i + 1]
        if not (np.isfinite(g0) and np.isfinite(g1)):
            continue
        if g0 == 0.0:  # on a grid speed: counted once, in the interval that starts there
            w = omega[i]
        elif g0 * g1 < 0.0:
            w = omega[i] + (omega[i + 1] - omega[i]) * g0 / (g0 - g1)
        else:
            continue
        found.append(Crossing(float(order), mode, float(w), float(order_frequency(order, w))))
    if len(g) and g[-1] == 0.0:
        found.append(Crossing(float(order), mode, float(omega[-1]),
                              float(order_frequency(order, omega[-1]))))
    return found


def campbell(model, omega, orders=DEFAULT_ORDERS, zero_tol=ZERO_TOL, idle="locked"):
    """The :class:`Campbell` diagram of ``model`` over the engine speeds ``omega`` (rad/s,
    increasing) with the order lines ``orders`` (per revolution of the steady body); idle
    gears 'locked' on their drag's flank or 'free' in their gap (post/contacts.py)."""
    omega = np.asarray(omega, dtype=float)
    if omega.ndim != 1 or omega.size < 2 or not np.all(np.diff(omega) > 0):
        raise ValueError("the speed grid must increase, with at least two speeds")
    orders = np.asarray(orders, dtype=float)
    f_n, f_d, zeta, contacts, dominant = natural_frequencies(model, omega, zero_tol, idle)
    return Campbell(model=model, body=model.initial["steady"][0], omega=omega, f_n=f_n,
                    f_d=f_d, zeta=zeta, orders=orders,
                    crossings=crossings(omega, f_n, orders), contacts=contacts, idle=idle,
                    dominant=dominant)


def table(res):
    """The text table of ``rattle campbell``: the modes' frequency ranges, the crossings."""
    orders = ", ".join(f"{o:g}" for o in res.orders)
    lines = [f"model {res.model.name}: Campbell diagram, engine speed = speed of "
             f"{res.body!r} (initial.steady), {res.rpm[0]:.1f} to {res.rpm[-1]:.1f} rpm, "
             f"{len(res.omega)} speeds; orders {orders} (per revolution of {res.body})"]
    if res.contacts:
        states = ", ".join(f"{n} {s}" for n, s in res.contacts.items())
        lines.append(f"idle gears {res.idle}; clearance elements at the first speed: {states}")
    lines.append("modes (tracked by sorting f_n at each speed):")
    lines.append(f"{'mode':>4}  {'f_n min Hz':>12}  {'f_n max Hz':>12}  {'zeta min':>10}  "
                 f"{'zeta max':>10}  dominant block (strain, at most speeds)")
    for m in range(res.f_n.shape[1]):
        f, z = res.f_n[:, m], res.zeta[:, m]
        db = res.dominant[m] if m < len(res.dominant) else "-"
        lines.append(f"{m + 1:>4}  {np.nanmin(f):12.6g}  {np.nanmax(f):12.6g}  "
                     f"{np.nanmin(z):10.4g}  {np.nanmax(z):10.4g}  {db}")
    if not res.f_n.shape[1]:
        lines.append("  no oscillatory mode at any speed")
    lines.append(f"crossings (order line f = o n / 60 meets f_n; linear interpolation): "
                 f"{len(res.crossings)}")
    lines.append(f"{'order':>6}  {'mode':>4}  {'speed rpm':>10}  {'speed rad/s':>12}  "
                 f"{'f Hz':>12}")
    for c in res.crossings:
        lines.append(f"{c.order:6g}  {c.mode + 1:>4}  {c.rpm:10.1f}  {c.omega:12.6g}  "
                     f"{c.frequency:12.6g}")
    return "\n".join(lines)


def write_h5(res, path, group="campbell"):
    """Write the diagram to ``path`` (HDF5), group ``group``, with units attributes, on the
    dimensions ``speed`` (rad/s), ``order`` and ``mode`` (numbered from 1, by increasing
    f_n), and the group ``crossings`` on its dimension ``crossing``."""
    from .h5out import axis, dataset as ds, group as h5group, numbered, strings

    cr = res.crossings
    with h5group(path, group) as g:
        g.attrs["model"] = str(res.model.name)
        g.attrs["engine_body"] = res.body
        g.attrs["mode_tracking"] = "sorted by f_n at each speed"
        g.attrs["idle"] = res.idle
        axis(g, "speed", res.omega, "rad/s", "engine speed (the steady motion's body)")
        axis(g, "order", res.orders, "1", "engine order per revolution")
        numbered(g, "mode", res.f_n.shape[1], "mode number (1-based, by increasing f_n)")
        ds(g, "speed_rpm", res.rpm, "rpm", "engine speed", ("speed",))
        sm = ("speed", "mode")
        ds(g, "f_n", res.f_n, "Hz", "undamped natural frequency (speed, mode); NaN: no mode",
           sm)
        ds(g, "f_d", res.f_d, "Hz", "damped natural frequency (speed, mode)", sm)
        ds(g, "zeta", res.zeta, "1", "damping ratio (speed, mode)", sm)
        if len(res.dominant) == res.f_n.shape[1]:
            strings(g, "dominant_block", res.dominant, "block that stores most of the "
                    "mode's strain energy, at most speeds of the grid", ("mode",))
        c = g.create_group("crossings")
        numbered(c, "crossing", len(cr), "number of the crossing")
        # names of their own: a variable named as a coordinate of /campbell (speed, order,
        # mode) would shadow it in every netCDF reader
        dim = ("crossing",)
        ds(c, "line_order", np.array([x.order for x in cr], float), "1", "order of the line",
           dim)
        ds(c, "mode_number", np.array([x.mode + 1 for x in cr], np.int64), "1",
           "mode number (1-based, by increasing f_n)", dim)
        ds(c, "crossing_speed", np.array([x.omega for x in cr], float), "rad/s",
           "engine speed of the crossing (linear interpolation)", dim)
        ds(c, "crossing_speed_rpm", np.array([x.rpm for x in cr], float), "rpm",
           "engine speed of the crossing", dim)
        ds(c, "frequency", np.array([x.frequency for x in cr], float), "Hz",
           "frequency of the crossing, o n / 60", dim)


def plot(res, path, fmax=None, log=False):
    """The diagram as a PNG (post/campbell_plot.py): ``fmax`` (Hz) the top of the frequency
    axis (default: the orders' reach over the speed range, with a margin), ``log`` a
    logarithmic frequency axis."""
    from .campbell_plot import draw

    draw(res, path, fmax=fmax, log=log)
