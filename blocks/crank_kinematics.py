"""Slider-crank kinematics, cylinder pressure work and a default pressure curve (numpy), for
the ``crank_engine`` block and its tests (docs/physics.md section 13). The derivatives s', s''
are one function, :func:`slider_crank`: the kernel's (compiled, scalar) and the array
helpers' (:func:`piston_velocity_ratio`, :func:`piston_acceleration_ratio`, plain numpy).

Angles: ``x`` is a cylinder's crank angle from its top dead centre (rad); ``phi`` its cycle
angle over the four-stroke cycle, 0 = firing TDC, 0..4 pi (expansion, exhaust, intake,
compression). r crank radius, l con-rod length, lambda = r / l (all SI).
"""
import functools
import math

import numpy as np

from ..core.block import ParamError
from ..core.jit import jit

FOUR_PI = 4.0 * math.pi


def piston_position(x, r, l):
    """Piston travel from TDC s(x) = r (1 - cos x) + l (1 - sqrt(1 - lambda^2 sin^2 x)), m."""
    lam = r / l
    return r * (1.0 - np.cos(x)) + l * (1.0 - np.sqrt(1.0 - (lam * np.sin(x)) ** 2))


def _slider_crank(x, r, l):
    """(s'(x), s''(x)) of the piston travel s from TDC, exact slider-crank; x a crank angle
    (rad, a float or an array), r crank radius and l con-rod length (m); D = sqrt(1 -
    lambda^2 sin^2 x), lambda = r / l:

        s'(x)  = ds/dx = r sin x (1 + lambda cos x / D)                              (m/rad)
        s''(x) = r [cos x + lambda (cos 2x / D + lambda^2 sin^2 x cos^2 x / D^3)]  (m/rad^2)
    """
    lam = r / l
    sx = np.sin(x)
    cx = np.cos(x)
    D = np.sqrt(1.0 - lam * lam * sx * sx)
    ds = r * sx * (1.0 + lam * cx / D)
    dds = r * (cx + lam * (np.cos(2.0 * x) / D + lam * lam * sx * sx * cx * cx / (D * D * D)))
    return ds, dds


#: the compiled scalar form of :func:`_slider_crank` that the crank_engine kernel calls
slider_crank = jit(_slider_crank)


def piston_velocity_ratio(x, r, l):
    """s'(x) = ds/dx = r sin x (1 + lambda cos x / D), D = sqrt(1 - lambda^2 sin^2 x), m/rad."""
    return _slider_crank(x, r, l)[0]


def piston_acceleration_ratio(x, r, l):
    """s''(x) = r [cos x + lambda (cos 2x / D + lambda^2 sin^2 x cos^2 x / D^3)], m/rad^2."""
    return _slider_crank(x, r, l)[1]


def inertia_torque(x, omega, m_rec, r, l):
    """Torque on the crank of one reciprocating mass at constant crank speed, N m:
    T = -m_rec s'(x) s''(x) omega^2 (the d/dt of its kinetic energy 1/2 m s'^2 omega^2)."""
    ds, dds = _slider_crank(x, r, l)
    return -m_rec * ds * dds * omega**2


def cylinder_volume(x, bore, r, l, compression_ratio):
    """V(x) = V_c + A s(x), A = pi bore^2 / 4, V_c = V_d / (eps - 1), V_d = 2 r A; m^3."""
    A = 0.25 * math.pi * bore**2
    V_c = 2.0 * r * A / (compression_ratio - 1.0)
    return V_c + A * piston_position(x, r, l)


@functools.cache
def _gauss_legendre(n):
    """Nodes and weights of the n-point Gauss-Legendre rule on [-1, 1] (numpy.polynomial is
    imported here, on first use, not with every run: it takes 8 ms)."""
    import numpy.polynomial.legendre

    return numpy.polynomial.legendre.leggauss(n)


def _segment_volume_means(phi, bore, r, l):
    """Mean of A s over each segment [phi_k, phi_k+1] (6-point Gauss-Legendre), m^3."""
    x_gl, w_gl = _gauss_legendre(6)
    a, b = phi[:-1, None], phi[1:, None]
    xs = 0.5 * (a + b) + 0.5 * (b - a) * x_gl[None, :]
    A = 0.25 * math.pi * bore**2
    return 0.5 * (A * piston_position(xs, r, l)) @ w_gl


def indicated_work(phi, p, bore, r, l):
    """Indicated work per cycle W = closed integral of p dV (J) of a pressure that is linear in
    phi between the table points (phi over one 4 pi cycle, periodic).

    By parts on each segment: int p dV = [p V] - p' int V dphi, with the mean of V from a
    6-point Gauss-Legendre rule (exact to rounding for the smooth V on short segments). It
    uses V, not s', so it checks the kernel's torque p A s' independently."""
    phi = np.asarray(phi, float)
    p = np.asarray(p, float)
    A = 0.25 * math.pi * bore**2
    V = A * piston_position(phi, r, l)  # the clearance volume adds nothing to a closed loop
    Vbar = _segment_volume_means(phi, bore, r, l)
    dp = np.diff(p)
    return float(np.sum(p[1:] * V[1:] - p[:-1] * V[:-1] - dp * Vbar))


def wiebe_burned_fraction(phi, start, duration, a=5.0, m=2.0):
    """Wiebe function x_b = 1 - exp(-a ((phi - start) / duration)^(m + 1)), 0 before start."""
    z = np.clip((np.asarray(phi, float) - start) / duration, 0.0, None)
    return 1.0 - np.exp(-a * z ** (m + 1.0))


def closed_cycle_pressure(bore, r, l, compression_ratio, p_intake, p_exhaust, n_poly,
                          burn_start, burn_duration, wiebe_a, wiebe_m, imep,
                          points_per_cycle=1440, refine=16):
    """A default cylinder-pressure curve: (phi, p, Q), phi over 0..4 pi (points_per_cycle + 1
    points, the last repeats the first), p absolute (Pa), Q the apparent heat release (J).

    Valves at the dead centres: exhaust at p_exhaust (pi..2 pi), intake at p_intake
    (2 pi..3 pi); closed from IVC (3 pi) to EVO (5 pi = pi of the next cycle) with the
    single-zone first law of a gas of constant polytropic exponent n and a Wiebe burn,

        dp/dphi = -n p V'/V + (n - 1) Q x_b'(phi) / V,

    whose solution p = p_intake (V_max / V)^n + Q p_1, p_1 = (n - 1) V^-n int V^(n-1) dx_b,
    is linear in Q. Q is chosen so that the curve's net indicated work
    (indicated_work, pumping loop included) equals imep V_d. At EVO and at the gas-exchange TDC
    the pressure steps within one table interval (blowdown; exhaust to intake)."""
    N = int(points_per_cycle)
    if N % 4:
        raise ValueError("points_per_cycle must be a multiple of 4")
    phi = np.linspace(0.0, FOUR_PI, N + 1)
    A = 0.25 * math.pi * bore**2
    V_d = 2.0 * r * A
    # closed part on a refined grid of psi = 3 pi .. 5 pi
    n_closed = N // 2 * refine
    psi = np.linspace(3.0 * math.pi, 5.0 * math.pi, n_closed + 1)
    V = cylinder_volume(psi, bore, r, l, compression_ratio)
    p_mot = p_intake * (V[0] / V) ** n_poly
    xb = wiebe_burned_fraction(psi, FOUR_PI + burn_start, burn_duration, wiebe_a, wiebe_m)
    g = V ** (n_poly - 1.0)
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (g[1:] + g[:-1]) * np.diff(xb))])
    p_one = (n_poly - 1.0) * integral / V**n_poly  # pressure per joule released
    closed_mot = np.interp(np.where(phi < 3.0 * math.pi - 1e-12, phi + FOUR_PI, phi), psi, p_mot)
    closed_one = np.interp(np.where(phi < 3.0 * math.pi - 1e-12, phi + FOUR_PI, phi), psi, p_one)
    k_evo, k_gtdc, k_ivc = N // 4, N // 2, 3 * N // 4
    base = closed_mot.copy()
    unit = closed_one.copy()
    # open part: exhaust after EVO (the point at EVO keeps the closed value), intake after the
    # gas-exchange TDC (the point at TDC keeps the exhaust value), closed again from IVC
    base[k_evo + 1:k_gtdc + 1] = p_exhaust
    base[k_gtdc + 1:k_ivc] = p_intake
    unit[k_evo + 1:k_ivc] = 0.0
    W_base = indicated_work(phi, base, bore, r, l)
    W_unit = indicated_work(phi, unit, bore, r, l)
    if not W_unit > 0.0:
        raise ParamError("burn_start", "the burn does no work (burn_start and burn_duration?)",
                         also=("burn_duration",))
    Q = (imep * V_d - W_base) / W_unit
    if Q < 0.0:
        raise ValueError(f"imep {imep:g} Pa is below the motored loop's "
                         f"{W_base / V_d:g} Pa")
    return phi, base + Q * unit, Q
