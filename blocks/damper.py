"""Clutch torsional damper: multi-stage piecewise-linear spring with a hysteresis (friction)
torque per stage and an end stop (seed section 1.2, Fig. 2; docs/physics.md section 3).

The characteristic is stored as one piecewise-linear curve over the whole relative angle
axis: nodes x_0 < ... < x_m (one of them at phi = 0), the spring torque T_j at each node, the
spring energy V_j = integral_0^x_j T_spring dphi at each node, and per segment the hysteresis
torque at its two ends (constant for stage tables, linear for a measured curve). Beyond the
end nodes the spring continues with the end-stop stiffness.

Hysteresis laws. ``tanh`` regularises Coulomb friction with a speed scale omega_eps: simple,
no state, but below omega_eps it is a viscous damper T_h / omega_eps, so a torque below T_h
makes the damper creep at omega_eps artanh(T / T_h) instead of sticking. ``elastoplastic``
(Dupont, Hayward, Armstrong & Altpeter 2002, IEEE TAC 47(5)) gives the friction a bristle
deflection z that is purely elastic below the breakaway deflection, so it really sticks (no
drift under any motion that keeps |z| below breakaway), and tends to Coulomb friction as
z_max -> 0. The Dahl law dz/dt = phidot (1 - sign(phidot) z / z_ss) was not chosen: it slips
a little at every deflection, so a small oscillating torque ratchets the damper along.

One bristle stiffness k_h = max T_h / z_max serves all stages: the bristle energy k_h z^2 / 2
is then a function of z alone, and the energy balance stays exact when phi crosses a knee
where T_h jumps (a stage-wise k_h would change the stored energy with no work done). A stage
with a smaller T_h slides at z_ss = T_h / k_h; while it slides, z relaxes at the rate
|phidot| / z_ss, which limits an explicit step: choose z_max for the smallest T_h that slides
fast.
"""
import math

import numpy as np
from ..core.jit import jit

from ..core.block import Block, Flange, Output, Param, ParamError, State

MODELS = ("elastoplastic", "tanh")
ELASTOPLASTIC, TANH = 0, 1

# packed layout: header, then x[N], T[N], V[N], hL[N-1], hR[N-1]
P_MODEL, P_EPS, P_KH, P_BETA, P_KLEFT, P_KRIGHT, P_CSTOP, P_N, P_IZERO = range(9)
HEAD = 9


@jit
def characteristic(phi, p):
    """Spring torque, spring energy, hysteresis-torque level, stage and stop penetration.

    In segment j (x_j <= phi < x_j+1, s = (phi - x_j) / (x_j+1 - x_j)):
        T_spring = T_j + (T_j+1 - T_j) s,  V = V_j + (phi - x_j) (T_j + T_spring) / 2,
        T_h = hL_j + (hR_j - hL_j) s.
    Beyond the end nodes (d = phi - x_end): T_spring = T_end + k_stop d,
        V = V_end + T_end d + k_stop d^2 / 2, T_h held at its end value, penetration d.
    stage: signed index of the segment counted outward from phi = 0 (+1, +2, ... drive,
    -1, -2, ... coast; the end stop is +-(number of segments on that side + 1)); 0 at phi = 0.
    A knee belongs to the stage beyond it (the outer one) on both sides.
    """
    n = int(p[P_N])
    iz = int(p[P_IZERO])
    ox = HEAD
    oT = HEAD + n
    oV = HEAD + 2 * n
    oL = HEAD + 3 * n
    oR = HEAD + 4 * n - 1
    if phi >= p[ox + n - 1]:
        d = phi - p[ox + n - 1]
        k = p[P_KRIGHT]
        Tn = p[oT + n - 1]
        return (Tn + k * d, p[oV + n - 1] + Tn * d + 0.5 * k * d * d, p[oR + n - 2],
                float(n - iz), d)
    if phi <= p[ox]:
        d = phi - p[ox]
        k = p[P_KLEFT]
        T0 = p[oT]
        # a knee belongs to the outer stage: phi == x_0 is on the stop
        return (T0 + k * d, p[oV] + T0 * d + 0.5 * k * d * d, p[oL], -float(iz + 1), d)
    lo = 0
    hi = n - 1
    while hi - lo > 1:  # bisection: measured curves can be long
        mid = (lo + hi) // 2
        if p[ox + mid] <= phi:
            lo = mid
        else:
            hi = mid
    if phi < 0.0 and phi == p[ox + lo]:
        lo -= 1  # a coast knee belongs to the outer stage, like a drive knee
    h = p[ox + lo + 1] - p[ox + lo]
    d = phi - p[ox + lo]
    s = d / h
    T0 = p[oT + lo]
    T = T0 + (p[oT + lo + 1] - T0) * s
    V = p[oV + lo] + 0.5 * d * (T0 + T)  # exact for a linear T
    Th = p[oL + lo] + (p[oR + lo] - p[oL + lo]) * s
    if phi > 0.0:
        stage = float(lo + 1 - iz)
    elif phi < 0.0:
        stage = -float(iz - lo)
    else:
        stage = 0.0
    return T, V, Th, stage, 0.0


@jit
def elastoplastic_alpha(z, phidot, z_ss, beta):
    """alpha(z, phidot) of the elasto-plastic law (Dupont et al. 2002), in [0, 1].

    alpha = 0 where sign(phidot) z <= 0 (elastic unloading) or |z| <= z_ba = beta z_ss;
    alpha = (1 + sin(pi (|z| - (z_ba + z_ss) / 2) / (z_ss - z_ba))) / 2 for z_ba < |z| < z_ss;
    alpha = 1 for |z| >= z_ss.
    """
    if z * phidot <= 0.0:
        return 0.0
    az = abs(z)
    z_ba = beta * z_ss
    if az <= z_ba:
        return 0.0
    if az >= z_ss:
        return 1.0
    return 0.5 * (1.0 + math.sin(math.pi * (az - 0.5 * (z_ba + z_ss)) / (z_ss - z_ba)))


@jit
def elastoplastic_step(z, w, z_ss, k, beta):
    """The elasto-plastic bristle (Dupont et al. 2002) of the clutch damper, the DMF arc
    springs and the friction clutch: (dz/dt, alpha, T_f, stored, dissipated) at deflection
    z (rad), relative speed w (rad/s), sliding deflection z_ss (rad), bristle stiffness k
    (N m/rad) and breakaway ratio beta = z_ba / z_ss (1):

        dz/dt = w (1 - alpha(z, w) sign(w) z / z_ss)     (rad/s)
        T_f = k z (N m),  stored k z^2 / 2 (J),
        dissipated k z (w - dz/dt) = k alpha |w| z^2 / z_ss >= 0 (W)
    """
    al = elastoplastic_alpha(z, w, z_ss, beta)
    dz = w * (1.0 - al * z / z_ss * (1.0 if w > 0.0 else -1.0))
    return dz, al, k * z, 0.5 * k * z * z, k * al * abs(w) * z * z / z_ss


@jit
def clutch_damper_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    b = ports[1]
    phi = theta[a] - theta[b]
    phidot = omega[a] - omega[b]
    Ts, V, Th, stage, pen = characteristic(phi, p)
    # end-stop damping, limited by the stop's spring torque: continuous at the entry into
    # the stop, never pulling, and |T_c| <= c |phidot| keeps its power >= 0
    Tc = 0.0
    if pen != 0.0:
        k = p[P_KRIGHT] if pen > 0.0 else p[P_KLEFT]
        lim = k * abs(pen)
        Tc = min(max(p[P_CSTOP] * phidot, -lim), lim)
    if int(p[P_MODEL]) == TANH:
        Tf = Th * math.tanh(phidot / p[P_EPS])
        stored = V
        diss = Tf * phidot  # no friction state: all friction power is dissipated
    else:
        kh = p[P_KH]
        # sliding bristle deflection of the active stage: Th / kh
        dx[0], _, Tf, Vz, diss = elastoplastic_step(x[0], phidot, Th / kh, kh, p[P_BETA])
        stored = V + Vz
    T = Ts + Tf + Tc
    tau[a] -= T
    tau[b] += T
    y[0] = T
    y[1] = phi
    y[2] = Ts
    y[3] = Tf
    y[4] = stage
    e[0] = stored
    e[1] = diss + Tc * phidot
    e[2] = 0.0


def _stage_rows(value, field):
    """Stage rows [angle_end, k, T_hyst] to SI arrays (angle_end > 0, increasing)."""
    from ..core.units import to_si

    if not isinstance(value, (list, tuple)) or not value:
        raise ParamError(field, "expected a list of [angle_end, k, T_hyst] rows")
    ends, ks, hs = [], [], []
    for i, row in enumerate(value):
        if not isinstance(row, (list, tuple)) or len(row) != 3:
            raise ParamError(f"{field}[{i}]", "expected a row [angle_end, k, T_hyst]")
        try:
            a = to_si(row[0], "rad")
            k = to_si(row[1], "N*m/rad")
            h = to_si(row[2], "N*m")
        except ValueError as exc:
            raise ParamError(f"{field}[{i}]", str(exc)) from None
        if not a > (ends[-1] if ends else 0.0):
            raise ParamError(f"{field}[{i}]", "angle_end must be > 0 and increase from row to "
                             "row (coast angles as positive magnitudes)")
        if not (k >= 0.0 and math.isfinite(k)):
            raise ParamError(f"{field}[{i}]", "stiffness k must be >= 0")
        if not (h >= 0.0 and math.isfinite(h)):
            raise ParamError(f"{field}[{i}]", "hysteresis torque T_hyst must be >= 0")
        ends.append(a)
        ks.append(k)
        hs.append(h)
    return np.array(ends), np.array(ks), np.array(hs)


def _from_stages(drive, coast):
    """Nodes and segments of the curve from drive and coast stage tables."""
    (ad, kd, hd), (ac, kc, hc) = drive, coast
    Td = np.concatenate([[0.0], np.cumsum(kd * np.diff(np.concatenate([[0.0], ad])))])
    Tc = np.concatenate([[0.0], np.cumsum(kc * np.diff(np.concatenate([[0.0], ac])))])
    x = np.concatenate([-ac[::-1], [0.0], ad])
    T = np.concatenate([-Tc[:0:-1], Td])
    h = np.concatenate([hc[::-1], hd])
    return x, T, h.copy(), h.copy(), len(ac), kc[-1], kd[-1]


def _from_curves(loading, unloading, field):
    """Nodes and segments from measured loading and unloading curves.

    T_spring = (T_loading + T_unloading) / 2, T_h = (T_loading - T_unloading) / 2, both
    piecewise linear on the union of the two tables' angles (and phi = 0).
    """
    (xl, yl), (xu, yu) = loading, unloading
    if abs(xl[0] - xu[0]) > 1e-12 or abs(xl[-1] - xu[-1]) > 1e-12:
        raise ParamError(field, "loading and unloading curves must span the same angles")
    if not xl[0] < 0.0 < xl[-1]:
        raise ParamError(field, "the curves must span phi = 0 (coast to drive)")
    x = np.union1d(np.union1d(xl, xu), [0.0])
    Tl = np.interp(x, xl, yl)
    Tu = np.interp(x, xu, yu)
    below = Tl - Tu < -1e-12 * max(np.abs(Tl).max(), np.abs(Tu).max())
    if np.any(below):
        raise ParamError(field, f"loading torque below unloading torque at "
                         f"{x[np.argmax(below)]:g} rad")
    T = 0.5 * (Tl + Tu)
    h = np.maximum(0.5 * (Tl - Tu), 0.0)  # rounding of the interpolation only
    iz = int(np.searchsorted(x, 0.0))
    kl = (T[1] - T[0]) / (x[1] - x[0])
    kr = (T[-1] - T[-2]) / (x[-1] - x[-2])
    return x, T, h[:-1].copy(), h[1:].copy(), iz, kl, kr


class ClutchDamper(Block):
    name = "clutch_damper"
    summary = ("Clutch torsional damper: multi-stage piecewise-linear spring, hysteresis "
               "(friction) torque per stage, end stop.")
    equation = (
        "phi = theta_a - theta_b,  phidot = omega_a - omega_b\n"
        "T = T_spring(phi) + T_f + T_stop_damping;  torque -T on a, +T on b\n"
        "stage tables (drive phi > 0, coast phi < 0 mirrored; rows [angle_end, k, T_hyst]):\n"
        "    T_spring = sum over the stages below of k_j (a_j - a_j-1) + k_i (|phi| - a_i-1)\n"
        "    in stage i (a_i-1 <= |phi| < a_i, a_0 = 0), sign of phi; continuous at the knees;\n"
        "    beyond the last stage the end stop: + k_stop (|phi| - a_n)\n"
        "measured curves: T_spring = (T_loading + T_unloading) / 2,\n"
        "    T_h = (T_loading - T_unloading) / 2, linear between the table angles\n"
        "hysteresis tanh:          T_f = T_h(phi) tanh(phidot / omega_eps)\n"
        "hysteresis elastoplastic (Dupont et al. 2002), bristle deflection z:\n"
        "    k_h = max T_h / z_max,  z_ss = T_h(phi) / k_h,  T_f = k_h z\n"
        "    dz/dt = phidot (1 - alpha(z, phidot) sign(phidot) z / z_ss)\n"
        "    alpha = 0 for sign(phidot) z <= 0 or |z| <= breakaway z_ss (sticks: purely\n"
        "    elastic), rises smoothly (sine) to 1 at |z| = z_ss; Coulomb as z_max -> 0\n"
        "stop damping: T_c = clamp(c_stop phidot, -k_stop pen, +k_stop pen) on the stop\n"
        "stored energy: integral_0^phi T_spring dphi (+ k_h z^2 / 2)\n"
        "dissipated power: T phidot - d(stored)/dt = T_f phidot (tanh) or\n"
        "    k_h alpha |phidot| z^2 / z_ss (elastoplastic), + T_c phidot;  all >= 0"
    )
    ports = (Flange("a", "flywheel / clutch disc side"), Flange("b", "hub side"))
    params = (
        Param("drive_stages", "", "drive stages (phi > 0), rows [angle_end (rad, or e.g. "
              "'8 deg'), k (N m/rad), T_hyst (N m)], angle_end increasing; stage i spans "
              "angle_end of row i-1 (0 for the first) to its own", default=None, kind="table"),
        Param("coast_stages", "", "coast stages (phi < 0), rows like drive_stages with "
              "angle_end as positive magnitudes; mirrors drive_stages if not given",
              default=None, kind="table"),
        Param("loading_curve", "", "instead of stage tables: measured loading branch (phi "
              "increasing), rows [phi (rad), T (N m)] spanning phi = 0", default=None,
              kind="table"),
        Param("unloading_curve", "", "measured unloading branch (phi decreasing), rows [phi "
              "(rad), T (N m)], same end angles as loading_curve", default=None, kind="table"),
        Param("k_stop", "N*m/rad", "end-stop stiffness beyond the last stage (or the ends of "
              "the curves); if not given the last segment's stiffness continues", default=None,
              low=0.0, typical=(100.0, 1e7)),
        Param("c_stop", "N*m*s/rad", "end-stop damping (needs k_stop), limited by the stop's "
              "spring torque", default=0.0, low=0.0, typical=(1e-3, 1e4)),
        Param("hysteresis", "1", "friction law of the hysteresis torque", default="elastoplastic",
              kind="choice", choices=MODELS),
        Param("omega_eps", "rad/s", "tanh: relative speed scale of the regularisation; the "
              "friction acts like a viscous damper T_h/omega_eps below it", default=0.01,
              low=0.0, low_open=True, typical=(1e-5, 10.0)),
        Param("z_max", "rad", "elastoplastic: bristle deflection at which the largest "
              "hysteresis torque slides (sets k_h = max T_h / z_max)", default=1e-4, low=0.0,
              low_open=True, typical=(1e-7, 0.1)),
        Param("breakaway", "1", "elastoplastic: z_ba / z_ss, the fraction of the sliding "
              "deflection below which the friction sticks (purely elastic)", default=0.7,
              low=0.0, high=1.0, high_open=True),
    )
    outputs = (
        Output("torque", "N*m", "transmitted torque T (positive when a drives b)"),
        Output("angle", "rad", "relative angle phi = theta_a - theta_b"),
        Output("spring_torque", "N*m", "spring torque T_spring(phi)"),
        Output("hysteresis_torque", "N*m", "friction (hysteresis) torque T_f"),
        Output("stage", "1", "active stage: +i drive stage i, -i coast stage i, "
               "+-(n+1) on the end stop (curves: table segment counted from phi = 0), "
               "0 at phi = 0; a knee belongs to the outer stage"),
    )
    kernel = clutch_damper_kernel

    @classmethod
    def resolve(cls, values):
        from .sources import parse_table

        stages = values.get("drive_stages") is not None
        curves = values.get("loading_curve") is not None or values.get(
            "unloading_curve") is not None
        if stages == curves:
            raise ParamError("drive_stages", "give either drive_stages (and optionally "
                             "coast_stages) or loading_curve and unloading_curve")
        if stages:
            drive = _stage_rows(values["drive_stages"], "drive_stages")
            coast = drive
            if values.get("coast_stages") is not None:
                coast = _stage_rows(values["coast_stages"], "coast_stages")
            x, T, hL, hR, iz, kl, kr = _from_stages(drive, coast)
        else:
            if values.get("coast_stages") is not None:
                raise ParamError("coast_stages", "coast_stages goes with drive_stages, not "
                                 "with measured curves")
            for f in ("loading_curve", "unloading_curve"):
                if values.get(f) is None:
                    raise ParamError(f, "give both loading_curve and unloading_curve")
            load = parse_table(values["loading_curve"], "rad", "N*m", "loading_curve")
            unload = parse_table(values["unloading_curve"], "rad", "N*m", "unloading_curve")
            x, T, hL, hR, iz, kl, kr = _from_curves(load, unload, "loading_curve")
        if values.get("k_stop") is not None:
            kl = kr = values["k_stop"]
        elif values["c_stop"] > 0.0:
            raise ParamError("c_stop", "stop damping needs an end stop: give k_stop")
        h_max = max(hL.max(), hR.max())
        if values["hysteresis"] == "elastoplastic" and not min(hL.min(), hR.min()) > 0.0:
            raise ParamError("drive_stages" if stages else "loading_curve",
                             "the elastoplastic friction state needs a hysteresis torque > 0 "
                             "everywhere (use a small one, or hysteresis: tanh)")
        V = np.zeros_like(x)  # V(0) = 0; trapezoid is exact for a linear T
        for j in range(iz, len(x) - 1):
            V[j + 1] = V[j] + 0.5 * (T[j] + T[j + 1]) * (x[j + 1] - x[j])
        for j in range(iz, 0, -1):
            V[j - 1] = V[j] - 0.5 * (T[j] + T[j - 1]) * (x[j] - x[j - 1])
        return dict(values, _x=x, _T=T, _V=V, _hL=hL, _hR=hR, _iz=iz, _kl=kl, _kr=kr,
                    _kh=h_max / values["z_max"])

    @classmethod
    def pack(cls, values):
        x = values["_x"]
        head = np.zeros(HEAD)
        head[P_MODEL] = MODELS.index(values["hysteresis"])
        head[P_EPS] = values["omega_eps"]
        head[P_KH] = values["_kh"]
        head[P_BETA] = values["breakaway"]
        head[P_KLEFT] = values["_kl"]
        head[P_KRIGHT] = values["_kr"]
        head[P_CSTOP] = values["c_stop"]
        head[P_N] = len(x)
        head[P_IZERO] = values["_iz"]
        return np.concatenate([head, x, values["_T"], values["_V"], values["_hL"],
                               values["_hR"]]).astype(np.float64)

    @classmethod
    def internal_states(cls, values):
        if values.get("hysteresis") != "elastoplastic":
            return []
        return [State("z", "rad", "bristle deflection of the friction (elastoplastic)",
                      scale=values["z_max"])]

    @classmethod
    def speed_ratio(cls, values):
        return 1.0
