"""LuGre tyre (Canudas de Wit et al. 1999, 2003; seed eq. 20-24, docs/physics.md section 7).

Two forms of the same friction law between the wheel (port ``wheel``, omega) and the vehicle
body (port ``vehicle``, v), with slip velocity v_r = omega r - v:

``lumped``
    the average lumped model: one mean bristle deflection zbar with the transport term
    -kappa |omega r| zbar; kappa constant or the state-dependent steady-state kappa_ss, with
    which the lumped steady state equals the distributed one (uniform load) exactly.
``distributed``
    the contact patch cut into N elements along zeta; the bristle deflection obeys the
    transport equation dz/dt = v_r - C0 z - |omega r| dz/dzeta, z = 0 where the bristles
    enter, discretised by finite volumes with an upwind flux (first or second order).

Default parameters: the nominal set of Canudas de Wit & Tsiotras 1999 (docs/sources.md section 1.4)
except sigma1, see :data:`SIGMA1_NOTE`.
"""
import math

import numpy as np
from ..core.jit import jit

from ..core.block import Block, Flange, Output, Param, ParamError, Signal, State, TRANS

MODELS = ("lumped", "distributed")
LOADS = ("uniform", "parabolic")
SCHEMES = ("upwind2", "upwind1")
STEADY = "steady_state"
N_HEAD = 17  # packed scalars before the element weights

SIGMA1_NOTE = """\
sigma1: default 0.5 s/m, not the nominal 4.9487 s/m. The sigma1 term adds F_n sigma1 dz/dt;
    right after a slip step (z still 0, dz/dt = v_r) that is a spike mu = sigma1 v_r (9.9
    for 2 m/s with 4.9487, far above mu_s); with 0.5 it stays below mu_s = 0.9 for slip
    steps up to 1.8 m/s. sigma1 is also the only damping of the wheel on its bristles at
    standstill (the transport and C0 terms vanish there): damping ratio
    (sigma1 / 2) sqrt(F_n r^2 / (sigma0 J)) = 0.7 for F_n = 7 kN, r = 0.3 m, J = 2 kg m^2;
    4.9487 makes that mode 7x overdamped and stiff (rate sigma1 F_n r^2 / J = 1.6e3 1/s),
    which limits an explicit solver's step. Chrono uses 1 s/m."""


@jit
def stribeck(vr, mu_c, mu_s, v_s, lam):
    """g(v_r) = mu_c + (mu_s - mu_c) exp(-|v_r / v_s|^lambda) (eq. 21 with the absolute
    value that print drops; finite at v_r = 0 for any lambda > 0)."""
    return mu_c + (mu_s - mu_c) * math.exp(-(abs(vr / v_s) ** lam))


@jit
def kappa_ss_factor(a):
    """kappa_ss L = (1 - e^-a) / (1 - (1 - e^-a) / a), a = L / Z (docs/physics.md section 7).

    It goes from 2 (a -> 0, small slip) to 1 (a -> inf, sliding). Below a = 1e-2 the series
    2 - a/3 + a^2/18 - a^3/270 replaces the form that cancels; a = inf gives 1.
    """
    if a < 1e-2:
        return 2.0 - a / 3.0 + a * a / 18.0 - a * a * a / 270.0
    em = -math.expm1(-a)  # 1 - e^-a without cancellation
    return em / (1.0 - em / a)


@jit
def rolling_moment(f_rr, Fn, r, w, w_eps):
    """Rolling-resistance moment f F_n r tanh(omega / omega_eps), opposing the rotation
    (eq. 31 corrected: T = F_x r + f F_z r); tanh regularises sign(omega) at standstill."""
    return f_rr * Fn * r * math.tanh(w / w_eps)


@jit
def slip_ratio(vr, wr, v, v_eps):
    """Slip ratio, reporting only (eq. 24): driving v_r / (omega r) where |omega r| >= |v|,
    braking (v - omega r) / v = -v_r / v otherwise (the printed braking form has the sign
    slipped); 0 when both speeds are below v_eps (undefined at standstill)."""
    if abs(wr) < v_eps and abs(v) < v_eps:
        return 0.0
    if abs(wr) >= abs(v):
        return vr / wr
    return -vr / v


@jit
def lugre_tire_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    """v_r = omega r - v; lumped: dzbar/dt = v_r - (C0 + kappa |omega r|) zbar,
    mu = sigma0 zbar + sigma1 dzbar/dt + sigma2 v_r; distributed: per element
    dz_j/dt = v_r - C0 z_j - (flux_out - flux_in) / h, mu = sum_j w_j (sigma0 z_j +
    sigma1 dz_j/dt) + sigma2 v_r. F_x = F_n mu: +F_x on the body, -F_x r - M on the wheel."""
    wheel = ports[0]
    car = ports[1]
    r = p[1]
    sigma0 = p[2]
    sigma1 = p[3]
    sigma2 = p[4]
    L = p[9]
    w = omega[wheel]
    v = omega[car]
    wr = w * r
    vr = wr - v
    c = abs(wr)  # speed at which the tread crosses the patch
    Fn = max(u[0], 0.0)  # a lifted wheel carries no load (a negative one is not physical)
    g = stribeck(vr, p[5], p[6], p[7], p[8])
    C0 = sigma0 * abs(vr) / g
    if p[0] < 0.5:
        # lumped: dzbar/dt = v_r - C0 zbar - kappa |omega r| zbar
        z = x[0]
        if p[10] > 0.5:
            kc = p[11] * c
        elif c > 0.0:
            kc = kappa_ss_factor(L * C0 / c) * c / L  # a = L / Z = L C0 / |omega r|
        else:
            kc = 0.0  # kappa is bounded (1/L .. 2/L): kappa |omega r| -> 0
        zdot = vr - (C0 + kc) * z
        dx[0] = zdot
        mu = sigma0 * z + sigma1 * zdot + sigma2 * vr
        stored = sigma0 * z * z  # times F_n / 2 below
        spring_power = sigma0 * z * zdot  # d/dt(stored / 2) per unit load
    else:
        # distributed: finite volumes along the patch, upwind flux; element j lies at
        # j L/N < zeta' < (j+1) L/N from the front of the patch. Bristles enter at the
        # front when omega r >= 0 and at the back when the wheel rolls backwards.
        n = int(p[14])
        inv_h = n / L  # 1 / element length: one division, not one per element
        second = p[15] < 0.5
        mu = 0.0
        stored = 0.0
        spring_power = 0.0
        z1 = 0.0  # the upwind neighbour's value (element k-1 in the order of transport)
        flux_in = 0.0  # c z at the entry edge: the bristles enter undeflected
        for k in range(n):
            j = k if wr >= 0.0 else n - 1 - k
            z = x[j]
            if second:
                if k == 0:
                    # linear profile through z = 0 at the edge: exit-face value 2 z
                    flux_out = 2.0 * c * z
                else:
                    flux_out = c * (1.5 * z - 0.5 * z1)
            else:
                flux_out = c * z
            zdot = vr - C0 * z - (flux_out - flux_in) * inv_h
            dx[j] = zdot
            wj = p[N_HEAD + j]  # exact share of the normal load on element j
            mu += wj * (sigma0 * z + sigma1 * zdot)
            stored += wj * sigma0 * z * z
            spring_power += wj * sigma0 * z * zdot
            flux_in = flux_out
            z1 = z
        mu += sigma2 * vr
    Fx = Fn * mu
    M = rolling_moment(p[12], Fn, r, w, p[13])
    tau[wheel] -= Fx * r + M
    tau[car] += Fx
    y[0] = Fx
    y[1] = mu
    y[2] = vr
    y[3] = slip_ratio(vr, wr, v, p[13] * r)
    y[4] = M
    # power taken from the bodies: (F_x r + M) omega - F_x v = F_x v_r + M omega
    e[0] = 0.5 * Fn * stored
    e[1] = Fx * vr + M * w - Fn * spring_power
    e[2] = 0.0


def element_weights(n, load):
    """Share of the normal load on each of n equal elements: 1/n (uniform) or the exact
    integral of f_n / F_n = 6 u (1 - u) (parabolic, u = zeta / L): C(u) = 3u^2 - 2u^3."""
    if load == "uniform":
        return np.full(n, 1.0 / n)
    u = np.linspace(0.0, 1.0, n + 1)
    cdf = u * u * (3.0 - 2.0 * u)
    return np.diff(cdf)


class LugreTire(Block):
    name = "lugre_tire"
    summary = "LuGre tyre/road friction, lumped or distributed patch (seed eq. 20-24)."
    equation = (
        "v_r = omega r - v   (driving convention; omega: wheel, v: vehicle body)\n"
        "g(v_r) = mu_c + (mu_s - mu_c) exp(-|v_r / v_s|^lambda),  C0 = sigma0 |v_r| / g\n"
        "lumped:       dzbar/dt = v_r - C0 zbar - kappa |omega r| zbar\n"
        "              mu = sigma0 zbar + sigma1 dzbar/dt + sigma2 v_r\n"
        "  kappa steady_state: kappa L = (1 - e^-a) / (1 - (1 - e^-a)/a), a = L / Z,\n"
        "              Z = |omega r| g / (sigma0 |v_r|)   (2/L at small slip, 1/L sliding);\n"
        "              then the steady state equals the distributed one, uniform load\n"
        "distributed:  dz/dt = v_r - C0 z - |omega r| dz/dzeta,  z = 0 at the leading edge\n"
        "              N finite volumes, upwind flux (upwind1: first order; upwind2: linear\n"
        "              upwind reconstruction, second order); bristles enter at the front of\n"
        "              the patch for omega r >= 0, at the back when rolling backwards\n"
        "              mu = sum_j w_j (sigma0 z_j + sigma1 dz_j/dt) + sigma2 v_r,\n"
        "              w_j = exact load share of element j (uniform 1/N, parabolic\n"
        "              f_n = 6 F_n zeta (L - zeta) / L^3); sigma1 acts on the local rate\n"
        "F_x = F_n mu,  F_n = max(normal_load, 0)\n"
        "force +F_x on the vehicle, torque -F_x r - M on the wheel,\n"
        "M = f_rr F_n r tanh(omega / omega_eps)   (rolling resistance, eq. 31 corrected)\n"
        "steady state, uniform load (closed form):\n"
        "    mu = sgn(v_r) g [1 - (Z/L)(1 - e^(-L/Z))] + sigma2 v_r\n"
        "energy: stored F_n sigma0 sum_j w_j z_j^2 / 2 (lumped: F_n sigma0 zbar^2 / 2);\n"
        "    dissipated = F_x v_r + M omega - d(stored)/dt at constant F_n. The sigma1 term\n"
        "    is not passive in general, so this can be briefly negative. A load that changes\n"
        "    in time also changes the stored energy, by dF_n/dt sigma0 sum_j w_j z_j^2 / 2,\n"
        "    the work of the (unmodelled) vertical motion on the bristles, which no block\n"
        "    sees (dF_n/dt is not an input): the system ledger is exact at constant load and\n"
        "    off by the integral of that term otherwise (0.3 J in a 25 kJ launch).\n"
        "slip_ratio (reporting only): v_r / (omega r) if |omega r| >= |v|, else -v_r / v;\n"
        "    0 below omega_eps r in both speeds\n" + SIGMA1_NOTE
    )
    ports = (
        Flange("wheel", "wheel body (rolling radius r)"),
        Flange("vehicle", "vehicle body it drives (translational)", kind=TRANS),
    )
    inputs = (Signal("normal_load", "N", "normal load F_n on this tyre (or axle), e.g. "
                     "vehicle.load_front; negative values are taken as 0"),)
    params = (
        Param("model", "1", "lumped (one state) or distributed (N patch elements)",
              default="lumped", kind="choice", choices=MODELS),
        Param("r", "m", "rolling radius", low=0.0, low_open=True, typical=(0.1, 1.5)),
        Param("sigma0", "1/m", "bristle stiffness per unit normal load", default=40.0,
              low=0.0, low_open=True, typical=(1.0, 2e3)),
        Param("sigma1", "s/m", "bristle damping per unit normal load (see the note: not "
              "the nominal 4.9487)", default=0.5, low=0.0, typical=(1e-3, 10.0)),
        Param("sigma2", "s/m", "viscous friction per unit normal load", default=0.0018,
              low=0.0, typical=(1e-5, 0.1)),
        Param("mu_c", "1", "Coulomb (sliding) friction coefficient", default=0.5, low=0.0,
              low_open=True, typical=(0.05, 2.0)),
        Param("mu_s", "1", "static (peak) friction coefficient", default=0.9, low=0.0,
              low_open=True, typical=(0.05, 2.5)),
        Param("v_s", "m/s", "Stribeck velocity", default=12.5, low=0.0, low_open=True,
              typical=(0.1, 100.0)),
        Param("lambda", "1", "Stribeck exponent", default=0.5, low=0.0, low_open=True,
              typical=(0.1, 2.0)),
        Param("L", "m", "contact patch length", default=0.25, low=0.0, low_open=True,
              typical=(0.02, 0.6)),
        Param("N", "1", "number of patch elements (distributed)", default=20, low=1,
              high=10000, kind="int"),
        Param("scheme", "1", "upwind flux of the distributed patch: upwind2 (second "
              "order) or upwind1 (first order)", default="upwind2", kind="choice",
              choices=SCHEMES),
        Param("kappa", "1/m", "lumped transport coefficient: steady_state (kappa_ss, exact "
              "in steady state for a uniform load) or a constant, e.g. 4.667 1/m",
              default=STEADY, kind="text"),
        Param("load", "1", "normal-load distribution along the patch (distributed)",
              default="uniform", kind="choice", choices=LOADS),
        Param("f_rr", "1", "rolling-resistance coefficient f", default=0.011, low=0.0,
              typical=(1e-3, 0.1)),
        Param("omega_eps", "rad/s", "speed scale of the tanh that regularises the sign of "
              "the rolling-resistance moment (also the slip-ratio cut-off omega_eps r)",
              default=0.1, low=0.0, low_open=True, typical=(1e-4, 10.0)),
    )
    outputs = (
        Output("force", "N", "longitudinal tyre force F_x on the vehicle (driving > 0)"),
        Output("mu", "1", "normalised force F_x / F_n (formed without the division: "
               "defined at F_n = 0 too)"),
        Output("slip_velocity", "m/s", "slip velocity v_r = omega r - v"),
        Output("slip_ratio", "1", "slip ratio (reporting only; see the equation)"),
        Output("rolling_moment", "N*m", "rolling-resistance moment M on the wheel "
               "(opposing omega)"),
    )
    states = (State("z", "m", "lumped: mean bristle deflection zbar; distributed: z[0] .. "
                    "z[N-1], the deflection in each element from the patch front", scale=1e-2),)
    kernel = lugre_tire_kernel

    @classmethod
    def resolve(cls, values):
        from ..core.units import to_si

        v = dict(values)
        k = v.get("kappa")
        if isinstance(k, str) and k.strip() == STEADY:
            v["kappa"] = STEADY
        else:
            try:
                kval = to_si(k, "1/m")
            except ValueError as exc:
                raise ParamError("kappa", f"expected {STEADY} or a value in 1/m ({exc})") \
                    from None
            if not kval > 0.0:
                raise ParamError("kappa", "a constant kappa must be > 0 1/m")
            v["kappa"] = kval
        if v["model"] == "lumped" and v["load"] != "uniform":
            raise ParamError("load", "the lumped model has no load distribution (kappa_ss "
                             "is derived for a uniform load); use model: distributed")
        return v

    @classmethod
    def pack(cls, values):
        distributed = values["model"] == "distributed"
        n = int(values["N"]) if distributed else 0
        steady = values["kappa"] == STEADY
        head = [
            float(MODELS.index(values["model"])), values["r"], values["sigma0"],
            values["sigma1"], values["sigma2"], values["mu_c"], values["mu_s"],
            values["v_s"], values["lambda"], values["L"], 0.0 if steady else 1.0,
            0.0 if steady else float(values["kappa"]), values["f_rr"], values["omega_eps"],
            float(n), float(SCHEMES.index(values["scheme"])),
            float(LOADS.index(values["load"])),
        ]
        assert len(head) == N_HEAD
        weights = element_weights(n, values["load"]) if distributed else np.zeros(0)
        return np.concatenate([head, weights]).astype(np.float64)

    @classmethod
    def internal_states(cls, values):
        if values["model"] == "lumped":
            return [State("z", "m", "mean bristle deflection zbar", scale=1e-2)]
        n = int(values["N"])
        L = values["L"]
        return [State(f"z[{j}]", "m", f"bristle deflection in element {j} "
                      f"({j * L / n:.4g} .. {(j + 1) * L / n:.4g} m from the patch front)",
                      scale=1e-2) for j in range(n)]

    @classmethod
    def speed_ratio(cls, values):
        """v = omega r without slip."""
        return values["r"]
