"""Drag torques on an idle gear (seed eq. 9-17, docs/physics.md section 5): rolling bearing
(Palmgren), oil film shear (Petroff) and churning (Changenet & Velex 2007).

``housing_drag`` is the plain loss of a test bench: viscous plus regularised Coulomb drag
of one body to the housing, without oil inputs.

Each of the oil drags takes the oil as signal inputs (wire them from an ``oil`` block, or give
constants), stores nothing, and opposes the relative motion it depends on: its dissipated
power T * (relative speed) is never negative.
"""
import math

import numpy as np
from ..core.jit import jit

from ..core.block import Block, Flange, Output, Param, ParamError, Signal

RPM_PER_RAD_S = 30.0 / math.pi
PALMGREN_LIMIT = 2e-3  # nu n_r at the branch change (m^2/s * rpm) = 2000 cSt rpm
LOW_SPEED = ("continuous", "catalogue")


# --- bearing: Palmgren / SKF no-load moment ------------------------------------------------

def palmgren_low_torque(f0, d_m, low_speed):
    """Torque (N m) of the low-speed branch, nu n_r < 2e-3.

    catalogue:  T = 16 f0 d_m^3 (seed eq. 10; 0.8 % above the upper branch at the limit)
    continuous: T = 1e3 f0 (2e-3)^(2/3) d_m^3 = 15.874 f0 d_m^3, the upper branch held at
                its limit value, so that the law has no step.
    """
    if low_speed == "catalogue":
        return 16.0 * f0 * d_m**3
    return 1e3 * f0 * PALMGREN_LIMIT ** (2.0 / 3.0) * d_m**3


@jit
def palmgren_magnitude(nu_n, c_high, T_low):
    """|T| (N m) for nu n_r = nu_n (m^2/s rpm, >= 0): c_high (nu n_r)^(2/3) with
    c_high = 1e3 f0 d_m^3 at and above 2e-3 (seed eq. 9), T_low below it (eq. 10)."""
    if nu_n >= PALMGREN_LIMIT:
        return c_high * nu_n ** (2.0 / 3.0)
    return T_low


@jit
def bearing_drag_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    g = ports[0]
    s = ports[1]
    w = omega[g] - omega[s]
    nu = u[0]
    T = palmgren_magnitude(nu * abs(w) * RPM_PER_RAD_S, p[0], p[1]) * math.tanh(w / p[2])
    tau[g] -= T
    tau[s] += T
    y[0] = T
    y[1] = w
    e[0] = 0.0
    e[1] = T * w  # tanh(w/eps) has the sign of w: never negative
    e[2] = 0.0


class BearingDrag(Block):
    name = "bearing_drag"
    summary = "No-load friction torque of a rolling bearing (Palmgren, seed eq. 9-10, SI)."
    equation = (
        "n_r = |omega_gear - omega_shaft| * 30/pi            (rpm)\n"
        "|T| = 1e3 f0 (nu n_r)^(2/3) d_m^3        nu n_r >= 2e-3   (eq. 9; nu in m^2/s)\n"
        "|T| = T_low                              nu n_r <  2e-3   (eq. 10)\n"
        "    low_speed catalogue:  T_low = 16 f0 d_m^3 (printed; a 0.8 % step at the limit)\n"
        "    low_speed continuous: T_low = 1e3 f0 (2e-3)^(2/3) d_m^3 = 15.874 f0 d_m^3\n"
        "    (the SKF catalogue form 1e-7 f0 (nu_cSt n)^(2/3) dm_mm^3 N mm, converted)\n"
        "T = |T| tanh(omega_rel / omega_eps): a regularised sign, so that the constant\n"
        "    low-speed torque stays continuous through zero relative speed\n"
        "torque -T on gear, +T on shaft; dissipated power T omega_rel >= 0"
    )
    ports = (Flange("gear", "the idle gear (outer ring)"),
             Flange("shaft", "the shaft it runs on (inner ring); takes the reaction"))
    inputs = (Signal("nu", "m^2/s", "kinematic viscosity of the oil (oil.nu, or a constant "
                     "such as '20 cSt')"),)
    params = (
        Param("f0", "1", "lubrication factor (needle roller cage, oil bath: about 2-6; "
              "Harris gives 12 as an upper value)", low=0.0, typical=(0.1, 20.0)),
        Param("d_m", "m", "mean bearing diameter (d + D) / 2", low=0.0, low_open=True,
              typical=(3e-3, 0.5)),
        Param("omega_eps", "rad/s", "speed scale of the tanh sign regularisation (keep it "
              "well below the branch speed 2e-3 / nu rpm)", default=0.01, low=0.0,
              low_open=True, typical=(1e-5, 10.0)),
        Param("low_speed", "1", "low-speed branch: continuous (no step at the limit) or "
              "catalogue (16 f0 d_m^3 as printed)", default="continuous", kind="choice",
              choices=LOW_SPEED),
    )
    outputs = (
        Output("torque", "N*m", "drag torque T, positive when it brakes a positive "
               "omega_gear - omega_shaft"),
        Output("relative_speed", "rad/s", "omega_gear - omega_shaft (rad/s, not rpm)"),
    )
    kernel = bearing_drag_kernel

    @classmethod
    def pack(cls, values):
        f0, d_m = values["f0"], values["d_m"]
        return np.array([1e3 * f0 * d_m**3, palmgren_low_torque(f0, d_m, values["low_speed"]),
                         values["omega_eps"]], dtype=np.float64)


# --- oil film shear: Petroff / Couette -------------------------------------------------------

GEOMETRIES = ("journal", "disc")


def journal_coefficient(L, R, j):
    """Petroff: torque per unit eta and relative speed of one journal film, 2 pi L R^3 / j
    (m^3): shear stress eta R dOmega / j on the area 2 pi R L at the arm R."""
    return 2.0 * math.pi * L * R**3 / j


def disc_coefficient(R_o, R_i, h):
    """Annular face film of gap h: integral of (eta r dOmega / h) r 2 pi r dr from R_i to R_o
    = pi (R_o^4 - R_i^4) / (2 h) per unit eta and dOmega (m^3)."""
    return math.pi * (R_o**4 - R_i**4) / (2.0 * h)


@jit
def oil_shear_drag_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    g = ports[0]
    o = ports[1]
    w = omega[g] - omega[o]
    c = u[0] * p[0]  # viscous coefficient eta * geometry (N m s/rad)
    T = c * w
    tau[g] -= T
    tau[o] += T
    y[0] = T
    e[0] = 0.0
    e[1] = c * w * w
    e[2] = 0.0


class OilShearDrag(Block):
    name = "oil_shear_drag"
    summary = "Viscous shear of an oil film (Petroff/Couette; seed eq. 11 corrected)."
    equation = (
        "journal: T = films * 2 pi eta L R^3 (omega_gear - omega_other) / j\n"
        "         (R the film (bore) radius, not the tooth pitch radius)\n"
        "disc:    T = films * pi eta (R_o^4 - R_i^4) (omega_gear - omega_other) / (2 h)\n"
        "         (side-face film against a synchroniser ring or a collar)\n"
        "The seed's printed eq. 11, 4 pi^2 eta L R^3 dn / (30 j) with dn in rpm, is the\n"
        "journal law with films = 2 (twice Petroff's torque of one film).\n"
        "torque -T on gear, +T on other; dissipated power T omega_rel >= 0 (linear: no\n"
        "regularisation needed)"
    )
    ports = (Flange("gear", "the idle gear"),
             Flange("other", "the shaft or synchroniser ring the film shears against"))
    inputs = (Signal("eta", "Pa*s", "dynamic viscosity of the oil (oil.eta, or a constant)"),)
    params = (
        Param("geometry", "1", "film geometry", default="journal", kind="choice",
              choices=GEOMETRIES),
        Param("films", "1", "number of identical films (the seed's eq. 11 equals 2)",
              default=1.0, low=0.0, typical=(0.5, 20.0)),
        Param("L", "m", "journal: film length (axial)", default=None, low=0.0, low_open=True,
              typical=(1e-3, 0.3)),
        Param("R", "m", "journal: film radius (bore of the gear)", default=None, low=0.0,
              low_open=True, typical=(1e-3, 0.5)),
        Param("j", "m", "journal: radial film thickness (clearance)", default=None, low=0.0,
              low_open=True, typical=(1e-6, 2e-3)),
        Param("R_o", "m", "disc: outer radius of the annular film", default=None, low=0.0,
              low_open=True, typical=(1e-3, 0.5)),
        Param("R_i", "m", "disc: inner radius of the annular film", default=0.0, low=0.0,
              typical=(1e-3, 0.5)),
        Param("h", "m", "disc: axial film thickness", default=None, low=0.0, low_open=True,
              typical=(1e-6, 5e-3)),
    )
    outputs = (Output("torque", "N*m", "shear torque T, positive when it brakes a positive "
                      "omega_gear - omega_other"),)
    kernel = oil_shear_drag_kernel

    @classmethod
    def resolve(cls, values):
        need = ("L", "R", "j") if values["geometry"] == "journal" else ("R_o", "h")
        other = ("R_o", "h") if values["geometry"] == "journal" else ("L", "R", "j")
        for name in need:
            if values.get(name) is None:
                raise ParamError(name, f"geometry {values['geometry']} needs {name}")
        for name in other:
            if values.get(name) is not None:
                raise ParamError(name, f"{name} belongs to the other geometry, not to "
                                 f"{values['geometry']}")
        if values["geometry"] == "journal":
            c = journal_coefficient(values["L"], values["R"], values["j"])
        else:
            if not values["R_i"] < values["R_o"]:
                raise ParamError("R_i", "need R_i < R_o")
            c = disc_coefficient(values["R_o"], values["R_i"], values["h"])
        return dict(values, _c=values["films"] * c)

    @classmethod
    def pack(cls, values):
        return np.array([values["_c"]], dtype=np.float64)


# --- churning: Changenet & Velex 2007 --------------------------------------------------------

REGIME_NUMBERS = ("Re_c", "Re")
REGIMES = ("auto", "laminar", "turbulent")


def immersion_angle(R, h):
    """Half immersion angle beta = arccos(1 - h/R) (rad), 0 <= h <= 2R."""
    return math.acos(1.0 - h / R)


def immersed_area(R, B, Z, h_t, alpha, h):
    """Immersed surface S_m (m^2), seed eq. 13-14 as corrected in docs/physics.md section 5:

    S_m = R^2 (2 beta - sin 2 beta) + 2 beta R B + 2 Z beta h_t B / (pi cos alpha)

    two side-face circular segments, the cylindrical band and the flanks of the Z beta / pi
    immersed teeth (two flanks of length h_t / cos alpha each).
    """
    beta = immersion_angle(R, h)
    return (R * R * (2.0 * beta - math.sin(2.0 * beta)) + 2.0 * beta * R * B
            + 2.0 * Z * beta * h_t * B / (math.pi * math.cos(alpha)))


def churning_coefficients(omega, nu, R, B, h, V0, g):
    """Fr, Re, Re_c and the laminar and turbulent C_m of seed eq. 15-17 at omega > 0 (plain
    Python, for documentation and tests; the kernel uses the equivalent power-law form)."""
    Fr = omega * omega * R / g
    Re = omega * R * R / nu
    Re_c = omega * R * B / nu
    D = 2.0 * R
    c_lam = 1.366 * (h / D) ** 0.45 * (V0 / D**3) ** 0.1 * Fr**-0.6 * Re**-0.21
    c_turb = 3.644 * (h / D) ** 0.1 * (V0 / D**3) ** -0.35 * Fr**-0.88 * (B / D) ** 0.85
    return Fr, Re, Re_c, c_lam, c_turb


@jit
def churning_magnitude(aw, nu, rho, p):
    """|T_ch| (N m) at |omega| = aw > 0 and the turbulent weight s in [0, 1].

    T = 1/2 rho omega^2 S_m R^3 C_m with omega^2 C_m collected into powers of omega:
    laminar   rho G_lam nu^0.21 omega^0.59,   turbulent  rho G_turb omega^0.24.
    Weight by the regime number N (Re_c = omega R B / nu or Re = omega R^2 / nu):
    s = 0 for N <= N_lam, 1 for N >= N_turb, ln(N / N_lam) / ln(N_turb / N_lam) between.
    """
    G_lam = p[0]
    G_turb = p[1]
    L_N = p[2]  # regime number per unit omega / nu: R B or R^2
    regime = int(p[3])
    N_lam = p[4]
    N_turb = p[5]
    if regime == 1:
        s = 0.0
    elif regime == 2:
        s = 1.0
    else:
        N = aw * L_N / nu
        if N <= N_lam:
            s = 0.0
        elif N >= N_turb:
            s = 1.0
        else:
            s = math.log(N / N_lam) / math.log(N_turb / N_lam)
    T = 0.0
    if s < 1.0:
        T += (1.0 - s) * rho * G_lam * nu**0.21 * aw**0.59
    if s > 0.0:
        T += s * rho * G_turb * aw**0.24
    return T, s


@jit
def churning_drag_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    g = ports[0]
    hsg = ports[1]
    w = omega[g] - omega[hsg]
    aw = abs(w)
    eps = p[6]
    nu = u[0]
    rho = u[1]
    if aw >= eps and aw > 0.0:
        Tm, s = churning_magnitude(aw, nu, rho, p)
        T = Tm if w > 0.0 else -Tm
    elif eps > 0.0:
        # below omega_eps: linear in omega through zero (the power law has an infinite
        # slope at standstill); continuous at omega_eps
        Tm, s = churning_magnitude(eps, nu, rho, p)
        T = Tm * w / eps
    else:
        T = 0.0
        s = 0.0
    tau[g] -= T
    tau[hsg] += T
    y[0] = T
    y[1] = s
    e[0] = 0.0
    e[1] = T * w
    e[2] = 0.0


class ChurningDrag(Block):
    name = "churning_drag"
    summary = "Churning loss of a dipped gear (Changenet & Velex 2007; seed eq. 12-17 corrected)."
    equation = (
        "omega = omega_gear - omega_housing (the gear's speed relative to the housing)\n"
        "T = 1/2 rho omega^2 S_m R^3 C_m, opposing omega; reaction on the housing\n"
        "S_m = R^2 (2 beta - sin 2 beta) + 2 beta R B + 2 Z beta h_t B / (pi cos alpha),\n"
        "    beta = arccos(1 - h/R)   (only the flank term over pi cos alpha: docs/physics.md 5)\n"
        "Fr = omega^2 R / g,  Re = omega R^2 / nu,  Re_c = omega R B / nu\n"
        "laminar:   C_m = 1.366 (h/2R)^0.45 (V0/8R^3)^0.1 Fr^-0.6 Re^-0.21   (T ~ omega^0.59)\n"
        "turbulent: C_m = 3.644 (h/2R)^0.1 (V0/8R^3)^-0.35 Fr^-0.88 (B/2R)^0.85 (T ~ omega^0.24)\n"
        "regime auto: N = Re_c (default) or Re; laminar for N <= Re_lam (6000), turbulent for\n"
        "    N >= Re_turb (9000), between: C_m = (1-s) C_lam + s C_turb with\n"
        "    s = ln(N/Re_lam) / ln(Re_turb/Re_lam) (continuous)\n"
        "|omega| < omega_eps: T = T(omega_eps) omega / omega_eps (T -> 0 at standstill with a\n"
        "    finite slope; the correlations do not hold at such speeds anyway)\n"
        "V0 in m^3; dissipated power T omega >= 0"
    )
    ports = (Flange("gear", "the dipped gear"),
             Flange("housing", "the housing (connect a ground body); takes the reaction"))
    inputs = (
        Signal("nu", "m^2/s", "kinematic viscosity of the oil (oil.nu, or a constant)"),
        Signal("rho", "kg/m^3", "density of the oil (oil.rho, or a constant)"),
    )
    params = (
        Param("R", "m", "pitch radius of the gear", low=0.0, low_open=True, typical=(5e-3, 0.5)),
        Param("B", "m", "face width of the gear", low=0.0, low_open=True, typical=(1e-3, 0.2)),
        Param("Z", "1", "number of teeth", kind="int", low=0, typical=(5, 300)),
        Param("h_t", "m", "tooth height", low=0.0, typical=(1e-4, 0.05)),
        Param("alpha", "rad", "pressure angle (default 20 deg; write e.g. '20 deg')",
              default=math.radians(20.0), low=0.0, high=math.pi / 2, low_open=True, high_open=True,
              typical=(0.17, 0.61)),
        Param("h", "m", "immersion depth from the gear's bottom to the oil level, 0 <= h <= 2R "
              "(the correlations were fitted up to about h = R)", low=0.0, typical=(1e-4, 1.0)),
        Param("V0", "m^3", "oil volume in the housing (in m^3; '1.8 L' converts)", low=0.0,
              low_open=True, typical=(1e-5, 0.1)),
        Param("g", "m/s^2", "gravitational acceleration", default=9.81, low=0.0, low_open=True,
              typical=(9.7, 9.9)),
        Param("regime", "1", "C_m correlation: auto (by the regime number, blended), or "
              "always laminar or turbulent", default="auto", kind="choice", choices=REGIMES),
        Param("regime_number", "1", "the number that selects the regime: Re_c = omega R B / nu "
              "(most likely the original's) or the seed's Re = omega R^2 / nu", default="Re_c",
              kind="choice", choices=REGIME_NUMBERS),
        Param("Re_lam", "1", "laminar at and below this regime number", default=6000.0,
              low=0.0, low_open=True, typical=(100.0, 1e6)),
        Param("Re_turb", "1", "turbulent at and above this regime number", default=9000.0,
              low=0.0, low_open=True, typical=(100.0, 1e6)),
        Param("omega_eps", "rad/s", "below this speed the torque is linear in speed (0: the "
              "pure power law)", default=0.01, low=0.0, typical=(1e-5, 10.0)),
    )
    outputs = (
        Output("torque", "N*m", "churning torque T, positive when it brakes a positive "
               "omega_gear - omega_housing"),
        Output("turbulent_fraction", "1", "weight s of the turbulent C_m (0 laminar, 1 "
               "turbulent)"),
    )
    kernel = churning_drag_kernel

    @classmethod
    def resolve(cls, values):
        if values["h"] > 2.0 * values["R"]:
            raise ParamError("h", "the immersion depth cannot exceed the diameter 2R")
        if not values["Re_lam"] < values["Re_turb"]:
            raise ParamError("Re_turb", "need Re_lam < Re_turb")
        return values

    @classmethod
    def pack(cls, values):
        R, B, h, V0, g = (values[k] for k in ("R", "B", "h", "V0", "g"))
        S = immersed_area(R, B, values["Z"], values["h_t"], values["alpha"], h)
        D = 2.0 * R
        # omega^2 C_m = omega^0.59 nu^0.21 (R/g)^-0.6 R^-0.42 * 1.366 ... (laminar)
        G_lam = (0.5 * S * R**3 * 1.366 * (h / D) ** 0.45 * (V0 / D**3) ** 0.1
                 * (R / g) ** -0.6 * R**-0.42)
        G_turb = (0.5 * S * R**3 * 3.644 * (h / D) ** 0.1 * (V0 / D**3) ** -0.35
                  * (R / g) ** -0.88 * (B / D) ** 0.85)
        L_N = R * B if values["regime_number"] == "Re_c" else R * R
        return np.array([G_lam, G_turb, L_N, float(REGIMES.index(values["regime"])),
                         values["Re_lam"], values["Re_turb"], values["omega_eps"]],
                        dtype=np.float64)


# --- housing drag: viscous plus regularised Coulomb ------------------------------------------

@jit
def housing_drag_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    w = omega[a]
    T = -(p[0] * w + p[1] * math.tanh(w / p[2]))
    tau[a] += T
    y[0] = T
    e[0] = 0.0
    e[1] = -T * w  # c w^2 + T_c tanh(w / omega_s) w >= 0
    e[2] = 0.0


class HousingDrag(Block):
    name = "housing_drag"
    summary = "Viscous plus Coulomb drag of one rotating body to the housing (a plain loss)."
    equation = (
        "T = -(c omega + T_c tanh(omega / omega_s))   on the body (omega: its absolute speed)\n"
        "tanh: a regularised sign(omega); the body does not stick at standstill, it creeps\n"
        "    at omega_s artanh(T_load / T_c) under a load below T_c\n"
        "dissipated power -T omega = c omega^2 + T_c omega tanh(omega / omega_s) >= 0\n"
        "rotational bodies only (for a translational body: force_source with a speed_table,\n"
        "    or road_load)"
    )
    ports = (Flange("flange", "braked body"),)
    params = (
        Param("c", "N*m*s/rad", "viscous drag coefficient", default=0.0, low=0.0,
              typical=(1e-6, 100.0)),
        Param("T_c", "N*m", "Coulomb drag torque (the magnitude at |omega| >> omega_s)",
              default=0.0, low=0.0, typical=(1e-4, 2e3)),
        Param("omega_s", "rad/s", "speed scale of the tanh sign regularisation", default=1.0,
              low=0.0, low_open=True, typical=(1e-4, 100.0)),
    )
    outputs = (Output("torque", "N*m", "drag torque T on the body (opposes omega)"),)
    kernel = housing_drag_kernel

    @classmethod
    def pack(cls, values):
        return np.array([values["c"], values["T_c"], values["omega_s"]], dtype=np.float64)
