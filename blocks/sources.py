"""Prescribed sources: a torque or a force (constant, or a table of time or of speed) and a
harmonic torque (a sum of orders of time or of the body's angle)."""
import math

import numpy as np
from ..core.jit import jit

from ..core.block import Block, Flange, Output, Param, ParamError, TRANS

MODES = ("constant", "time_table", "speed_table")


@jit
def interp_table(xq, p, start, n):
    """Piecewise-linear table lookup, held constant beyond the ends.

    The table is packed as p[start : start+n] (x, increasing) and p[start+n : start+2n] (y).
    """
    if xq <= p[start]:
        return p[start + n]
    if xq >= p[start + n - 1]:
        return p[start + 2 * n - 1]
    lo = 0
    hi = n - 1
    while hi - lo > 1:  # bisection: tables can be long (measured curves)
        mid = (lo + hi) // 2
        if p[start + mid] <= xq:
            lo = mid
        else:
            hi = mid
    x0 = p[start + lo]
    x1 = p[start + hi]
    y0 = p[start + n + lo]
    y1 = p[start + n + hi]
    return y0 + (y1 - y0) * (xq - x0) / (x1 - x0)


@jit
def torque_source_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    mode = int(p[0])
    if mode == 0:
        T = p[1]
    else:
        n = int(p[2])
        q = t if mode == 1 else omega[a]
        T = interp_table(q, p, 3, n)
    tau[a] += T
    y[0] = T
    e[0] = 0.0
    e[1] = 0.0
    e[2] = T * omega[a]


def parse_table(value, x_unit, y_unit, field):
    """Read a table given as a list of [x, y] rows (numbers or quantity strings), or read
    from a measured file (a :class:`~rattle.core.tablefile.MeasuredTable`, for the
    parameters in the block's ``measured_tables``); (x, y) in the SI units ``x_unit`` and
    ``y_unit``, x strictly increasing."""
    from ..core.tablefile import MeasuredTable, TableFileError
    from ..core.units import to_si

    if isinstance(value, MeasuredTable):
        try:
            return value.in_si(x_unit, y_unit)
        except TableFileError as exc:
            raise ParamError(f"{field}.{exc.key}", str(exc)) from None
    if not isinstance(value, (list, tuple)) or len(value) < 2:
        raise ParamError(field, "expected a list of at least two [x, y] rows, or a "
                                "measured file {file: trace.csv, x: COLUMN, y: COLUMN}")
    xs, ys = [], []
    for i, row in enumerate(value):
        if not isinstance(row, (list, tuple)) or len(row) != 2:
            raise ParamError(f"{field}[{i}]", "expected a row [x, y]")
        try:
            xs.append(to_si(row[0], x_unit))
            ys.append(to_si(row[1], y_unit))
        except ValueError as exc:
            raise ParamError(f"{field}[{i}]", str(exc)) from None
    if any(b <= a for a, b in zip(xs, xs[1:])):
        raise ParamError(field, "x values must increase strictly")
    return np.array(xs), np.array(ys)


class TorqueSource(Block):
    name = "torque_source"
    summary = "Prescribed torque on a body: constant, a table of time, or a table of speed."
    equation = (
        "constant:    T = torque\n"
        "time_table:  T = table(t)        (linear, held at the ends)\n"
        "speed_table: T = table(omega)    (omega of the flange body)\n"
        "torque +T on the flange; power supplied T * omega"
    )
    ports = (Flange("flange", "driven body"),)
    params = (
        Param("mode", "1", "how the torque is given", default="constant", kind="choice",
              choices=MODES),
        Param("torque", "N*m", "constant torque (mode constant)", default=0.0,
              typical=(-1e5, 1e5)),
        Param("table", "", "rows [x, T]: x in s (time_table) or rad/s (speed_table), T in "
              "N m; or a measured trace {file: bench.csv, x: COLUMN, y: COLUMN} (CSV or "
              "MDF4, units from the file or x_unit / y_unit)", default=None, kind="table"),
    )
    outputs = (Output("torque", "N*m", "applied torque T"),)
    kernel = torque_source_kernel
    measured_tables = ("table",)

    #: units of the tables' speed column (speed_table) and value column
    speed_unit, value_unit = "rad/s", "N*m"

    @classmethod
    def resolve(cls, values):
        if values["mode"] != "constant":
            if values.get("table") is None:
                raise ParamError("table", f"mode {values['mode']} needs a table")
            x_unit = "s" if values["mode"] == "time_table" else cls.speed_unit
            xs, ys = parse_table(values["table"], x_unit, cls.value_unit, "table")
            values = dict(values, _x=xs, _y=ys)
        return values

    @classmethod
    def pack(cls, values):
        head = [float(MODES.index(values["mode"])), values["torque"]]
        if values["mode"] == "constant":
            return np.array(head + [0.0], dtype=np.float64)
        xs, ys = values["_x"], values["_y"]
        return np.concatenate([head, [float(len(xs))], xs, ys]).astype(np.float64)


class ForceSource(TorqueSource):
    name = "force_source"
    summary = ("Prescribed force on a translational body: constant, a table of time, or a "
               "table of speed.")
    equation = (
        "constant:    F = force\n"
        "time_table:  F = table(t)        (linear, held at the ends)\n"
        "speed_table: F = table(v)        (v of the body; any drag law F(v))\n"
        "force +F on the body; power supplied F * v"
    )
    ports = (Flange("body", "driven translational body", kind=TRANS),)
    params = (
        Param("mode", "1", "how the force is given", default="constant", kind="choice",
              choices=MODES),
        Param("force", "N", "constant force (mode constant)", default=0.0, typical=(-1e6, 1e6)),
        Param("table", "", "rows [x, F]: x in s (time_table) or m/s (speed_table), F in N; "
              "or a measured trace {file: ..., x: COLUMN, y: COLUMN}", default=None,
              kind="table"),
    )
    outputs = (Output("force", "N", "applied force F"),)
    kernel = torque_source_kernel  # the same law: +F on the port body, power F v

    speed_unit, value_unit = "m/s", "N"  # of its tables (resolve: TorqueSource's)

    @classmethod
    def pack(cls, values):
        return TorqueSource.pack(dict(values, torque=values["force"]))


# --- harmonic torque ---------------------------------------------------------------------
PHASE_BY = ("angle", "time")


@jit
def harmonic_torque_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    n = int(p[3])
    phi = theta[a] if p[0] < 0.5 else 2.0 * math.pi * p[1] * t
    T = p[2]
    for k in range(n):
        T += p[4 + n + k] * math.cos(p[4 + k] * phi + p[4 + 2 * n + k])
    tau[a] += T
    y[0] = T
    y[1] = phi
    e[0] = 0.0
    e[1] = 0.0
    e[2] = T * omega[a]


class HarmonicTorque(Block):
    name = "harmonic_torque"
    summary = "Test-bench excitation: mean torque plus a sum of orders of the angle or of time."
    equation = (
        "T = mean + sum_k A_k cos(n_k phi + phase_k)\n"
        "by angle: phi = theta of the flange body (orders per revolution; the phase follows\n"
        "    the body whatever its speed)\n"
        "by time:  phi = 2 pi f t  (f = frequency; n_k multiples of it)\n"
        "torque +T on the flange; power supplied T * omega\n"
        "(the engine block adds speed tables, throttle and the firing orders)"
    )
    ports = (Flange("flange", "excited body"),)
    params = (
        Param("mean", "N*m", "mean torque", default=0.0, typical=(-5e4, 5e4)),
        Param("amplitudes", "N*m", "amplitudes A_k, one per order", kind="list",
              typical=(-1e5, 1e5)),
        Param("orders", "1", "orders n_k: multiples of the angle (by angle) or of the "
              "frequency (by time); default 1, 2, ..., N", default=None, kind="list",
              typical=(0.01, 100.0)),
        Param("phases", "rad", "phases phase_k, one per order (default 0)", default=None,
              kind="list"),
        Param("by", "1", "what the orders are of: the flange body's angle or time",
              default="angle", kind="choice", choices=PHASE_BY),
        Param("frequency", "Hz", "base frequency f of the time form (by time; '3000 rpm' "
              "converts to 50 Hz)", default=None, low=0.0, typical=(0.01, 1e4)),
    )
    outputs = (
        Output("torque", "N*m", "applied torque T"),
        Output("phase", "rad", "phi: the body's angle (by angle) or 2 pi f t (by time)"),
    )
    kernel = harmonic_torque_kernel

    @classmethod
    def resolve(cls, values):
        amps = values["amplitudes"]
        n = len(amps)
        orders = values.get("orders")
        if orders is None:
            orders = [float(k + 1) for k in range(n)]
        elif len(orders) != n:
            raise ParamError("orders", f"{len(orders)} orders for {n} amplitudes")
        phases = values.get("phases")
        if phases is None:
            phases = [0.0] * n
        elif len(phases) != n:
            raise ParamError("phases", f"{len(phases)} phases for {n} amplitudes")
        if values["by"] == "time" and values.get("frequency") is None:
            raise ParamError("frequency", "by time needs a frequency")
        if values["by"] == "angle" and values.get("frequency") is not None:
            raise ParamError("frequency", "frequency belongs to by time (by angle follows "
                             "the body's angle)")
        return dict(values, _orders=[float(o) for o in orders],
                    _phases=[float(f) for f in phases])

    @classmethod
    def excitation_orders(cls, values):
        """By angle: its orders (an excitation of rattle response); by time: none."""
        return list(values["_orders"]) if values["by"] == "angle" and values["_orders"] \
            else None

    @classmethod
    def order_amplitudes(cls, values, omega, inputs):
        """U_k = A_k exp(i phase_k), whatever the speed."""
        return np.array(values["amplitudes"], float) * np.exp(1j * np.array(values["_phases"]))

    @classmethod
    def orders_off(cls, values):
        return {"amplitudes": "[" + ", ".join("0" for _ in values["amplitudes"]) + "]"}

    @classmethod
    def pack(cls, values):
        n = len(values["amplitudes"])
        head = [float(PHASE_BY.index(values["by"])), values.get("frequency") or 0.0,
                values["mean"], float(n)]
        return np.array(head + values["_orders"] + list(values["amplitudes"])
                        + values["_phases"], dtype=np.float64)


# --- a schedule: a signal given as a table of time ----------------------------------------
@jit
def signal_table_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    y[0] = interp_table(t, p, 1, int(p[0]))
    e[0] = 0.0
    e[1] = 0.0
    e[2] = 0.0


class SignalTable(Block):
    name = "signal_table"
    summary = "A dimensionless signal given as a table of time (throttle, pedal travel)."
    equation = (
        "value = table(t)   (piecewise linear, held at the ends)\n"
        "No ports: it only outputs a signal, e.g. a tip-in / tip-out of the throttle:\n"
        "    pedal: {type: signal_table, table: [[0, 0.1], [0.3 s, 1], [0.9 s, 0]]}\n"
        "    engine: {type: engine, ..., inputs: {throttle: pedal.value}}"
    )
    params = (Param("table", "1", "rows [t, value]: t in s (increasing), value "
                    "dimensionless; or a measured trace {file: ..., x: COLUMN, y: COLUMN}",
                    kind="table"),)
    outputs = (Output("value", "1", "the table's value at t"),)
    kernel = signal_table_kernel
    measured_tables = ("table",)
    feedthrough = False  # no inputs: its output never closes an algebraic loop

    @classmethod
    def resolve(cls, values):
        xs, ys = parse_table(values["table"], "s", "1", "table")
        return dict(values, _x=xs, _y=ys)

    @classmethod
    def pack(cls, values):
        xs, ys = values["_x"], values["_y"]
        return np.array([float(len(xs)), *xs, *ys], dtype=np.float64)
