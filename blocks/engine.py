"""Engine torque (seed eq. 1-3, docs/physics.md section 2) and a prescribed-speed drive."""
import math

import numpy as np
from ..core.jit import jit

from ..core.block import Block, Flange, Output, Param, ParamError, Signal, State
from .sources import interp_table, parse_table

ENGINE_MODES = ("constant", "full_load")
PHASINGS = ("crank_angle", "time")
HARMONIC_LOADS = ("fixed", "throttle")

# layout of the engine's packed parameters: a fixed head, then the variable parts
E_MODE, E_TORQUE, E_PHASING, E_OMEGA_P, E_FIRINGS, E_HLOAD, E_N, E_M, E_K = range(9)
E_HEAD = 9


@jit
def bracket(xq, p, start, n):
    """Interval and weight of a piecewise-linear lookup in the x values p[start:start+n].

    Returns (lo, w) with y(xq) = y[lo] + w (y[lo+1] - y[lo]); held constant beyond the ends.
    """
    if xq <= p[start]:
        return 0, 0.0
    if xq >= p[start + n - 1]:
        return n - 2, 1.0
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if p[start + mid] <= xq:
            lo = mid
        else:
            hi = mid
    x0 = p[start + lo]
    return lo, (xq - x0) / (p[start + hi] - x0)


@jit
def throttle_fraction(u):
    """The throttle input u clamped to [0, 1] (1): shut at 0, full load at 1; a signal that
    undershoots or overshoots gives neither a pulling engine nor more than full load."""
    return min(max(u, 0.0), 1.0)


@jit
def engine_torque(t, theta_e, omega_e, throttle, p):
    """Mean and pulsating engine torque (T_m, T_p) in N m, seed eq. 1-3 corrected.

    T_m = throttle * T_full(omega_e), T_full = torque (constant) or a table of omega_e,
    the throttle clamped to [0, 1] (throttle_fraction).
    crank_angle phasing:  T_p = sum_k A_k cos(order_k theta_e + phi_k)
    time phasing (seed):  T_p = sum_k A_k cos(n_k omega_p t + phi_k),
                          n_k = order_k / (z/2), omega_p = (z/2) omega_ref.
    A_k = amplitudes, or a table of omega_e; times throttle if harmonic_load = throttle.
    """
    N = int(p[E_N])
    M = int(p[E_M])
    K = int(p[E_K])
    o_ord = E_HEAD
    o_phi = o_ord + N
    o_amp = o_phi + N
    o_tab = o_amp + N  # amplitude table: M speeds, then N columns of M amplitudes
    o_full = o_tab + M + N * M  # full-load table: K speeds, K torques
    if int(p[E_MODE]) == 0:
        T_full = p[E_TORQUE]
    else:
        T_full = interp_table(omega_e, p, o_full, K)
    throttle = throttle_fraction(throttle)
    T_m = throttle * T_full
    scale = throttle if int(p[E_HLOAD]) == 1 else 1.0
    lo = 0
    w = 0.0
    if M > 0:
        lo, w = bracket(omega_e, p, o_tab, M)
    time_form = int(p[E_PHASING]) == 1
    T_p = 0.0
    for k in range(N):
        if M > 0:
            c0 = o_tab + M + k * M
            A = p[c0 + lo] + w * (p[c0 + lo + 1] - p[c0 + lo])
        else:
            A = p[o_amp + k]
        if time_form:
            # harmonic n of the firing frequency; right only at constant speed
            arg = (p[o_ord + k] / p[E_FIRINGS]) * p[E_OMEGA_P] * t
        else:
            arg = p[o_ord + k] * theta_e
        T_p += scale * A * math.cos(arg + p[o_phi + k])
    return T_m, T_p


@jit
def engine_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    T_m, T_p = engine_torque(t, theta[a], omega[a], u[0], p)
    T = T_m + T_p
    tau[a] += T
    y[0] = T
    y[1] = T_m
    y[2] = omega[a]
    e[0] = 0.0
    e[1] = 0.0
    e[2] = T * omega[a]


def _amplitude_table(value, n_orders, field):
    """Rows [omega, A_1, ..., A_N] (omega in rad/s or a quantity, A in N m) -> (x, A[N, M])."""
    from ..core.units import to_si

    if not isinstance(value, (list, tuple)) or len(value) < 2:
        raise ParamError(field, "expected a list of at least two rows [omega, A_1, ..., A_N]")
    width = None
    xs, rows = [], []
    for i, row in enumerate(value):
        if not isinstance(row, (list, tuple)) or len(row) < 2:
            raise ParamError(f"{field}[{i}]", "expected a row [omega, A_1, ..., A_N]")
        if width is None:
            width = len(row)
        if len(row) != width:
            raise ParamError(f"{field}[{i}]", f"expected {width} entries like the first row")
        try:
            xs.append(to_si(row[0], "rad/s"))
            rows.append([to_si(v, "N*m") for v in row[1:]])
        except ValueError as exc:
            raise ParamError(f"{field}[{i}]", str(exc)) from None
    if n_orders is not None and width - 1 != n_orders:
        raise ParamError(field, f"rows have {width - 1} amplitudes but there are "
                         f"{n_orders} orders")
    if any(b <= a for a, b in zip(xs, xs[1:])):
        raise ParamError(field, "speeds must increase strictly")
    return np.array(xs), np.array(rows).T.copy()


class Engine(Block):
    name = "engine"
    summary = "Engine torque: mean torque plus firing harmonics by crank angle (seed eq. 1-3)."
    equation = (
        "T_e = T_m + T_p                                             (seed eq. 1)\n"
        "T_m = throttle * T_full(omega_e);  T_full = torque (constant) or table (full_load);\n"
        "    throttle clamped to [0, 1]\n"
        "crank_angle phasing (default, docs/physics.md 2):\n"
        "    T_p = sum_k A_k cos(order_k theta_e + phi_k)   (orders 2, 4, 6 for 4 cyl.)\n"
        "time phasing (the seed's printed eq. 2-3, for comparison):\n"
        "    T_p = sum_k A_k cos(n_k omega_p t + phi_k),  omega_p = (z/2) omega_ref,\n"
        "    n_k = order_k / (z/2); right only while omega_e = omega_ref (constant speed)\n"
        "A_k = amplitudes, or amplitude_table(omega_e) (linear, held at the ends);\n"
        "    times throttle if harmonic_load = throttle\n"
        "orders default to n z/2, n = 1..N (four-stroke: z/2 firings per revolution)\n"
        "torque +T_e on the flange; power supplied T_e * omega_e"
    )
    ports = (Flange("flange", "crankshaft / flywheel body"),)
    inputs = (Signal("throttle", "1", "load: scales the full-load torque (1 = full load, "
                     "0 = none; clamped to [0, 1]); a constant or a wired signal",
                     default=1.0),)
    params = (
        Param("mode", "1", "how the mean torque is given", default="constant", kind="choice",
              choices=ENGINE_MODES),
        Param("torque", "N*m", "full-load mean torque, speed independent (mode constant)",
              default=0.0, typical=(-5e4, 5e4)),
        Param("full_load", "", "full-load curve, rows [omega, T]: omega in rad/s (or "
              "\"2000 rpm\"), T in N m (mode full_load; linear, held at the ends); or a "
              "measured curve {file: ..., x: COLUMN, y: COLUMN}", default=None,
              kind="table"),
        Param("cylinders", "1", "number of cylinders z of the four-stroke engine (z/2 "
              "firings per revolution)", default=4, low=1, kind="int", typical=(1, 24)),
        Param("orders", "1", "crank-angle orders of the harmonics (default n z/2, "
              "n = 1..N)", default=None, low=0.0, low_open=True, kind="list",
              typical=(0.1, 100.0)),
        Param("amplitudes", "N*m", "harmonic amplitudes A_k, one per order", default=None,
              kind="list", typical=(-1e5, 1e5)),
        Param("phases", "rad", "harmonic phases phi_k, one per order (default 0)",
              default=None, kind="list"),
        Param("amplitude_table", "", "speed-dependent amplitudes, rows [omega, A_1, ..., "
              "A_N]: omega in rad/s (or \"rpm\"), A in N m; instead of amplitudes",
              default=None, kind="table"),
        Param("harmonic_load", "1", "fixed: amplitudes as given; throttle: amplitudes times "
              "throttle", default="fixed", kind="choice", choices=HARMONIC_LOADS),
        Param("phasing", "1", "phase of the harmonics: crank angle (right at any speed) or "
              "the seed's time form (right only at constant speed omega_ref)",
              default="crank_angle", kind="choice", choices=PHASINGS),
        Param("omega_ref", "rad/s", "constant crank speed omega_e of the time form "
              "(phasing time)", default=None, low=0.0, low_open=True, typical=(1.0, 1500.0)),
    )
    outputs = (
        Output("torque", "N*m", "engine torque T_e = T_m + T_p"),
        Output("mean_torque", "N*m", "mean torque T_m"),
        Output("speed", "rad/s", "crank speed omega_e"),
    )
    kernel = engine_kernel
    measured_tables = ("full_load",)

    @classmethod
    def resolve(cls, values):
        v = dict(values)
        if v["mode"] == "full_load":
            if v.get("full_load") is None:
                raise ParamError("full_load", "mode full_load needs a full_load table")
            v["_full_x"], v["_full_y"] = parse_table(v["full_load"], "rad/s", "N*m",
                                                     "full_load")
        orders = v.get("orders")
        amps = v.get("amplitudes")
        table = v.get("amplitude_table")
        if amps is not None and table is not None:
            raise ParamError("amplitude_table", "give amplitudes or amplitude_table, not both")
        n = None if orders is None else len(orders)
        if table is not None:
            v["_tab_x"], v["_tab_A"] = _amplitude_table(table, n, "amplitude_table")
            n = v["_tab_A"].shape[0]
        elif amps is not None:
            if n is not None and len(amps) != n:
                raise ParamError("amplitudes", f"{len(amps)} amplitudes for {n} orders")
            n = len(amps)
        elif n:
            raise ParamError("amplitudes", "orders are given without amplitudes "
                             "(or amplitude_table)")
        n = n or 0
        half_z = 0.5 * v["cylinders"]
        if orders is None:
            orders = [half_z * (i + 1) for i in range(n)]
        phases = v.get("phases")
        if phases is None:
            phases = [0.0] * n
        elif len(phases) != n:
            raise ParamError("phases", f"{len(phases)} phases for {n} harmonics")
        if v["phasing"] == "time" and v.get("omega_ref") is None:
            raise ParamError("omega_ref", "phasing time needs omega_ref (the constant speed)")
        v["_orders"] = [float(o) for o in orders]
        v["_phases"] = [float(f) for f in phases]
        return v

    @classmethod
    def excitation_orders(cls, values):
        """Its orders per crank revolution (an excitation of rattle response), or None."""
        return list(values["_orders"]) or None

    @classmethod
    def order_amplitudes(cls, values, omega, inputs):
        """U_k of the harmonics at crank speed ``omega`` and throttle ``inputs[0]``: the
        block's own law (:func:`engine_torque`: table, throttle, phases) sampled over the
        crank angle and fitted by least squares (exact: the law has this form)."""
        if values["phasing"] != "crank_angle":
            raise ParamError("phasing", "the forced response needs phasing crank_angle (the "
                             "time form is right only at omega_ref)")
        throttle = float(inputs[0]) if len(inputs) else 1.0
        return harmonic_fit(values["_orders"], cls.pack(values), omega, throttle)

    @classmethod
    def orders_off(cls, values):
        zeros = ", ".join("0" for _ in values["_orders"])
        return {"amplitude_table": "null", "amplitudes": f"[{zeros}]"}

    @classmethod
    def pack(cls, values):
        half_z = 0.5 * values["cylinders"]
        omega_ref = values.get("omega_ref")
        omega_p = half_z * omega_ref if omega_ref is not None else 0.0
        orders = values["_orders"]
        n = len(orders)
        tab_x = values.get("_tab_x", np.zeros(0))
        tab_A = values.get("_tab_A", np.zeros((n, 0)))
        full_x = values.get("_full_x", np.zeros(0))
        full_y = values.get("_full_y", np.zeros(0))
        amps = values.get("amplitudes") if values.get("amplitude_table") is None else None
        head = [float(ENGINE_MODES.index(values["mode"])), values["torque"],
                float(PHASINGS.index(values["phasing"])), omega_p, half_z,
                float(HARMONIC_LOADS.index(values["harmonic_load"])), float(n),
                float(len(tab_x)), float(len(full_x))]
        parts = [head, orders, values["_phases"], amps if amps is not None else [0.0] * n,
                 tab_x, tab_A.ravel(), full_x, full_y]
        return np.concatenate([np.asarray(a, dtype=np.float64).ravel() for a in parts])


def harmonic_fit(orders, p, omega_e, throttle, samples=64):
    """Complex amplitudes U_k (N m) of the engine's pulsating torque at crank speed omega_e:
    :func:`engine_torque` sampled over four revolutions (``samples`` per unit of the highest
    order) and fitted with sum_k Re(U_k e^(i o_k theta)) by least squares; a ParamError
    where the law is not such a sum (residual above 1e-9 of the torque)."""
    orders = np.asarray(orders, dtype=float)
    if not orders.size:
        return np.zeros(0, complex)
    span = 4.0 * 2.0 * np.pi  # whole periods of every order that is a multiple of 1/4
    n = int(samples * max(1.0, orders.max()) * 4) + 1
    theta = np.linspace(0.0, span, n, endpoint=False)
    T = np.array([engine_torque(0.0, th, omega_e, throttle, p)[1] for th in theta])
    M = np.hstack([np.cos(np.outer(theta, orders)), -np.sin(np.outer(theta, orders))])
    coef, *_ = np.linalg.lstsq(M, T, rcond=None)
    resid = np.max(np.abs(M @ coef - T))
    if resid > 1e-9 * max(np.max(np.abs(T)), 1e-300):
        raise ParamError("orders", f"the pulsating torque at {omega_e:.6g} rad/s is not a "
                         f"sum of its orders (residual {resid:.3g} N m)")
    k = len(orders)
    return coef[:k] + 1j * coef[k:]


# ---------------------------------------------------------------------------------------
SPEED_MODES = ("constant", "time_table", "ramp")
S_MODE, S_OMEGA, S_OMEGA0, S_OMEGA1, S_T0, S_T1, S_K, S_C, S_WN, S_ZETA, S_N = range(11)
S_HEAD = 11


@jit
def reference_speed(t, p):
    """omega_ref(t) in rad/s: constant, table of t (linear, held at the ends), or a ramp
    omega0 -> omega1 over t0..t1 (held before and after)."""
    mode = int(p[S_MODE])
    if mode == 0:
        return p[S_OMEGA]
    if mode == 1:
        return interp_table(t, p, S_HEAD, int(p[S_N]))
    t0 = p[S_T0]
    t1 = p[S_T1]
    if t <= t0:
        return p[S_OMEGA0]
    if t >= t1:
        return p[S_OMEGA1]
    return p[S_OMEGA0] + (p[S_OMEGA1] - p[S_OMEGA0]) * (t - t0) / (t1 - t0)


@jit
def tracking_gains(p):
    """(k, c) of the tracking coupling: given, or from the flange inertia J (last entry of
    p): k = J w_n^2, c = 2 zeta sqrt(k J)."""
    J = p[p.shape[0] - 1]
    k = p[S_K]
    if math.isnan(k):
        k = J * p[S_WN] * p[S_WN]
    c = p[S_C]
    if math.isnan(c):
        c = 2.0 * p[S_ZETA] * math.sqrt(k * J)
    return k, c


@jit
def speed_source_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    w_ref = reference_speed(t, p)
    k, c = tracking_gains(p)
    twist = x[0]  # theta_ref - theta
    rate = w_ref - omega[a]
    dx[0] = rate
    T = k * twist + c * rate
    tau[a] += T
    y[0] = T
    y[1] = w_ref
    y[2] = twist
    # spring stores 1/2 k twist^2, damper dissipates c rate^2; the source's power is
    # T omega_ref, so that supplied - dissipated - d(stored)/dt = T omega (into the body)
    e[0] = 0.5 * k * twist * twist
    e[1] = c * rate * rate
    e[2] = T * w_ref


class SpeedSource(Block):
    name = "speed_source"
    summary = "Prescribed speed drive (dynamometer): stiff spring-damper tracking omega_ref(t)."
    equation = (
        "theta_ref(t) = theta(0) + integral of omega_ref;  state twist = theta_ref - theta\n"
        "d(twist)/dt = omega_ref(t) - omega\n"
        "T = k twist + c (omega_ref - omega)   on the flange\n"
        "omega_ref: constant omega | table of t | ramp omega0 -> omega1 over t0..t1\n"
        "k, c given, or from the flange inertia J: k = J w_n^2, c = 2 zeta sqrt(k J),\n"
        "    w_n = 2 pi tracking_frequency\n"
        "energy: stored 1/2 k twist^2, dissipated c (omega_ref - omega)^2,\n"
        "    supplied T omega_ref\n"
        "On a body J alone this is a second-order tracking loop with natural frequency\n"
        "sqrt(k/J) and damping ratio c / (2 sqrt(k J)). Its time constant must be much\n"
        "shorter than the dynamics of interest (the drive is then stiff), but it limits an\n"
        "explicit solver's step to about 3 / w_n (and about 3 J / c when overdamped);\n"
        "under a load torque T_L the drive lags by T_L / k in angle."
    )
    ports = (Flange("flange", "driven body"),)
    params = (
        Param("mode", "1", "how omega_ref is given", default="constant", kind="choice",
              choices=SPEED_MODES),
        Param("omega", "rad/s", "constant reference speed (mode constant)", default=0.0,
              typical=(-2100.0, 2100.0)),
        Param("table", "", "rows [t, omega]: t in s, omega in rad/s or \"rpm\" (mode "
              "time_table; linear, held at the ends); or a measured trace {file: ..., x: COLUMN, "
              "y: COLUMN}", default=None, kind="table"),
        Param("omega0", "rad/s", "ramp start speed (mode ramp)", default=0.0,
              typical=(-2100.0, 2100.0)),
        Param("omega1", "rad/s", "ramp end speed (mode ramp)", default=0.0,
              typical=(-2100.0, 2100.0)),
        Param("t0", "s", "ramp start time (mode ramp)", default=0.0),
        Param("t1", "s", "ramp end time (mode ramp), > t0", default=None),
        Param("k", "N*m/rad", "tracking stiffness (default J w_n^2 from the flange inertia)",
              default=None, low=0.0),
        Param("c", "N*m*s/rad", "tracking damping (default 2 zeta sqrt(k J))", default=None,
              low=0.0),
        Param("tracking_frequency", "Hz", "natural frequency w_n / (2 pi) of the tracking "
              "loop when k is not given", default=200.0, low=0.0, low_open=True,
              typical=(0.1, 1e4)),
        Param("damping_ratio", "1", "damping ratio zeta of the tracking loop when c is not "
              "given", default=1.0, low=0.0, typical=(0.05, 10.0)),
    )
    states = (State("twist", "rad", "theta_ref - theta (0 at the start: the drive starts "
                    "relaxed)", scale=1e-3),)
    outputs = (
        Output("torque", "N*m", "drive torque T on the flange"),
        Output("omega_ref", "rad/s", "reference speed omega_ref(t)"),
        Output("twist", "rad", "tracking lag theta_ref - theta"),
    )
    kernel = speed_source_kernel
    port_inertia = True
    measured_tables = ("table",)

    @classmethod
    def resolve(cls, values):
        v = dict(values)
        if v["mode"] == "time_table":
            if v.get("table") is None:
                raise ParamError("table", "mode time_table needs a table")
            v["_x"], v["_y"] = parse_table(v["table"], "s", "rad/s", "table")
        elif v["mode"] == "ramp":
            if v.get("t1") is None:
                raise ParamError("t1", "mode ramp needs t1")
            if not v["t1"] > v["t0"]:
                raise ParamError("t1", "t1 must be after t0")
        return v

    @classmethod
    def pack(cls, values):
        def opt(key):  # an optional value packs as NaN ("derive it")
            return math.nan if values.get(key) is None else float(values[key])

        head = [float(SPEED_MODES.index(values["mode"])), values["omega"], values["omega0"],
                values["omega1"], values["t0"], opt("t1"), opt("k"), opt("c"),
                2.0 * math.pi * values["tracking_frequency"], values["damping_ratio"]]
        xs = values.get("_x", np.zeros(0))
        ys = values.get("_y", np.zeros(0))
        return np.concatenate([head, [float(len(xs))], xs, ys]).astype(np.float64)
