"""LuGre tyre: steady-state closed forms, transients, convergence of the discretised patch,
symmetry, standstill and energy (docs/physics.md section 7; docs/sources.md 1.3-1.4, oracles 9-10).

Kernel laws are checked by calling the kernel directly (the discretised steady state is the
solution of the linear system dz/dt = 0, assembled from kernel calls). Two model topologies
are compiled: a wheel and a body joined by a lumped tyre, and the same with a distributed
patch of N = 20 elements. With inertias of 1e12 the speeds, hence the slip, stay constant.
"""
import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from rattle.blocks.tire import (LugreTire, element_weights, kappa_ss_factor, lugre_tire_kernel,
                                stribeck)
from rattle.core.block import REQUIRED, ParamError
from rattle.core.errors import ModelError

from conftest import run_text

# nominal set of Canudas de Wit & Tsiotras 1999 (docs/sources.md 1.4); sigma1 is ours
S0, S2, MUC, MUS, VS, LAM, L = 40.0, 0.0018, 0.5, 0.9, 12.5, 0.5, 0.25
R = 0.3
WR = 20.0  # omega r of the docs/sources.md 1.4 table (m/s)
W = WR / R

# docs/sources.md 1.4, steady state at omega r = 20 m/s:
# s, g, mu distributed, kappa_ss L, mu lumped kappa = 7/(6L), mu lumped kappa = 1/L
TABLE = [
    (0.01, 0.8525, 0.04846, 1.962, 0.07824, 0.08986),
    (0.05, 0.8015, 0.20700, 1.813, 0.28105, 0.30971),
    (0.10, 0.7681, 0.34221, 1.651, 0.40870, 0.43803),
    (0.20, 0.7272, 0.48688, 1.419, 0.51780, 0.54049),
    (0.50, 0.6635, 0.59353, 1.152, 0.59258, 0.60380),
    (1.00, 0.6129, 0.61134, 1.065, 0.60800, 0.61351),
]


# --- closed forms (docs/sources.md 1.3) ----------------------------------------------------
def g_of(vr):
    return MUC + (MUS - MUC) * math.exp(-abs(vr / VS) ** LAM)


def mu_distributed_ss(vr, wr=WR, load="uniform"):
    """Steady state of the distributed patch; uniform load in closed form, parabolic by
    quadrature of z_ss(zeta) = sgn(v_r) (g / sigma0) (1 - exp(-zeta / Z))."""
    g = g_of(vr)
    if vr == 0.0:
        return 0.0
    a = L * S0 * abs(vr) / (abs(wr) * g)  # L / Z
    if load == "uniform":
        core = 1.0 - (1.0 - math.exp(-a)) / a
    else:
        core = quad(lambda u: 6 * u * (1 - u) * (1 - math.exp(-a * u)), 0.0, 1.0,
                    epsabs=1e-14, epsrel=1e-12)[0]
    return math.copysign(g * core, vr) + S2 * vr


def mu_lumped_ss(vr, kappa, wr=WR):
    zbar = vr / (S0 * abs(vr) / g_of(vr) + kappa * abs(wr))
    return S0 * zbar + S2 * vr


def mu_lumped_transient(t, vr, kappa, sigma1, wr=WR):
    """zbar = zbar_ss (1 - exp(-t / tau)), tau = 1 / (C0 + kappa |omega r|)."""
    rate = S0 * abs(vr) / g_of(vr) + kappa * abs(wr)
    zss = vr / rate
    return S0 * zss * (1 - np.exp(-rate * t)) + sigma1 * zss * rate * np.exp(-rate * t) + S2 * vr


def mu_distributed_transient(t, vr, sigma1, wr=WR):
    """Uniform load, from z = 0: z(zeta, t) = (v_r / C0)(1 - exp(-C0 min(t, zeta / c)));
    the mean of z and of its local rate in closed form; steady from t = L / c on."""
    c = abs(wr)
    C0 = S0 * abs(vr) / g_of(vr)
    t = np.minimum(t, L / c)
    decay = 1 - np.exp(-C0 * t)
    zbar = vr / (C0 * L) * (c * t - c / C0 * decay + (L - c * t) * decay)
    rate = vr * np.exp(-C0 * t) * (L - c * t) / L
    return S0 * zbar + sigma1 * rate + S2 * vr


# --- the kernel, called directly ------------------------------------------------------------
def tire_values(**kw):
    vals = {p.name: p.default for p in LugreTire.params if p.default is not REQUIRED}
    vals.update(r=R, f_rr=0.0)
    vals.update(kw)
    return LugreTire.resolve(vals)


class Kernel:
    """The tyre kernel for one set of values; speeds omega (wheel) and v (body)."""

    def __init__(self, **kw):
        self.values = tire_values(**kw)
        self.p = LugreTire.pack(self.values)
        self.n = len(LugreTire.internal_states(self.values))

    def __call__(self, x, w, v, Fn=1000.0):
        theta = np.array([0.3, 2.0])
        omega = np.array([w, v], dtype=float)
        dx = np.zeros(self.n)
        y = np.zeros(5)
        tau = np.zeros(2)
        e = np.zeros(3)
        lugre_tire_kernel(0.0, theta, omega, np.array([0, 1], np.int64), self.p,
                          np.asarray(x, dtype=float), dx, np.array([Fn]), y, tau, e)
        return dx, y, tau, e

    def steady(self, w, v):
        """States with dz/dt = 0 (the equations are linear in z at fixed speeds)."""
        b = self(np.zeros(self.n), w, v)[0]
        A = np.empty((self.n, self.n))
        for j in range(self.n):
            A[:, j] = self(np.eye(self.n)[j], w, v)[0] - b
        z = np.linalg.solve(A, -b)
        dx, y, _, _ = self(z, w, v)
        assert np.abs(dx).max() < 1e-9  # round-off of fluxes c z / h ~ 1e3 m/s
        return z, y

    def mu_ss(self, s, wr=WR):
        return self.steady(wr / R, wr * (1 - s))[1][1]

    def transient(self, w, v, t_end, times, sigma1):
        sol = solve_ivp(lambda t, x: self(x, w, v)[0], (0.0, t_end), np.zeros(self.n),
                        t_eval=times, method="DOP853", rtol=1e-11, atol=1e-15)
        return np.array([self(sol.y[:, k], w, v)[1][1] for k in range(len(times))])


def observed_order(errors):
    """log2 of successive error ratios under halving of the element size."""
    e = np.abs(np.asarray(errors))
    return np.log2(e[:-1] / e[1:])


def assert_converges(errs, order):
    """Errors on meshes N = 10 .. 320: monotone from N = 20 on, of one sign there, and the
    observed order of the finest pair within 0.07 of the scheme's order (at large slip the
    profile's decay length Z is a few elements wide on coarse meshes: pre-asymptotic)."""
    e = np.asarray(errs)
    p = observed_order(e)
    assert np.all(np.abs(e[2:]) < np.abs(e[1:-1])), e
    assert np.all(np.sign(e[1:]) == np.sign(e[-1])), e
    assert abs(p[-1] - order) < 0.07, p


# --- closed forms and lumped steady state ---------------------------------------------------
def test_closed_forms_reproduce_the_literature_table():
    """The oracle functions of this file reproduce docs/sources.md 1.4 to its 4-5 digits, and
    the kernel's kappa_ss factor gives its kappa_ss L column."""
    for s, g, mu_d, kss, mu_76, mu_1 in TABLE:
        vr = s * WR
        assert g_of(vr) == pytest.approx(g, abs=5e-5)
        assert mu_distributed_ss(vr) == pytest.approx(mu_d, abs=5e-6)
        assert mu_lumped_ss(vr, 7 / (6 * L)) == pytest.approx(mu_76, abs=5e-6)
        assert mu_lumped_ss(vr, 1 / L) == pytest.approx(mu_1, abs=5e-6)
        a = L * S0 * vr / (WR * g_of(vr))
        assert kappa_ss_factor(a) == pytest.approx(kss, abs=5e-4)
        assert stribeck(vr, MUC, MUS, VS, LAM) == g_of(vr)
    # the small-slip slope of the distributed steady state: sigma0 L / 2 + sigma2 omega r
    ds = 1e-6
    slope = (mu_distributed_ss(ds * WR) - mu_distributed_ss(-ds * WR)) / (2 * ds)
    assert slope == pytest.approx(S0 * L / 2 + S2 * WR, rel=1e-5)


def test_kappa_ss_factor_limits_and_branch_continuity():
    """kappa_ss L -> 2 at a -> 0, -> 1 at a -> inf; the small-a series joins the closed
    form continuously at a = 1e-2."""
    assert kappa_ss_factor(0.0) == 2.0
    assert kappa_ss_factor(math.inf) == 1.0
    assert kappa_ss_factor(1e300) == 1.0
    a = 1e-2
    below, above = kappa_ss_factor(a * (1 - 1e-15)), kappa_ss_factor(a)
    em = -math.expm1(-a)
    assert above == pytest.approx(em / (1 - em / a), rel=1e-15)
    assert below == pytest.approx(above, rel=2e-12)
    # monotone from 2 to 1
    vals = [kappa_ss_factor(a) for a in np.logspace(-6, 3, 200)]
    assert all(2.0 >= v1 > v2 >= 1.0 for v1, v2 in zip(vals, vals[1:]))


@pytest.mark.parametrize("row", TABLE)
def test_lumped_steady_state(row):
    """Lumped with kappa_ss equals the distributed closed form to round-off; with kappa =
    7/(6L) and 1/L it gives the table's lumped columns (0.40870 at s = 0.1)."""
    s, _, mu_d, _, mu_76, mu_1 = row
    assert Kernel().mu_ss(s) == pytest.approx(mu_distributed_ss(s * WR), rel=1e-13, abs=1e-15)
    assert Kernel().mu_ss(s) == pytest.approx(mu_d, abs=5e-6)
    assert Kernel(kappa=7 / (6 * L)).mu_ss(s) == pytest.approx(mu_76, abs=5e-6)
    assert Kernel(kappa=f"{1 / L} 1/m").mu_ss(s) == pytest.approx(mu_1, abs=5e-6)


# --- distributed patch: convergence ------------------------------------------------------
NS = (10, 20, 40, 80, 160, 320)


@pytest.mark.parametrize("scheme,order", [("upwind1", 1.0), ("upwind2", 2.0)])
@pytest.mark.parametrize("s", [0.01, 0.1, 0.5])
def test_distributed_steady_state_converges_to_the_closed_form(scheme, order, s):
    """Uniform load: the error of mu falls as (L/N)^p, p = 1 (upwind1) or 2 (upwind2); at
    s = 0.1 the limit is the table's 0.34221. Measured at s = 0.1: upwind2 error -1.15e-3
    (N=10), -2.92e-4 (20), -4.6e-6 (160), order 1.91 -> 2.00; upwind1 +1.30e-2 (10),
    +6.65e-3 (20), order 0.94 -> 1.00."""
    exact = mu_distributed_ss(s * WR)
    errs = [Kernel(model="distributed", N=n, scheme=scheme).mu_ss(s) - exact for n in NS]
    assert_converges(errs, order)
    if s == 0.1:
        # Richardson extrapolation of the two finest meshes hits the table value
        rich = exact + errs[-1] + (errs[-1] - errs[-2]) / (2 ** order - 1)
        assert rich == pytest.approx(0.34221, abs=5e-6)


def test_parabolic_load_converges_with_exact_element_weights():
    """Parabolic load f_n = 6 F_n zeta (L - zeta) / L^3: the weights are exact integrals (sum
    1, symmetric), and the steady state converges at second order to the quadrature of the
    closed-form z_ss(zeta) against f_n."""
    w = element_weights(7, "parabolic")
    assert w.sum() == pytest.approx(1.0, rel=1e-15)
    np.testing.assert_allclose(w, w[::-1], rtol=1e-13)
    x = np.linspace(0, 1 / 7, 2001)
    assert w[0] == pytest.approx(np.trapezoid(6 * x * (1 - x), x), rel=1e-7)
    for s in (0.05, 0.5):
        exact = mu_distributed_ss(s * WR, load="parabolic")
        errs = [Kernel(model="distributed", N=n, load="parabolic").mu_ss(s) - exact
                for n in NS]
        assert_converges(errs, 2.0)
    # the same small-slip slope sigma0 L / 2 as the uniform load (z_ss grows linearly from
    # the leading edge and both loads have their centroid at L/2); at larger slip more of the
    # parabolic load sits where the bristles have saturated (f_n = 0 at the leading edge)
    ds = 1e-6
    slope = (mu_distributed_ss(ds * WR, load="parabolic")
             - mu_distributed_ss(-ds * WR, load="parabolic")) / (2 * ds)
    assert slope == pytest.approx(S0 * L / 2 + S2 * WR, rel=1e-5)
    for s in (0.05, 0.2, 0.5):
        assert mu_distributed_ss(s * WR, load="parabolic") > mu_distributed_ss(s * WR)


def test_distributed_transient_converges_to_the_closed_form():
    """From z = 0 at constant slip (s = 0.1, omega r = 20 m/s): the closed form reaches its
    steady state exactly at t = L / |omega r| = 12.5 ms, where zbar = 8.4652e-3 m and
    mu = 0.34221. The semi-discrete patch converges to the transient (RMS error over three
    transit times, order about 0.85-1: the closed form has a kink at t = L/c) and, after two
    transit times, to the steady state at the scheme's order."""
    vr = 0.1 * WR
    T = L / WR
    assert T == 0.0125
    sigma1 = 0.5
    assert (mu_distributed_transient(T, vr, sigma1) - S2 * vr) / S0 == pytest.approx(
        8.4652e-3, abs=5e-8)
    assert mu_distributed_transient(np.array([T, 2 * T]), vr, sigma1) == pytest.approx(
        mu_distributed_ss(vr), rel=1e-14)
    times = np.linspace(0, 3 * T, 151)
    exact = mu_distributed_transient(times, vr, sigma1)
    late = times >= 2 * T
    for scheme, order in (("upwind1", 1.0), ("upwind2", 2.0)):
        rms, tail = [], []
        for n in (20, 40, 80, 160):
            mu = Kernel(model="distributed", N=n, scheme=scheme, sigma1=sigma1).transient(
                W, WR - vr, 3 * T, times, sigma1)
            assert mu[0] == pytest.approx(sigma1 * vr + S2 * vr, rel=1e-12)  # the spike
            rms.append(np.sqrt(np.mean((mu - exact) ** 2)))
            tail.append(np.abs(mu - exact)[late].max())
        assert np.all(observed_order(rms) > 0.8), rms
        assert np.all(np.abs(observed_order(tail) - order) < 0.1), tail


# --- symmetry, zero slip, standstill, energy entries -------------------------------------
KINDS = [dict(), dict(kappa=7 / (6 * L)), dict(model="distributed", N=9),
         dict(model="distributed", N=9, scheme="upwind1"),
         dict(model="distributed", N=9, load="parabolic")]


@pytest.mark.parametrize("kw", KINDS)
def test_odd_symmetry_and_zero_slip(kw):
    """mu(-s) = -mu(s) at the same omega r; reversing the motion (omega, v) -> (-omega, -v)
    mirrors the patch and reverses the force; v_r = 0 from z = 0 gives no force and no
    change of state, and a deflection left over at v_r = 0 relaxes (transport)."""
    k = Kernel(**kw)
    for s in (0.02, 0.1, 0.7):
        z, y = k.steady(W, WR * (1 - s))
        zm, ym = k.steady(W, WR * (1 + s))
        assert ym[1] == pytest.approx(-y[1], rel=1e-13)
        zr, yr = k.steady(-W, -WR * (1 - s))
        assert yr[1] == pytest.approx(-y[1], rel=1e-13)
        np.testing.assert_allclose(zr, -z[::-1], rtol=1e-12, atol=1e-18)  # mirrored patch
    dx, y, tau, e = k(np.zeros(k.n), W, WR)
    assert np.all(dx == 0.0) and y[0] == 0.0 and np.all(tau == 0.0) and e[1] == 0.0
    # the steady profile of s = 0.1, then v_r = 0: the tread carries the deflection out
    z0 = k.steady(W, WR * 0.9)[0]
    dx, y, tau, e = k(z0, W, WR)
    weights = k.p[17:] if k.n > 1 else np.ones(1)
    assert np.dot(weights, dx) < 0.0
    assert np.all(k.steady(W, WR)[0] == 0.0)


@pytest.mark.parametrize("kw", KINDS)
def test_standstill_is_finite(kw):
    """No NaN at v_r = 0, omega = 0, v = 0 (|v_r|^lambda, a = L/Z division), with or without
    a deflection; a locked wheel on a moving car and a wheel spinning on a car at rest."""
    k = Kernel(**kw)
    rng = np.random.default_rng(1)
    for w, v in ((0.0, 0.0), (0.0, 5.0), (5.0, 0.0), (1e-300, 0.0), (0.0, -1e-300),
                 (1e-9, 1e-9 * R)):
        for x in (np.zeros(k.n), rng.normal(0, 1e-3, k.n)):
            for Fn in (1000.0, 0.0, -50.0):
                dx, y, tau, e = k(x, w, v, Fn)
                assert np.all(np.isfinite(dx)) and np.all(np.isfinite(y))
                assert np.all(np.isfinite(tau)) and np.all(np.isfinite(e))
                if Fn <= 0.0:  # a lifted wheel carries nothing
                    assert y[0] == 0.0 and np.all(tau == 0.0) and e[0] == 0.0
    # at standstill from z = 0 nothing moves
    dx, y, tau, e = k(np.zeros(k.n), 0.0, 0.0)
    assert np.all(dx == 0.0) and y[0] == 0.0 and y[3] == 0.0


def test_slip_ratio_is_reported_in_both_forms():
    """Driving v_r / (omega r), braking (v - omega r) / v = -v_r / v (seed eq. 24 with the
    sign slip corrected), 0 at standstill; never in the equations (mu is unchanged)."""
    k = Kernel()
    assert k(np.zeros(1), 20 / R, 18.0)[1][3] == pytest.approx(0.1, rel=1e-14)
    assert k(np.zeros(1), 18 / R, 20.0)[1][3] == pytest.approx(0.1, rel=1e-14)
    assert k(np.zeros(1), 0.0, 20.0)[1][3] == 1.0  # locked wheel
    assert k(np.zeros(1), -20 / R, -18.0)[1][3] == pytest.approx(0.1, rel=1e-14)
    assert k(np.zeros(1), 0.0, 0.0)[1][3] == 0.0
    assert k(np.zeros(1), 1e-4, 0.0)[1][3] == 0.0  # below omega_eps r


@pytest.mark.parametrize("kw", KINDS)
def test_energy_entries_are_exact(kw):
    """e[1] = (power taken from the bodies) - d(e[0])/dt at constant load, with the power
    taken = -(tau_wheel omega + tau_body v) = F_x v_r + M omega and d(e[0])/dt the
    derivative of the stored energy along the kernel's own dz/dt (central difference)."""
    k = Kernel(f_rr=0.013, **kw)
    rng = np.random.default_rng(7)
    for _ in range(20):
        x = rng.normal(0, 5e-3, k.n)
        w, v = rng.normal(0, 60), rng.normal(0, 18)
        dx, y, tau, e = k(x, w, v)
        taken = -(tau[0] * w + tau[1] * v)
        assert taken == pytest.approx(y[0] * y[2] + y[4] * w, rel=1e-12, abs=1e-9)
        h = 1e-4
        e_plus = k(x + h * dx, w, v)[3][0]
        e_minus = k(x - h * dx, w, v)[3][0]
        dstored = (e_plus - e_minus) / (2 * h)  # exact: the stored energy is quadratic
        assert e[1] == pytest.approx(taken - dstored, rel=1e-8, abs=1e-8)
        assert e[0] >= 0.0 and e[2] == 0.0
        # torque on the wheel is -F_x r - M, force on the body +F_x
        assert tau[1] == y[0] and tau[0] == pytest.approx(-y[0] * R - y[4], rel=1e-14)


def test_bad_parameters_are_reported():
    with pytest.raises(ParamError) as err:
        tire_values(kappa="fast")
    assert err.value.field == "kappa"
    with pytest.raises(ParamError):
        tire_values(kappa="-2 1/m")
    with pytest.raises(ParamError) as err:
        tire_values(load="parabolic")  # lumped has no load distribution
    assert err.value.field == "load"
    assert tire_values(kappa="4.5 1/m")["kappa"] == 4.5
    assert tire_values(kappa="steady_state")["kappa"] == "steady_state"
    with pytest.raises(ModelError) as err:
        one_wheel("lumped", ["tire.kappa=fast"])
    assert "kappa" in str(err.value)


# --- framework runs: a wheel and a body joined by the tyre ------------------------------------
ONE_WHEEL = f"""
rattle: 1
name: one_wheel
parameters: {{J: 1.0e12, m: 1.0e12, T: 0.0, Fn: 3000.0}}
blocks:
  wheel: {{type: inertia, J: $J}}
  body: {{type: mass, m: $m}}
  drive: {{type: torque_source, torque: $T, connect: {{flange: wheel}}}}
  tire:
    type: lugre_tire
    model: MODEL
    N: 20
    r: {R}
    f_rr: 0.0
    connect: {{wheel: wheel, vehicle: body}}
    inputs: {{normal_load: $Fn}}
initial:
  wheel: {{omega: {W!r}}}
  body: {{v: 18.0}}
scenario: {{t_end: 0.05 s, sample_rate: 10 kHz}}
solver: {{rtol: 1e-9}}
"""


def one_wheel(model, overrides=()):
    return run_text(ONE_WHEEL.replace("MODEL", model), list(overrides))


@pytest.mark.parametrize("kappa,mu_end", [("steady_state", 0.34221), (7 / (6 * L), 0.40870)])
def test_lumped_transient_in_a_run(kappa, mu_end):
    """Constant slip s = 0.1 from z = 0: mu(t) follows the exponential closed form with
    tau = 1 / (C0 + kappa |omega r|) (4.2 ms with kappa_ss) and settles at the table value."""
    res = one_wheel("lumped", [f"tire.kappa={kappa}", "scenario.t_end=0.1"])
    vr = 0.1 * WR
    k = kappa
    if kappa == "steady_state":  # kappa_ss at this (constant) slip
        k = kappa_ss_factor(L * S0 * vr / (WR * g_of(vr))) / L
    exact = mu_lumped_transient(res.time, vr, k, 0.5)
    np.testing.assert_allclose(res.signals["tire.mu"], exact, rtol=0, atol=2e-8)
    np.testing.assert_allclose(res.signals["tire.slip_velocity"], vr, rtol=1e-9)
    np.testing.assert_allclose(res.signals["tire.force"], 3000.0 * res.signals["tire.mu"],
                               rtol=1e-14)
    # settled (20 time constants): the table value to its 5 digits
    assert res.signals["tire.mu"][-1] == pytest.approx(mu_end, abs=1e-5)
    assert np.isfinite(res.states["system.work_in"]).all()


def test_distributed_patch_in_a_run():
    """The framework run of the N = 20 patch equals the same semi-discretisation integrated
    here (DOP853, rtol 1e-11) and settles on its discrete steady state, which is 2.9e-4
    below the closed form 0.34221 (the order-2 discretisation error at N = 20)."""
    res = one_wheel("distributed")
    vr = 0.1 * WR
    k = Kernel(model="distributed", N=20)
    ref = k.transient(W, WR - vr, res.time[-1], res.time, 0.5)
    np.testing.assert_allclose(res.signals["tire.mu"], ref, rtol=0, atol=2e-8)
    mu_ss = k.mu_ss(0.1)
    assert res.signals["tire.mu"][-1] == pytest.approx(mu_ss, abs=1e-8)
    assert mu_ss - mu_distributed_ss(vr) == pytest.approx(-2.924e-4, abs=1e-7)


@pytest.mark.parametrize("model", ["lumped", "distributed"])
def test_standstill_runs_and_energy_ledger(model):
    """At rest without torque: nothing moves, no NaN, force 0. At rest with a torque of
    300 N m (realistic inertias, 3 kN load): finite throughout; the pair of tyre forces
    conserves J omega / r + m v = T t / r (f_rr = 0); with rolling resistance the energy
    ledger closes: kinetic + stored + dissipated - work in stays at its start value."""
    real = ["J=1.2", "m=300.0", "initial.wheel.omega=0.0", "initial.body.v=0.0",
            "scenario.t_end=2.0"]
    rest = one_wheel(model, real)
    for name, sig in rest.signals.items():
        assert np.all(np.isfinite(sig)), name
        if name.startswith(("tire.", "wheel.", "body.")):
            assert np.all(sig == 0.0), name
    drive = one_wheel(model, real + ["T=300.0"])
    for name, sig in drive.signals.items():
        assert np.all(np.isfinite(sig)), name
    t = drive.time
    mom = 1.2 * drive.signals["wheel.omega"] / R + 300.0 * drive.signals["body.v"]
    np.testing.assert_allclose(mom, 300.0 * t / R, rtol=1e-9, atol=1e-9)
    assert drive.signals["body.v"][-1] > 1.5  # it drives off
    roll = one_wheel(model, real + ["T=300.0", "tire.f_rr=0.015"])
    sig = roll.signals
    ledger = (sig["system.kinetic_energy"] + sig["system.stored_energy"]
              + sig["system.dissipated"] - sig["system.work_in"])
    assert sig["system.work_in"][-1] > 1e3
    assert np.abs(ledger - ledger[0]).max() < 1e-7 * sig["system.work_in"][-1]
    assert np.all(np.isfinite(sig["tire.rolling_moment"]))
