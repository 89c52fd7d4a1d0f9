"""Electric machine as a torque source at the mechanical level (docs/physics.md, section
"Electric machine"): a torque command limited by the torque-speed envelope, the current
loop's first-order response, torque ripple at orders of the electrical revolution, and a
constant efficiency for the electrical power.
"""
import math

import numpy as np

from ..core.block import Block, Flange, Output, Param, ParamError, Signal, State
from ..core.jit import jit

# packed head: peak torque, peak power, time constant, efficiency, pole pairs, harmonics
M_TMAX, M_PMAX, M_TAU, M_ETA, M_POLES, M_N = range(6)
M_HEAD = 6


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
    P_el = electrical_power(P, p[M_ETA])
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
        return v

    @classmethod
    def pack(cls, values):
        n = len(values["_orders"])
        head = [values["T_max"], values["P_max"], values["tau"], values["efficiency"],
                float(values["pole_pairs"]), float(n)]
        return np.array(head + values["_orders"] + values["_relative_amplitudes"]
                        + values["_phases"], dtype=np.float64)

    @classmethod
    def linearised_overrides(cls, name, values):
        """--set overrides that switch the ripple off for a linearisation (rattle modes)."""
        n = len(values["_orders"])
        return [f"{name}.ripple_amplitudes=[{', '.join('0' for _ in range(n))}]"] if n else []
