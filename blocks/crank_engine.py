"""Engine torque from the crank train (issue 12 item 2, docs/physics.md section 13): gas
torque of a cylinder-pressure table through the slider-crank, the inertia torque of the
reciprocating masses, and a friction mean effective pressure."""
import math

import numpy as np

from ..core.block import Block, Flange, Output, Param, ParamError, Signal
from ..core.jit import jit
from .crank_kinematics import closed_cycle_pressure, indicated_work, slider_crank
from .engine import throttle_fraction
from .sources import interp_table, parse_table

FOUR_PI = 4.0 * math.pi

# layout of the packed parameters: a fixed head, then firing angles, pressure table, full load
(C_Z, C_AREA, C_R, C_L, C_MREC, C_PCC, C_F0, C_FP, C_F1, C_F2, C_WS, C_TI0, C_PPEAK, C_VD,
 C_NT, C_NF) = range(16)
C_HEAD = 16


@jit
def friction_torque(omega, load, p):
    """T_f = z V_d FMEP / (4 pi) * clip(omega / omega_s, -1, 1), N m;
    FMEP = f0 + f_p load p_peak + f1 v_p + f2 v_p^2, v_p = 2 r |omega| / pi (mean piston speed)."""
    v_p = 2.0 * p[C_R] * abs(omega) / math.pi
    fmep = p[C_F0] + p[C_FP] * load * p[C_PPEAK] + (p[C_F1] + p[C_F2] * v_p) * v_p
    ramp = omega / p[C_WS]
    if ramp > 1.0:
        ramp = 1.0
    elif ramp < -1.0:
        ramp = -1.0
    return p[C_Z] * p[C_VD] * fmep / FOUR_PI * ramp


@jit
def pressure_load(omega, throttle, p):
    """load = throttle * s(omega), the throttle clamped to [0, 1]: the factor on the absolute
    pressure table (a negative one would be a negative absolute pressure). Without a
    full-load curve s = 1; with one, s makes the mean brake torque at throttle 1 equal
    T_full(omega): s = (T_full + c f(omega)) / (T_i0 - c f_p p_peak ramp), c = z V_d / (4 pi),
    f = (f0 + f1 v_p + f2 v_p^2) ramp (the load-free part of the friction)."""
    throttle = throttle_fraction(throttle)  # [0, 1]: no negative absolute pressure
    K = int(p[C_NF])
    if K == 0:
        return throttle
    z = int(p[C_Z])
    n = int(p[C_NT])
    o_full = C_HEAD + z + 2 * n
    T_full = interp_table(omega, p, o_full, K)
    T_f0 = friction_torque(omega, 0.0, p)  # load-free part
    T_fp = friction_torque(omega, 1.0, p) - T_f0  # per unit load
    return throttle * (T_full + T_f0) / (p[C_TI0] - T_fp)


@jit
def crank_torque(theta, omega, throttle, p):
    """(T_gas, T_inertia, T_friction, load) on the crank, N m, at crank angle theta (rad, 0 at
    the firing TDC of the first cylinder) and speed omega (rad/s):
    T_gas = sum_i (load p_tab(phi_i) - p_cc) A s'(x_i),  T_inertia = -sum_i m_rec s' s'' omega^2,
    x_i = theta - firing_i,  phi_i = x_i mod 4 pi (cycle angle of cylinder i)."""
    z = int(p[C_Z])
    n = int(p[C_NT])
    o_t = C_HEAD + z
    phi0 = p[o_t]
    r = p[C_R]
    l = p[C_L]
    A = p[C_AREA]
    load = pressure_load(omega, throttle, p)
    T_gas = 0.0
    T_in = 0.0
    for i in range(z):
        x = theta - p[C_HEAD + i]
        ds, dds = slider_crank(x, r, l)
        rel = x - phi0
        rel -= FOUR_PI * math.floor(rel / FOUR_PI)
        pc = interp_table(phi0 + rel, p, o_t, n)
        T_gas += (load * pc - p[C_PCC]) * A * ds
        T_in -= p[C_MREC] * ds * dds * omega * omega
    return T_gas, T_in, friction_torque(omega, load, p), load


@jit
def crank_engine_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    w = omega[a]
    T_gas, T_in, T_f, load = crank_torque(theta[a], w, u[0], p)
    T = T_gas + T_in - T_f
    tau[a] += T
    y[0] = T
    y[1] = T_gas
    y[2] = T_in
    y[3] = T_f
    y[4] = load * p[C_TI0] - T_f
    y[5] = w
    # gas and inertia torques supply power (the inertia part has zero mean over a cycle at
    # constant speed), friction dissipates it: supplied - dissipated = T omega
    e[0] = 0.0
    e[1] = T_f * w
    e[2] = (T_gas + T_in) * w


class CrankEngine(Block):
    name = "crank_engine"
    summary = ("Engine torque from the crank train: cylinder pressure through the "
               "slider-crank, reciprocating inertia torque, friction mean effective pressure.")
    equation = (
        "per cylinder i: x_i = theta - firing_i (crank angle from its TDC), phi_i = x_i mod 4 pi\n"
        "s(x) = r (1 - cos x) + l (1 - sqrt(1 - lambda^2 sin^2 x)),  lambda = r / l,\n"
        "    r = stroke / 2, l = con_rod;  s' = ds/dx, s'' = d^2 s/dx^2 (exact)\n"
        "T_gas = sum_i (load p_tab(phi_i) - p_crankcase) A s'(x_i),   A = pi bore^2 / 4\n"
        "T_inertia = -sum_i m_rec s'(x_i) s''(x_i) omega^2\n"
        "    (torque-only form: the term -m_rec s'^2 d(omega)/dt of the exact J(theta) equation\n"
        "    is left out; the rotating masses belong in the flywheel inertia)\n"
        "T_friction = z V_d FMEP / (4 pi) clip(omega / omega_stick, -1, 1),  V_d = A stroke\n"
        "    FMEP = fmep_0 + fmep_peak load p_peak + fmep_speed v_p + fmep_speed2 v_p^2,\n"
        "    v_p = stroke |omega| / pi (mean piston speed), p_peak = max p_tab\n"
        "T_e = T_gas + T_inertia - T_friction on the flange\n"
        "load = throttle (no full_load), or throttle * s(omega) with s chosen so that the\n"
        "    cycle mean at throttle 1 is full_load(omega); throttle clamped to [0, 1]\n"
        "cycle mean: T_mean = load z W / (4 pi) - T_friction,  W = closed integral p_tab dV\n"
        "p_tab: pressure_table, or a default closed-cycle curve (polytropic compression and\n"
        "    expansion with exponent n_poly, Wiebe burn, valves at the dead centres) whose\n"
        "    net indicated mean effective pressure is imep\n"
        "power supplied (T_gas + T_inertia) omega, dissipated T_friction omega"
    )
    ports = (Flange("flange", "crankshaft / flywheel body (its J holds crank, flywheel and "
                    "the rotating con-rod masses)"),)
    inputs = (Signal("throttle", "1", "load: factor on the absolute cylinder pressure (an SI "
                     "engine's pressure scales with the manifold pressure; 1 = full load, 0 = "
                     "none; clamped to [0, 1])",
                     default=1.0),)
    params = (
        Param("cylinders", "1", "number of cylinders z (four-stroke)", default=4, low=1,
              kind="int", typical=(1, 24)),
        Param("bore", "m", "cylinder bore", low=0.0, low_open=True, typical=(0.02, 1.0)),
        Param("stroke", "m", "piston stroke = 2 r (crank radius r)", low=0.0, low_open=True,
              typical=(0.02, 3.0)),
        Param("con_rod", "m", "con-rod length l between pin centres, > stroke / 2", low=0.0,
              low_open=True, typical=(0.04, 6.0)),
        Param("m_rec", "kg", "reciprocating mass per cylinder at the piston pin (piston, "
              "rings, pin, small-end share of the con-rod)", low=0.0, typical=(0.01, 5e3)),
        Param("firing_angles", "rad", "crank angle of each cylinder's firing TDC (default "
              "k 4 pi / z, k = 0..z-1: even firing; in-line four 1-3-4-2: cylinders 1-4 at "
              "0, 540, 180, 360 deg)", default=None, kind="list",
              typical=(-4 * math.pi, 4 * math.pi)),
        Param("pressure_table", "", "cylinder pressure over the cycle, rows [phi, p]: phi "
              "cycle angle in rad (or \"deg\") from the firing TDC, spanning exactly 720 deg, "
              "the last p equal to the first; p absolute in Pa (or \"bar\"); linear between "
              "rows. Default: the closed-cycle curve below", default=None, kind="table"),
        Param("p_crankcase", "Pa", "pressure under the piston", default=101325.0, low=0.0,
              typical=(5e4, 3e5)),
        Param("compression_ratio", "1", "geometric compression ratio (default curve)",
              default=10.5, low=1.0, low_open=True, typical=(4.0, 30.0)),
        Param("imep", "Pa", "net indicated mean effective pressure of the default curve at "
              "load 1", default=12.0e5, low=0.0, low_open=True, typical=(5e4, 5e6)),
        Param("p_intake", "Pa", "intake pressure, = pressure at IVC (default curve)",
              default=1.0e5, low=0.0, low_open=True, typical=(2e4, 5e5)),
        Param("p_exhaust", "Pa", "exhaust-stroke pressure (default curve)", default=1.05e5,
              low=0.0, low_open=True, typical=(5e4, 6e5)),
        Param("n_poly", "1", "polytropic exponent of compression, burn and expansion "
              "(default curve)", default=1.3, low=1.0, low_open=True, typical=(1.05, 1.7)),
        Param("burn_start", "rad", "start of combustion, cycle angle (negative: before the "
              "firing TDC), while the valves are closed: from IVC (-180 deg) to before EVO "
              "(180 deg) (default curve)", default=math.radians(-15.0), low=-math.pi,
              high=math.pi, high_open=True, typical=(-math.pi / 3, math.pi / 3)),
        Param("burn_duration", "rad", "Wiebe burn duration (default curve); the burn ends by "
              "EVO: burn_start + burn_duration <= 180 deg", default=math.radians(50.0),
              low=0.0, low_open=True, high=2.0 * math.pi, typical=(0.05, 2.1)),
        Param("wiebe_a", "1", "Wiebe efficiency parameter a (default curve)", default=5.0,
              low=0.0, low_open=True, typical=(1.0, 10.0)),
        Param("wiebe_m", "1", "Wiebe form factor m (default curve)", default=2.0, low=0.0,
              typical=(0.1, 5.0)),
        Param("full_load", "", "optional full-load brake torque curve, rows [omega, T]: "
              "omega in rad/s (or \"rpm\"), T in N m; scales the pressure so that the cycle "
              "mean at throttle 1 follows it", default=None, kind="table"),
        Param("fmep_0", "Pa", "friction mean effective pressure, constant part",
              default=0.6e5, low=0.0, typical=(1e4, 5e5)),
        Param("fmep_peak", "1", "FMEP per unit peak cylinder pressure (Chen-Flynn term)",
              default=0.0, low=0.0, typical=(1e-4, 0.1)),
        Param("fmep_speed", "Pa*s/m", "FMEP per unit mean piston speed", default=0.05e5,
              low=0.0, typical=(100.0, 5e4)),
        Param("fmep_speed2", "Pa*s^2/m^2", "FMEP per unit mean piston speed squared",
              default=0.0008e5, low=0.0, typical=(1.0, 1e3)),
        Param("omega_stick", "rad/s", "below this speed the friction torque falls linearly "
              "to 0 (so it never drives the crank)", default=10.0, low=0.0, low_open=True,
              typical=(0.1, 100.0)),
    )
    outputs = (
        Output("torque", "N*m", "engine torque T_e on the flange"),
        Output("gas_torque", "N*m", "gas torque T_gas"),
        Output("inertia_torque", "N*m", "reciprocating inertia torque T_inertia"),
        Output("friction_torque", "N*m", "friction torque T_friction"),
        Output("mean_torque", "N*m", "cycle-mean torque at this speed and load"),
        Output("speed", "rad/s", "crank speed omega"),
    )
    kernel = crank_engine_kernel

    @classmethod
    def resolve(cls, values):
        v = dict(values)
        z = v["cylinders"]
        r = 0.5 * v["stroke"]
        if not v["con_rod"] > r:
            raise ParamError("con_rod", f"con_rod {v['con_rod']:g} m must be longer than the "
                             f"crank radius stroke / 2 = {r:g} m")
        firing = v.get("firing_angles")
        if firing is None:
            firing = [k * FOUR_PI / z for k in range(z)]
        elif len(firing) != z:
            raise ParamError("firing_angles", f"{len(firing)} firing angles for {z} cylinders")
        v["_firing"] = [float(a) for a in firing]
        if v.get("pressure_table") is None:
            end = v["burn_start"] + v["burn_duration"]
            if end > math.pi * (1.0 + 1e-12):  # the heat after EVO would be lost
                raise ParamError("burn_duration", f"the burn ends at {math.degrees(end):g} deg "
                                 f"(burn_start {math.degrees(v['burn_start']):g} deg + "
                                 f"burn_duration {math.degrees(v['burn_duration']):g} deg), "
                                 f"after the exhaust opens at 180 deg (EVO)",
                                 also=("burn_start",))
            try:
                phi, p, Q = closed_cycle_pressure(
                    v["bore"], r, v["con_rod"], v["compression_ratio"], v["p_intake"],
                    v["p_exhaust"], v["n_poly"], v["burn_start"], v["burn_duration"],
                    v["wiebe_a"], v["wiebe_m"], v["imep"])
            except ParamError:
                raise
            except ValueError as exc:
                raise ParamError("imep", str(exc)) from None
            v["_heat_release"] = Q
        else:
            phi, p = parse_table(v["pressure_table"], "rad", "Pa", "pressure_table")
            if abs((phi[-1] - phi[0]) - FOUR_PI) > 1e-9:
                raise ParamError("pressure_table", "the cycle angles must span exactly 720 deg"
                                 f" (they span {math.degrees(phi[-1] - phi[0]):g} deg)")
            if p[-1] != p[0]:
                raise ParamError("pressure_table", "the last pressure must repeat the first "
                                 "(the cycle is periodic)")
            if np.any(p < 0.0):
                raise ParamError("pressure_table", "pressures are absolute and must be >= 0")
        v["_phi"], v["_p"] = np.asarray(phi, float), np.asarray(p, float)
        W = indicated_work(phi, p, v["bore"], r, v["con_rod"])
        v["_work"] = W
        v["_T_i0"] = z * W / FOUR_PI
        if v.get("full_load") is not None:
            v["_full_x"], v["_full_y"] = parse_table(v["full_load"], "rad/s", "N*m",
                                                     "full_load")
            V_d = 0.25 * math.pi * v["bore"] ** 2 * v["stroke"]
            T_fp = z * V_d * v["fmep_peak"] * float(np.max(p)) / FOUR_PI
            if not v["_T_i0"] > T_fp:
                raise ParamError("full_load", "the pressure table does no net work against "
                                 "its peak-pressure friction; full_load cannot scale it")
        return v

    @classmethod
    def pack(cls, values):
        z = values["cylinders"]
        phi, p = values["_phi"], values["_p"]
        full_x = values.get("_full_x", np.zeros(0))
        full_y = values.get("_full_y", np.zeros(0))
        A = 0.25 * math.pi * values["bore"] ** 2
        head = [float(z), A, 0.5 * values["stroke"], values["con_rod"], values["m_rec"],
                values["p_crankcase"], values["fmep_0"], values["fmep_peak"],
                values["fmep_speed"], values["fmep_speed2"], values["omega_stick"],
                values["_T_i0"], float(np.max(p)), A * values["stroke"], float(len(phi)),
                float(len(full_x))]
        parts = [head, values["_firing"], phi, p, full_x, full_y]
        return np.concatenate([np.asarray(a, dtype=np.float64).ravel() for a in parts])
