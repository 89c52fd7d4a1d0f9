"""Oil and drag blocks (seed eq. 9-17, docs/physics.md section 5) against the oracles of
docs/sources.md sections 2, 3, 6 and 8 (items 1-4).

Two system topologies only: a spin-down rig (a gear on a fixed shaft with bearing and film
drag, constant oil inputs) and a gear/shaft/housing with all three drags wired to one oil
block.
"""
import math

import numpy as np
import pytest

from conftest import model_from, run_text
from rattle.blocks import drag, oil
from rattle.blocks.drag import BearingDrag, ChurningDrag, OilShearDrag
from rattle.blocks.oil import Oil
from rattle.core.block import REQUIRED
from rattle.core.errors import ModelError, ModelErrors

CST = 1e-6
RPM = math.pi / 30.0


def packed(cls, **values):
    """Resolved and packed parameters of a block, defaults filled in (SI values)."""
    full = {}
    for prm in cls.params:
        if prm.name in values:
            full[prm.name] = values[prm.name]
        elif prm.default is not REQUIRED:
            full[prm.name] = prm.default
    return cls.pack(cls.resolve(full))


def call(cls, p, w_a, w_b=0.0, u=()):
    """One kernel call on two bodies turning at w_a and w_b: (tau, y, e)."""
    theta = np.zeros(2)
    omega = np.array([w_a, w_b], dtype=float)
    tau = np.zeros(2)
    y = np.zeros(len(cls.outputs))
    e = np.full(3, np.nan)
    x = np.zeros(0)
    cls.kernel(0.0, theta, omega, np.array([0, 1], dtype=np.int64), p, x, x.copy(),
               np.asarray(u, dtype=float), y, tau, e)
    return tau, y, e


def printed(value, text):
    """``value`` rounds to the printed number ``text`` (half a unit of its last digit)."""
    digits = text.replace(",", "")
    decimals = len(digits.split(".")[1]) if "." in digits else 0
    return abs(value - float(digits)) <= 0.5 * 10.0**-decimals * (1 + 1e-9)


# --- Walther / oil -----------------------------------------------------------------------

def oil_props(nu_40, nu_100, T, rho_ref=870.0, T_rho_ref=288.15, expansion=6.5e-4):
    p = packed(Oil, nu_40=nu_40, nu_100=nu_100, rho_ref=rho_ref, T_rho_ref=T_rho_ref,
               expansion=expansion)
    x = np.zeros(0)
    y = np.zeros(3)
    Oil.kernel(0.0, x, x, np.zeros(0, dtype=np.int64), p, x, x, np.array([T]), y, x, np.zeros(3))
    return y


def test_walther_reproduces_references_and_80C():
    for n40, n100 in [(100, 15), (110, 15.5), (320, 25), (30, 30)]:
        assert oil_props(n40 * CST, n100 * CST, 313.15)[0] == pytest.approx(n40 * CST, rel=1e-13)
        assert oil_props(n40 * CST, n100 * CST, 373.15)[0] == pytest.approx(n100 * CST, rel=1e-13)
    # docs/sources.md section 6: 75W-90 at 80 degC
    for n40, n100, n80 in [(100, 15, "24.8"), (110, 15.5, "26.0"), (120, 16, "27.2")]:
        assert printed(oil_props(n40 * CST, n100 * CST, 353.15)[0] / CST, n80)
    # the straight line in (log T, log log (nu + 0.7)) through the two points
    A, B = oil.walther_constants(100 * CST, 15 * CST)
    for T in (293.15, 353.15):
        nu = oil_props(100 * CST, 15 * CST, T)[0]
        assert math.log10(math.log10(nu / CST + 0.7)) == pytest.approx(A - B * math.log10(T),
                                                                        rel=1e-13)


def test_oil_density_and_dynamic_viscosity():
    nu, rho, eta = oil_props(100 * CST, 15 * CST, 288.15)
    assert rho == 870.0
    nu, rho, eta = oil_props(100 * CST, 15 * CST, 353.15)
    assert rho == pytest.approx(870.0 / (1 + 6.5e-4 * 65.0), rel=1e-15)
    assert eta == pytest.approx(rho * nu, rel=1e-15)
    assert oil_props(100 * CST, 15 * CST, 353.15, expansion=0.0)[1] == 870.0


# --- Palmgren ------------------------------------------------------------------------------

def test_palmgren_si_equals_catalogue_form():
    f0, dm = 3.0, 0.040
    p = packed(BearingDrag, f0=f0, d_m=dm)
    tau, y, e = call(BearingDrag, p, 1000 * RPM, u=[20 * CST])
    assert y[0] == pytest.approx(1.414668e-2, abs=5e-9)  # docs/sources.md section 8, item 1
    worst = 0.0
    for nu_cst in (5.0, 20.0, 100.0, 1000.0):
        for n in (2000 / nu_cst, 100.0, 1000.0, 6000.0):
            if nu_cst * n < 2000:
                continue
            _, y, _ = call(BearingDrag, p, n * RPM, u=[nu_cst * CST])
            catalogue = 1e-7 * f0 * (nu_cst * n) ** (2 / 3) * (dm * 1e3) ** 3 * 1e-3  # N mm -> N m
            worst = max(worst, abs(y[0] / catalogue - 1))
    assert worst < 1e-14


def test_palmgren_low_branch_and_sign():
    f0, dm = 3.0, 0.040
    nu = 30 * CST
    w_lim = 2e-3 / nu * RPM  # nu n = 2e-3 (6.981 rad/s)
    cat = packed(BearingDrag, f0=f0, d_m=dm, low_speed="catalogue")
    cont = packed(BearingDrag, f0=f0, d_m=dm)
    above = call(BearingDrag, cont, w_lim * (1 + 1e-12), u=[nu])[1][0]
    below_cont = call(BearingDrag, cont, w_lim * (1 - 1e-12), u=[nu])[1][0]
    below_cat = call(BearingDrag, cat, w_lim * (1 - 1e-12), u=[nu])[1][0]
    assert below_cat == pytest.approx(16 * f0 * dm**3, rel=1e-15)
    assert below_cat / above == pytest.approx(16 / 1e3 / 2e-3 ** (2 / 3), rel=1e-10)  # 0.8 %
    assert below_cont == pytest.approx(above, rel=1e-11)  # no step
    # regularised sign: odd, |T| = T_low tanh(|w| / eps)
    for w in (1e-4, 0.01, 0.05):
        Tp = call(BearingDrag, cat, w, u=[nu])[1][0]
        Tm = call(BearingDrag, cat, -w, u=[nu])[1][0]
        assert Tp == -Tm
        assert Tp == pytest.approx(16 * f0 * dm**3 * math.tanh(w / 0.01), rel=1e-14)
    assert call(BearingDrag, cat, 0.0, u=[nu])[1][0] == 0.0
    # relative speed: shaft turning too
    _, y, _ = call(BearingDrag, cont, 150.0, 50.0, u=[nu])
    assert y[1] == 100.0
    assert y[0] == pytest.approx(call(BearingDrag, cont, 100.0, u=[nu])[1][0], rel=1e-15)


RIG = """
rattle: 1
name: drag_rig
blocks:
  gear:  {{type: inertia, J: 7.0e-4}}
  shaft: {{type: ground}}
  bearing:
    type: bearing_drag
    connect: {{gear: gear, shaft: shaft}}
    f0: {f0}
    d_m: 40 mm
    low_speed: {low_speed}
    inputs: {{nu: {nu}}}
  film:
    type: oil_shear_drag
    connect: {{gear: gear, other: shaft}}
    films: {films}
    L: 20 mm
    R: 25 mm
    j: 50 um
    inputs: {{eta: {eta}}}
initial:
  gear: {{omega: {omega0}}}
scenario: {{t_end: {t_end}, sample_rate: 1 kHz}}
# max_step: without it the step grows without bound once the gear rests, and a step longer
# than the sample buffer (4096 samples) makes the core's advance() return at once, forever
solver: {{rtol: 1e-10, max_step: 0.1 s}}
"""


def rig(f0=0.0, low_speed="continuous", nu=30 * CST, films=0.0, eta=0.0216, omega0=100.0,
        t_end=1.0):
    return run_text(RIG.format(f0=f0, low_speed=low_speed, nu=nu, films=films, eta=eta,
                               omega0=omega0, t_end=t_end))


def check_energy(res, rel=1e-8):
    ke = res.signals["system.kinetic_energy"]
    diss = res.signals["system.dissipated"]
    assert np.all(np.diff(diss) >= 0.0)
    assert np.max(np.abs(ke + diss - ke[0])) <= rel * ke[0]


@pytest.mark.parametrize("low_speed", ["continuous", "catalogue"])
def test_palmgren_spin_down(low_speed):
    """docs/sources.md section 8, item 2: J w' = -K_p w^(2/3) until nu n = 2e-3, then the
    constant low-speed torque decelerates linearly, and the gear comes to rest."""
    f0, nu, dm, J, w0 = 3.0, 30 * CST, 0.040, 7.0e-4, 100.0
    K = 1e3 * f0 * nu ** (2 / 3) * (30 / math.pi) ** (2 / 3) * dm**3
    assert abs(K - 8.344e-4) <= 0.5e-7
    w_c = 2e-3 / nu * RPM
    t_c = 3 * J * (w0 ** (1 / 3) - w_c ** (1 / 3)) / K
    assert printed(w_c, "6.981") and printed(t_c, "6.872")
    assert printed((w0 ** (1 / 3) - K * 3.436 / (3 * J)) ** 3, "35.17")
    res = rig(f0=f0, low_speed=low_speed, nu=nu, omega0=w0, t_end=10.0)
    t, w = res.time, res.states["gear.omega"]
    first = t < t_c - 1e-3
    exact = (w0 ** (1 / 3) - K * t[first] / (3 * J)) ** 3
    assert np.max(np.abs(w[first] / exact - 1)) < 1e-8
    i = np.argmin(np.abs(t - 3.436))
    assert t[i] == pytest.approx(3.436, abs=1e-9)
    assert printed(w[i], "35.17")
    T_low = 16 * f0 * dm**3 if low_speed == "catalogue" else 1e3 * f0 * 2e-3 ** (2 / 3) * dm**3
    second = (t > t_c + 1e-3) & (w > 0.3)  # tanh(0.3 / 0.01) = 1 to 1e-26
    assert np.count_nonzero(second) > 1000
    assert np.max(np.abs(w[second] - (w_c - T_low / J * (t[second] - t_c)))) < 1e-7
    assert np.all(w > -1e-9)  # the regularised sign never drives it backwards
    assert abs(w[-1]) < 1e-6
    check_energy(res)


@pytest.mark.parametrize("films", [1.0, 2.0])
def test_couette_spin_down(films):
    """docs/sources.md section 8, item 3: w = w0 exp(-c t / J), c = films 2 pi eta L R^3 / j."""
    eta, L, R, j, J = 0.0216, 0.020, 0.025, 50e-6, 7.0e-4
    c1 = 2 * math.pi * eta * L * R**3 / j
    res = rig(films=films, eta=eta, t_end=2.0)
    t, w = res.time, res.states["gear.omega"]
    assert np.max(np.abs(w / (100.0 * np.exp(-films * c1 * t / J)) - 1)) < 1e-8
    check_energy(res)


def test_seed_eq11_is_two_petroff_films():
    eta, L, R, j = 0.0216, 0.020, 0.025, 50e-6
    dn = 1500.0  # rpm
    seed = 4 * math.pi**2 * eta * L * R**3 * dn / (30 * j)
    one = packed(OilShearDrag, L=L, R=R, j=j)
    two = packed(OilShearDrag, L=L, R=R, j=j, films=2.0)
    T1 = call(OilShearDrag, one, 1600 * RPM, 100 * RPM, u=[eta])[1][0]
    T2 = call(OilShearDrag, two, 1600 * RPM, 100 * RPM, u=[eta])[1][0]
    assert T2 == pytest.approx(seed, rel=1e-13)
    assert T2 / T1 == pytest.approx(2.0, rel=1e-15)
    assert T1 == pytest.approx(2 * math.pi**2 * eta * L * R**3 * dn / (30 * j), rel=1e-13)


def test_disc_film():
    """pi eta dw (R_o^4 - R_i^4) / (2 h), checked against a midpoint quadrature of the
    shear stress eta r dw / h over the annulus."""
    eta, Ro, Ri, h, dw = 0.03, 0.040, 0.025, 0.1e-3, 80.0
    p = packed(OilShearDrag, geometry="disc", R_o=Ro, R_i=Ri, h=h)
    T = call(OilShearDrag, p, dw, u=[eta])[1][0]
    r = Ri + (np.arange(20000) + 0.5) * (Ro - Ri) / 20000
    quad = np.sum(eta * r * dw / h * r * 2 * np.pi * r) * (Ro - Ri) / 20000
    assert T == pytest.approx(quad, rel=1e-8)
    assert T == pytest.approx(math.pi * eta * dw * (Ro**4 - Ri**4) / (2 * h), rel=1e-14)


def test_combined_bearing_and_film_spin_down():
    """J w' = -K w^(2/3) - c w is linear in u = w^(1/3): 3 J u' = -K - c u, so
    u = (u0 + K/c) exp(-c t / (3 J)) - K/c while nu n >= 2e-3."""
    f0, nu, dm, J, w0 = 3.0, 30 * CST, 0.040, 7.0e-4, 100.0
    eta, L, R, j = 0.0216, 0.020, 0.025, 50e-6
    K = 1e3 * f0 * nu ** (2 / 3) * (30 / math.pi) ** (2 / 3) * dm**3
    c = 2 * math.pi * eta * L * R**3 / j
    res = rig(f0=f0, nu=nu, films=1.0, eta=eta, omega0=w0, t_end=1.0)
    t, w = res.time, res.states["gear.omega"]
    u = (w0 ** (1 / 3) + K / c) * np.exp(-c * t / (3 * J)) - K / c
    assert w[-1] > 2e-3 / nu * RPM  # still on the upper branch
    assert np.max(np.abs(w / u**3 - 1)) < 1e-8
    T = res.signals["bearing.torque"] + res.signals["film.torque"]
    assert np.allclose(T, K * w ** (2 / 3) + c * w, rtol=1e-12, atol=0)
    check_energy(res)


# --- churning ------------------------------------------------------------------------------

EXAMPLE = dict(R=0.045, B=0.018, Z=40, h_t=4.5e-3, alpha=math.radians(20), h=0.020, V0=1.8e-3)
GEOM = {k: EXAMPLE[k] for k in ("R", "B", "Z", "h_t", "alpha", "h")}
RHO, NU = 870.0, 20 * CST
TABLE = [  # docs/sources.md section 2: rpm, Fr, Re, Re_c, C_lam, C_turb, T_lam, T_turb
    (500, "12.6", "5,301", "2,121", "0.0275", "0.0627", "0.0175", "0.0399"),
    (1000, "50.3", "10,603", "4,241", "0.0103", "0.0185", "0.0263", "0.0471"),
    (2000, "201", "21,206", "8,482", "0.0039", "0.0055", "0.0396", "0.0556"),
    (4000, "805", "42,412", "16,965", "0.0015", "0.0016", "0.0596", "0.0656"),
]


def churn(w, regime="auto", nu=NU, rho=RHO, w_housing=0.0, **kw):
    p = packed(ChurningDrag, **dict(EXAMPLE, regime=regime, **kw))
    return call(ChurningDrag, p, w, w_housing, u=[nu, rho])


def test_immersed_area():
    R, B, h = EXAMPLE["R"], EXAMPLE["B"], EXAMPLE["h"]
    beta = math.acos(1 - h / R)
    assert printed(beta, "0.9818")
    S = drag.immersed_area(**GEOM)
    assert printed(S * 1e4, "58.5")
    # the seed's printed grouping (E4) gives 48.0 cm^2
    a = EXAMPLE["alpha"]
    seed = R**2 * (2 * beta - math.sin(2 * beta)) + (2 * R * B * beta + 2 * 40 * beta
                                                     * EXAMPLE["h_t"] * B) / (math.pi * math.cos(a))
    assert printed(seed * 1e4, "48.0")
    # Z = 0: a plain disc, two circular segments and the cylindrical band
    disc = drag.immersed_area(**dict(GEOM, Z=0))
    assert disc == R**2 * (2 * beta - math.sin(2 * beta)) + 2 * beta * R * B
    segment = R**2 * (beta - math.sin(beta) * math.cos(beta))  # area of one segment
    assert disc == pytest.approx(2 * segment + 2 * beta * R * B, rel=1e-14)
    # fully immersed: both faces, the whole band and all Z teeth
    full = drag.immersed_area(**dict(GEOM, h=2 * R))
    assert full == pytest.approx(2 * math.pi * R**2 + 2 * math.pi * R * B
                                 + 2 * 40 * EXAMPLE["h_t"] * B / math.cos(a), rel=1e-14)


def test_churning_worked_example():
    S = drag.immersed_area(**GEOM)
    for rpm, Fr, Re, Re_c, c_lam, c_turb, T_lam, T_turb in TABLE:
        w = rpm * RPM
        got = drag.churning_coefficients(w, NU, EXAMPLE["R"], EXAMPLE["B"], EXAMPLE["h"],
                                         EXAMPLE["V0"], 9.81)
        for value, text in zip(got, (Fr, Re, Re_c, c_lam, c_turb)):
            assert printed(value, text), (rpm, value, text)
        for regime, C, text in (("laminar", got[3], T_lam), ("turbulent", got[4], T_turb)):
            T = churn(w, regime)[1][0]
            # the kernel's power-law form equals 1/2 rho w^2 S R^3 C_m
            assert T == pytest.approx(0.5 * RHO * w**2 * S * EXAMPLE["R"] ** 3 * C, rel=1e-12)
            assert printed(T, text), (rpm, regime, T, text)
    # E7: at 1000 rpm Re_c says laminar, Re says turbulent
    assert churn(1000 * RPM)[1][1] == 0.0
    assert churn(1000 * RPM, regime_number="Re")[1][1] == 1.0


def test_churning_scaling():
    """T ~ w^0.59 laminar and w^0.24 turbulent; T ~ nu^0.21 laminar, no nu turbulent."""
    lam = churn(4000 * RPM, "laminar")[1][0] / churn(500 * RPM, "laminar")[1][0]
    turb = churn(4000 * RPM, "turbulent")[1][0] / churn(500 * RPM, "turbulent")[1][0]
    assert lam == pytest.approx(8**0.59, rel=1e-12)
    assert printed(lam, "3.41")
    assert turb == pytest.approx(8**0.24, rel=1e-12)
    # 8^0.24 = 1.6472 (docs/sources.md section 2); the rounded table values 0.0656 / 0.0399
    # give 1.644
    assert printed(turb, "1.647")
    for regime, expo in (("laminar", 0.21), ("turbulent", 0.0)):
        r = churn(300.0, regime, nu=60 * CST)[1][0] / churn(300.0, regime, nu=20 * CST)[1][0]
        assert r == pytest.approx(3.0**expo, rel=1e-12)


@pytest.mark.parametrize("number, length", [("Re_c", EXAMPLE["B"]), ("Re", EXAMPLE["R"])])
def test_churning_blend_is_continuous(number, length):
    """Laminar up to N = 6000, turbulent from 9000, continuous at both ends."""
    w_of = lambda N: N * NU / (EXAMPLE["R"] * length)  # noqa: E731
    for N, regime in ((6000.0, "laminar"), (9000.0, "turbulent")):
        w = w_of(N)
        lo = churn(w * (1 - 1e-12), regime_number=number)[1][0]
        hi = churn(w * (1 + 1e-12), regime_number=number)[1][0]
        assert hi == pytest.approx(lo, rel=1e-10)
        assert churn(w, regime_number=number)[1][0] == pytest.approx(
            churn(w, regime)[1][0], rel=1e-14)
    for N, regime in ((3000.0, "laminar"), (20000.0, "turbulent")):
        assert churn(w_of(N), regime_number=number)[1][0] == churn(w_of(N), regime)[1][0]
    # in between: the log-linear weight of the two correlations
    w = w_of(7500.0)
    s = math.log(7500 / 6000) / math.log(9000 / 6000)
    _, y, _ = churn(w, regime_number=number)
    assert y[1] == pytest.approx(s, rel=1e-14)
    assert y[0] == pytest.approx((1 - s) * churn(w, "laminar")[1][0]
                                 + s * churn(w, "turbulent")[1][0], rel=1e-14)
    # a fine sweep across the band has no jump larger than its smooth increments
    ws = np.linspace(w_of(5000.0), w_of(10000.0), 20001)
    T = np.array([churn(v, regime_number=number)[1][0] for v in ws])
    assert np.max(np.abs(np.diff(T))) < 3 * np.median(np.abs(np.diff(T)))


def test_churning_at_standstill():
    eps = 0.01
    T_eps = churn(eps, "laminar")[1][0]
    for w in (0.0, 1e-300, 1e-12, 1e-3, 0.5 * eps):
        tau, y, e = churn(w, "laminar")
        assert np.all(np.isfinite(tau)) and np.all(np.isfinite(y)) and np.all(np.isfinite(e))
        assert y[0] == pytest.approx(T_eps * w / eps, rel=1e-14, abs=0)
    assert churn(eps * (1 - 1e-12))[1][0] == pytest.approx(churn(eps * (1 + 1e-12))[1][0],
                                                           rel=1e-10)
    # the pure power law (omega_eps = 0) also goes to zero without NaN: T ~ w^0.59
    for regime, expo in (("laminar", 0.59), ("turbulent", 0.24)):
        assert churn(0.0, regime, omega_eps=0.0)[1][0] == 0.0
        r = churn(1e-8, regime, omega_eps=0.0)[1][0] / churn(1e-6, regime, omega_eps=0.0)[1][0]
        assert r == pytest.approx(0.01**expo, rel=1e-12)


# --- every term dissipates -----------------------------------------------------------------

SPEEDS = np.concatenate([-np.logspace(-12, 3.5, 60), [0.0], np.logspace(-12, 3.5, 60)])


@pytest.mark.parametrize("which", ["bearing_c", "bearing_k", "shear_j", "shear_d", "churn_a",
                                   "churn_p", "churn_re"])
def test_every_drag_dissipates(which):
    cases = {
        "bearing_c": (BearingDrag, dict(f0=3.0, d_m=0.04), [30 * CST]),
        "bearing_k": (BearingDrag, dict(f0=12.0, d_m=0.03, low_speed="catalogue"), [1e-3]),
        "shear_j": (OilShearDrag, dict(L=0.02, R=0.025, j=5e-5, films=2.0), [0.02]),
        "shear_d": (OilShearDrag, dict(geometry="disc", R_o=0.04, R_i=0.02, h=1e-4), [0.02]),
        "churn_a": (ChurningDrag, dict(EXAMPLE), [NU, RHO]),
        "churn_p": (ChurningDrag, dict(EXAMPLE, omega_eps=0.0), [NU, RHO]),
        "churn_re": (ChurningDrag, dict(EXAMPLE, regime_number="Re", h=0.09), [5 * CST, RHO]),
    }
    cls, values, u = cases[which]
    p = packed(cls, **values)
    for w_b in (0.0, 60.0, -250.0):
        for dw in SPEEDS:
            w = (w_b + dw) - w_b  # the relative speed the kernel sees, in floating point
            tau, y, e = call(cls, p, w_b + dw, w_b, u=u)
            assert np.all(np.isfinite(tau)) and np.all(np.isfinite(y)) and np.all(np.isfinite(e))
            assert tau[0] + tau[1] == 0.0  # equal and opposite
            assert tau[0] * w <= 0.0  # opposes the relative motion
            assert y[0] * w >= 0.0
            assert e[0] == 0.0 and e[2] == 0.0
            assert e[1] >= 0.0
            # dissipated power = power taken from the two bodies
            taken = -(tau[0] * (w_b + dw) + tau[1] * w_b)
            assert e[1] == pytest.approx(taken, rel=1e-9, abs=1e-12 * abs(tau[0]) * 300)
            if w != 0.0:
                assert e[1] > 0.0 or y[0] == 0.0


# --- one oil, every drag ---------------------------------------------------------------------

GEARBOX = """
rattle: 1
name: oil_gearbox
blocks:
  oil:
    type: oil
    nu_40: 100 cSt
    nu_100: 15 cSt
    rho_ref: 880 kg/m^3
    inputs: {{temperature: {T}}}
  gear:    {{type: inertia, J: 7.0e-4}}
  shaft:   {{type: inertia, J: 2.0e-3}}
  housing: {{type: ground}}
  bearing:
    type: bearing_drag
    connect: {{gear: gear, shaft: shaft}}
    f0: 3
    d_m: 40 mm
    inputs: {{nu: oil.nu}}
  film:
    type: oil_shear_drag
    connect: {{gear: gear, other: shaft}}
    L: 20 mm
    R: 25 mm
    j: 50 um
    inputs: {{eta: oil.eta}}
  churn:
    type: churning_drag
    connect: {{gear: gear, housing: housing}}
    R: 45 mm
    B: 18 mm
    Z: 40
    h_t: 4.5 mm
    alpha: 20 deg
    h: 20 mm
    V0: 1.8 L
    inputs: {{nu: oil.nu, rho: oil.rho}}
initial:
  gear: {{omega: 400}}
  shaft: {{omega: 150}}
scenario: {{t_end: 1.5, sample_rate: 200}}
solver: {{rtol: 1e-9, max_step: 0.1 s}}
"""


def test_one_oil_temperature_drives_every_drag():
    c_film = 2 * math.pi * 0.020 * 0.025**3 / 50e-6
    S = drag.immersed_area(**GEOM)
    R = EXAMPLE["R"]
    runs = {}
    for T in (313.15, 353.15, 373.15):
        res = run_text(GEARBOX.format(T=T))
        runs[T] = res
        nu, rho, eta = (res.signals[f"oil.{k}"] for k in ("nu", "rho", "eta"))
        ref = oil_props(100 * CST, 15 * CST, T, rho_ref=880.0)
        assert np.all(nu == ref[0]) and np.all(rho == ref[1]) and np.all(eta == ref[2])
        wg, ws = res.states["gear.omega"], res.states["shaft.omega"]
        # every drag sees this oil: compare with the laws evaluated independently
        w = wg - ws
        assert w[0] > 0 > w[-1]  # the shaft overtakes the gear that the churning brakes
        x = nu * np.abs(w) * 30 / math.pi
        T_b = 1e3 * 3 * np.maximum(x, 2e-3) ** (2 / 3) * 0.04**3 * np.tanh(w / 0.01)
        assert np.allclose(res.signals["bearing.torque"], T_b, rtol=1e-12, atol=0)
        assert np.allclose(res.signals["film.torque"], eta * c_film * (wg - ws), rtol=1e-12,
                           atol=0)
        expect = []
        assert np.all(wg > 1.0)
        for w, v, r in zip(wg, nu, rho):
            _, _, Re_c, c_lam, c_turb = drag.churning_coefficients(w, v, R, EXAMPLE["B"],
                                                                   EXAMPLE["h"], 1.8e-3, 9.81)
            s = min(1.0, max(0.0, math.log(Re_c / 6000) / math.log(1.5)))
            expect.append(0.5 * r * w * w * S * R**3 * ((1 - s) * c_lam + s * c_turb))
        assert np.allclose(res.signals["churn.torque"], expect, rtol=1e-11, atol=0)
        check_energy(res, rel=1e-7)
    # the temperature moves all drags at once; at t = 0 (same speeds) by the oil's ratios
    cold, hot = runs[313.15], runs[373.15]
    r_nu = hot.signals["oil.nu"][0] / cold.signals["oil.nu"][0]
    assert r_nu == pytest.approx(15 / 100, rel=1e-12)
    r_eta = hot.signals["oil.eta"][0] / cold.signals["oil.eta"][0]
    assert hot.signals["bearing.torque"][0] / cold.signals["bearing.torque"][0] == pytest.approx(
        r_nu ** (2 / 3), rel=1e-12)
    assert hot.signals["film.torque"][0] / cold.signals["film.torque"][0] == pytest.approx(
        r_eta, rel=1e-12)
    # churning: laminar when cold (Re_c = 3240), turbulent when hot (Re_c = 21600)
    assert cold.signals["churn.turbulent_fraction"][0] == 0.0
    assert hot.signals["churn.turbulent_fraction"][0] == 1.0


# --- parameter checks (no simulation) --------------------------------------------------------

@pytest.mark.parametrize("block, field", [
    ("{type: oil_shear_drag, connect: {gear: g, other: s}, L: 0.02, R: 0.02, "
     "inputs: {eta: 0.02}}", "j"),
    ("{type: oil_shear_drag, connect: {gear: g, other: s}, geometry: disc, R_o: 0.02, "
     "R_i: 0.03, h: 1e-4, inputs: {eta: 0.02}}", "R_i"),
    ("{type: churning_drag, connect: {gear: g, housing: s}, R: 0.045, B: 0.018, Z: 40, "
     "h_t: 0.004, h: 0.1, V0: 1.8 L, inputs: {nu: 20 cSt, rho: 870}}", "h"),
    ("{type: oil, nu_40: 15 cSt, nu_100: 100 cSt}", "nu_100"),
])
def test_bad_parameters_are_reported(block, field):
    text = f"""
    rattle: 1
    blocks:
      g: {{type: inertia, J: 1e-3}}
      s: {{type: ground}}
      x: {block}
    """
    with pytest.raises((ModelError, ModelErrors)) as info:
        model_from(text)
    assert f"blocks.x.{field}:" in str(info.value)
