"""Torque source: constant, or a table of time or of speed."""
import numpy as np
from ..core.jit import jit

from ..core.block import Block, Flange, Output, Param, ParamError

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
    """Read a table given as a list of [x, y] rows (numbers or quantity strings)."""
    from ..core.units import to_si

    if not isinstance(value, (list, tuple)) or len(value) < 2:
        raise ParamError(field, "expected a list of at least two [x, y] rows")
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
        Param("torque", "N*m", "constant torque (mode constant)", default=0.0),
        Param("table", "", "rows [x, T]: x in s (time_table) or rad/s (speed_table), T in N m",
              default=None, kind="table"),
    )
    outputs = (Output("torque", "N*m", "applied torque T"),)
    kernel = torque_source_kernel

    @classmethod
    def resolve(cls, values):
        if values["mode"] != "constant":
            if values.get("table") is None:
                raise ParamError("table", f"mode {values['mode']} needs a table")
            x_unit = "s" if values["mode"] == "time_table" else "rad/s"
            xs, ys = parse_table(values["table"], x_unit, "N*m", "table")
            values = dict(values, _x=xs, _y=ys)
        return values

    @classmethod
    def pack(cls, values):
        head = [float(MODES.index(values["mode"])), values["torque"]]
        if values["mode"] == "constant":
            return np.array(head + [0.0], dtype=np.float64)
        xs, ys = values["_x"], values["_y"]
        return np.concatenate([head, [float(len(xs))], xs, ys]).astype(np.float64)
