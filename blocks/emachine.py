"""Electric machine as a torque source at the mechanical level (docs/physics.md, section
"Electric machine"): a torque command limited by the torque-speed envelope, the current
loop's first-order response, torque ripple at orders of the electrical revolution, and a
constant efficiency for the electrical power.
"""
import math

import numpy as np

from ..core.block import Block, Flange, Output, Param, ParamError, Signal, State
from ..core.jit import jit
from .engine import bracket

# packed head: peak torque, peak power, time constant, efficiency, pole pairs, harmonics,
# the efficiency map's speeds and torques; then the ripple (orders, amplitudes, phases),
# then the map (speeds, torques, efficiencies row by row: one row per speed)
M_TMAX, M_PMAX, M_TAU, M_ETA, M_POLES, M_N, M_NW, M_NT = range(8)
M_HEAD = 8


@jit
def envelope(omega, T_max, P_max):
    """T_lim = T_max up to the base speed omega_b = P_max / T_max, P_max / |omega| above."""
    w = abs(omega)
    if w * T_max <= P_max:
        return T_max
    return P_max / w


@jit
def ripple(theta, p):
    """sum_k a_k cos(o_k theta + phi_k): o_k = p k_e the mechanical orders (per revolution
    of the rotor) of the electrical orders k_e, a_k relative to the torque."""
    n = int(p[M_N])
    o_ord = M_HEAD
    o_amp = o_ord + n
    o_phi = o_amp + n
    r = 0.0
    for i in range(n):
        r += p[o_amp + i] * math.cos(p[o_ord + i] * theta + p[o_phi + i])
    return r


@jit
def efficiency(omega, T_air, p):
    """eta: the constant, or the map's bilinear interpolation at (|omega|, |T_air|), held
    at its edges."""
    nw = int(p[M_NW])
    if nw == 0:
        return p[M_ETA]
    nt = int(p[M_NT])
    o_w = M_HEAD + 3 * int(p[M_N])
    o_t = o_w + nw
    o_e = o_t + nt
    i, a = bracket(abs(omega), p, o_w, nw)
    j, b = bracket(abs(T_air), p, o_t, nt)
    e00 = p[o_e + i * nt + j]
    e01 = p[o_e + i * nt + j + 1]
    e10 = p[o_e + (i + 1) * nt + j]
    e11 = p[o_e + (i + 1) * nt + j + 1]
    return (1.0 - a) * ((1.0 - b) * e00 + b * e01) + a * ((1.0 - b) * e10 + b * e11)


@jit
def electrical_power(P, eta):
    """Electrical power drawn (W): P / eta motoring (P > 0), eta P generating."""
    if P >= 0.0:
        return P / eta
    return P * eta


@jit
def machine_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    w = omega[a]
    T_lim = envelope(w, p[M_TMAX], p[M_PMAX])
    T_cmd = u[0] + u[1] * p[M_TMAX]
    T_dem = min(max(T_cmd, -T_lim), T_lim)
    T_air = x[0]
    dx[0] = (T_dem - T_air) / p[M_TAU]
    T = T_air * (1.0 + ripple(theta[a], p))
    tau[a] += T
    P = T * w
    P_el = electrical_power(P, efficiency(w, T_air, p))
    y[0] = T
    y[1] = T_air
    y[2] = T_dem
    y[3] = T_lim
    y[4] = P
    y[5] = P_el
    y[6] = P_el - P
    e[0] = 0.0
    e[1] = 0.0
    e[2] = P


class ElectricMachine(Block):
    name = "electric_machine"
    summary = ("Electric machine (PMSM) as a torque source: torque command, torque-speed "
               "envelope, first-order torque response, ripple at electrical orders, "
               "constant efficiency.")
    equation = (
        "envelope: T_lim(omega) = T_max for |omega| <= omega_b = P_max / T_max,\n"
        "          P_max / |omega| above (constant power); the same when generating\n"
        "command:  T_cmd = torque_command + fraction T_max (either input, or both)\n"
        "demand:   T_dem = clamp(T_cmd, -T_lim, T_lim)\n"
        "current loop: dT_air/dt = (T_dem - T_air) / tau   (state T_air)\n"
        "ripple:   T = T_air (1 + sum_k a_k cos(p k_k theta + phi_k)), k_k the electrical\n"
        "          orders (6, 12 for a sinusoidally fed machine), p the pole pairs: orders\n"
        "          p k_k per rotor revolution, frequencies p k_k omega / 2 pi\n"
        "torque +T on the rotor (reaction on the housing); power supplied P = T omega\n"
        "electrical power P_el = P / eta motoring (P >= 0), eta P generating; loss P_el - P\n"
        "    eta constant, or a map eta(|omega|, |T_air|), bilinear, held at its edges\n"
        "    (the electrical side is outside the mechanical energy ledger)"
    )
    ports = (Flange("flange", "the rotor's body"),)
    inputs = (Signal("torque_command", "N*m", "torque command (N m): a constant, or a "
                     "torque signal", default=0.0),
              Signal("fraction", "1", "torque command as a fraction of T_max, e.g. from a "
                     "signal_table of the driver's pedal map (> 1 asks past the peak, < 0 "
                     "regenerates)", default=0.0))
    params = (
        Param("T_max", "N*m", "peak torque below the base speed", low=0.0, low_open=True,
              typical=(0.1, 5000.0)),
        Param("P_max", "W", "peak power above the base speed", low=0.0, low_open=True,
              typical=(100.0, 1e6)),
        Param("tau", "s", "time constant of the torque response (current loop)",
              default=2e-3, low=0.0, low_open=True, typical=(1e-5, 0.1)),
        Param("efficiency", "1", "constant efficiency eta of the conversion", default=1.0,
              low=0.0, high=1.0, low_open=True, typical=(0.5, 1.0)),
        Param("pole_pairs", "1", "pole pairs p: the electrical angle is p theta", default=4,
              low=1, kind="int", typical=(1, 24)),
        Param("ripple_orders", "1", "electrical orders k of the torque ripple (default 6, "
              "12: the 6th and 12th harmonics of a sinusoidally fed machine)",
              default=None, low=0.0, low_open=True, kind="list", typical=(1.0, 96.0)),
        Param("ripple_amplitudes", "1", "relative amplitudes a_k of the ripple, one per "
              "order, a fraction of the torque (a few 1e-2; default none: no ripple)",
              default=None, kind="list", typical=(-0.3, 0.3)),
        Param("ripple_phases", "rad", "phases phi_k of the ripple, one per order "
              "(default 0)", default=None, kind="list"),
        Param("efficiency_map", "", "efficiency eta(|omega|, |T_air|) instead of the "
              "constant: {speed: [...] (rad/s, or \"rpm\"), torque: [...] (N m), "
              "efficiency: [[...], ...] one row per speed, one column per torque}, both "
              "axes increasing from >= 0; bilinear, held at the edges", default=None,
              kind="table"),
    )
    states = (State("T_air", "N*m", "air-gap torque T_air (before the ripple)", scale=100.0),)
    outputs = (
        Output("torque", "N*m", "torque on the rotor T (with ripple)"),
        Output("air_gap_torque", "N*m", "mean air-gap torque T_air (the lagged demand)"),
        Output("demand", "N*m", "command limited by the envelope T_dem"),
        Output("limit", "N*m", "envelope T_lim(omega)"),
        Output("mechanical_power", "W", "mechanical power T omega"),
        Output("electrical_power", "W", "electrical power P_el (drawn > 0, fed back < 0)"),
        Output("loss", "W", "conversion loss P_el - P >= 0"),
    )
    kernel = machine_kernel
    feedthrough = False  # the outputs follow the command through the lag state

    @classmethod
    def resolve(cls, values):
        v = dict(values)
        amps = v.get("ripple_amplitudes")
        orders = v.get("ripple_orders")
        if amps is None:
            if orders is not None:
                raise ParamError("ripple_amplitudes", "ripple_orders are given without "
                                 "ripple_amplitudes")
            orders, amps = [], []
        elif orders is None:
            orders = [6.0 * (i + 1) for i in range(len(amps))]
        if len(orders) != len(amps):
            raise ParamError("ripple_amplitudes", f"{len(amps)} ripple amplitudes for "
                             f"{len(orders)} ripple orders")
        phases = v.get("ripple_phases")
        if phases is None:
            phases = [0.0] * len(amps)
        elif len(phases) != len(amps):
            raise ParamError("ripple_phases", f"{len(phases)} phases for {len(amps)} "
                             "ripple orders")
        p = v["pole_pairs"]
        # the order excitation, declared as the engine's: mechanical orders of the flange
        # body (per revolution), their phases, and the amplitudes relative to the torque
        v["_orders"] = [float(p * k) for k in orders]
        v["_phases"] = [float(f) for f in phases]
        v["_relative_amplitudes"] = [float(a) for a in amps]
        v["_base_speed"] = v["P_max"] / v["T_max"]
        v["_map"] = efficiency_map(v.get("efficiency_map"))
        return v

    @classmethod
    def pack(cls, values):
        n = len(values["_orders"])
        w, T, eta = values["_map"]
        head = [values["T_max"], values["P_max"], values["tau"], values["efficiency"],
                float(values["pole_pairs"]), float(n), float(len(w)), float(len(T))]
        return np.concatenate([np.asarray(a, dtype=np.float64).ravel() for a in (
            head, values["_orders"], values["_relative_amplitudes"], values["_phases"],
            w, T, eta)])

    @classmethod
    def excitation_orders(cls, values):
        """The ripple's orders per mechanical revolution (p k): ``rattle response`` takes
        the machine as an order excitation."""
        return list(values["_orders"]) or None

    @classmethod
    def order_amplitudes(cls, values, omega, inputs):
        """U_k = T_air a_k exp(i phi_k): the ripple on the steady air-gap torque, the
        command (``inputs``: torque_command, fraction) held within the envelope at
        ``omega``."""
        T_lim = envelope(float(omega), values["T_max"], values["P_max"])
        T_cmd = float(inputs[0]) + float(inputs[1]) * values["T_max"]
        T_air = min(max(T_cmd, -T_lim), T_lim)
        return (T_air * np.array(values["_relative_amplitudes"], float)
                * np.exp(1j * np.array(values["_phases"], float)))

    @classmethod
    def orders_off(cls, values):
        return {"ripple_amplitudes": "[" + ", ".join("0" for _ in values["_orders"]) + "]"}

    @classmethod
    def linearised_overrides(cls, name, values):
        """--set overrides that switch the ripple off for a linearisation (rattle modes)."""
        n = len(values["_orders"])
        return [f"{name}.ripple_amplitudes=[{', '.join('0' for _ in range(n))}]"] if n else []


def efficiency_map(raw):
    """(speeds rad/s, torques N m, eta grid) of an efficiency map, empty arrays without
    one; ParamError for a malformed map."""
    from ..core.units import to_si

    field = "efficiency_map"
    if raw is None:
        return np.zeros(0), np.zeros(0), np.zeros((0, 0))
    if not isinstance(raw, dict) or set(raw) != {"speed", "torque", "efficiency"}:
        raise ParamError(field, "expected {speed: [...], torque: [...], efficiency: "
                         "[[...], ...]}")
    axes = []
    for key, unit in (("speed", "rad/s"), ("torque", "N*m")):
        vals = raw[key]
        if not isinstance(vals, (list, tuple)) or len(vals) < 2:
            raise ParamError(f"{field}.{key}", "expected a list of at least two values")
        try:
            x = np.array([to_si(a, unit) for a in vals])
        except ValueError as exc:
            raise ParamError(f"{field}.{key}", str(exc)) from None
        if x[0] < 0.0 or np.any(np.diff(x) <= 0.0):
            raise ParamError(f"{field}.{key}", "values must start at >= 0 and increase "
                             "strictly (the map is of |omega| and |T|)")
        axes.append(x)
    try:
        eta = np.array(raw["efficiency"], dtype=float)
    except (TypeError, ValueError):
        raise ParamError(f"{field}.efficiency", "expected rows of numbers") from None
    shape = (len(axes[0]), len(axes[1]))
    if eta.shape != shape:
        raise ParamError(f"{field}.efficiency", f"expected {shape[0]} rows (one per speed) "
                         f"of {shape[1]} values (one per torque), got shape {eta.shape}")
    if not (np.all(eta > 0.0) and np.all(eta <= 1.0)):
        raise ParamError(f"{field}.efficiency", "every efficiency must lie in (0, 1]")
    return axes[0], axes[1], eta
