"""Clutch damper (blocks/damper.py): oracles of docs/physics.md section 3 and docs/sources.md 8.14.

- the piecewise-linear spring torque is continuous at every knee and equals the closed form
  inside every stage (asymmetric drive and coast tables, end stop); its energy is the
  integral of the torque;
- a measured loading/unloading pair is reproduced (mean = spring, half difference = T_h);
- the energy dissipated per cycle of phi = phi0 + A sin(w t) within one stage tends to the
  Coulomb value 4 T_h A, for tanh (error (pi^2/24) delta^2, delta = omega_eps/(A w)) and for
  the elastoplastic friction state (error linear in z_max/A, with the first-order
  coefficient from the law in closed form);
- two inertias joined by the damper, driven by a torque table: the energy ledger closes;
- the friction state sticks under a torque below T_h (the body oscillates elastically and
  does not drift), where the tanh law creeps at omega_eps artanh(T/T_h).
Two system topologies (tanh and elastoplastic, which has one more state) are compiled.
"""
import math
import textwrap

import numpy as np
import pytest
from damper_oracles import stage_oracle
from numba import njit
from scipy.integrate import quad

from rattle.blocks.damper import characteristic, clutch_damper_kernel
from rattle.core.errors import ModelError
from rattle.tests.conftest import model_from, run_text

DEG = math.pi / 180.0

# asymmetric stage tables (docs/sources.md section 6: pre-damper, main stage, end stop)
DRIVE = [["3 deg", "0.3 N m/deg", 0.5], ["10 deg", 800, 8.0]]
COAST = [["2 deg", 10, 0.3], ["8 deg", 500, 5.0]]
K_STOP = 2.0e4


def damper(fields):
    """Resolved values and packed parameters of a clutch_damper block given as YAML."""
    text = textwrap.dedent("""\
        rattle: 1
        name: damper_params
        blocks:
          fw: {type: inertia, J: 0.1}
          hub: {type: inertia, J: 0.01}
          d:
            type: clutch_damper
            connect: {a: fw, b: hub}
        """) + textwrap.indent(textwrap.dedent(fields), "    ")
    spec = model_from(text).blocks["d"]
    return spec.values, spec.cls.pack(spec.values)


def test_stage_spring_closed_form_knees_and_energy():
    values, p = damper(f"""\
        drive_stages: {DRIVE}
        coast_stages: {COAST}
        k_stop: {K_STOP}
        """)
    d_ends, d_k, d_h = [3 * DEG, 10 * DEG], [0.3 / DEG, 800.0], [0.5, 8.0]
    c_ends, c_k, c_h = [2 * DEG, 8 * DEG], [10.0, 500.0], [0.3, 5.0]
    # continuity at every knee, the end-stop entries included: left and right limits
    for knee in [-8 * DEG, -2 * DEG, 0.0, 3 * DEG, 10 * DEG]:
        lo = characteristic(np.nextafter(knee, -np.inf), p)
        hi = characteristic(np.nextafter(knee, np.inf), p)
        scale = max(abs(lo[0]), 1e-3)
        assert abs(hi[0] - lo[0]) <= 1e-12 * scale, knee
        assert abs(hi[1] - lo[1]) <= 1e-12 * max(abs(lo[1]), 1e-6), knee
    # closed form inside every stage and on both stops, both sides; T_h and stage index
    rng = np.random.default_rng(1)
    for side, ends, ks, hs in ((1, d_ends, d_k, d_h), (-1, c_ends, c_k, c_h)):
        bounds = [0.0] + ends + [ends[-1] + 5 * DEG]
        for i in range(len(bounds) - 1):
            for r in rng.uniform(bounds[i], bounds[i + 1], 5):
                phi = side * r
                T, V, Th, stage, pen = characteristic(phi, p)
                T_ref, st_ref = stage_oracle(phi, ends, ks, K_STOP)
                assert T == pytest.approx(T_ref, rel=1e-12)
                assert stage == side * st_ref
                assert Th == hs[min(i, len(hs) - 1)]  # the stop keeps the last T_h
                assert pen == pytest.approx(side * max(r - ends[-1], 0.0), abs=1e-15)
                # stored energy: the integral of the spring torque from 0
                V_ref = quad(lambda q: stage_oracle(q, ends, ks, K_STOP)[0], 0.0, phi,
                             points=[side * a for a in ends if a < r], epsabs=0, epsrel=1e-13)
                assert V == pytest.approx(V_ref[0], rel=1e-10)
    # knee values by the closed form: 3 deg drive and 8 deg coast
    assert characteristic(3 * DEG, p)[0] == pytest.approx(0.9, rel=1e-12)
    assert characteristic(-8 * DEG, p)[0] == pytest.approx(-(10 * 2 + 500 * 6) * DEG, rel=1e-12)
    assert characteristic(0.0, p)[3] == 0.0


def test_coast_mirrors_drive_when_not_given():
    _, p = damper(f"drive_stages: {DRIVE}\n")
    for phi in np.linspace(0.1 * DEG, 14 * DEG, 29):
        T, V, Th, st, _ = characteristic(phi, p)
        Tm, Vm, Thm, stm, _ = characteristic(-phi, p)
        assert Tm == pytest.approx(-T, rel=1e-13)
        assert Vm == pytest.approx(V, rel=1e-12)
        assert (Thm, stm) == (Th, -st)
    # without k_stop the last stage's stiffness continues past its end
    T12 = characteristic(12 * DEG, p)[0]
    assert T12 == pytest.approx(0.9 + 800 * 9 * DEG, rel=1e-12)


LOAD = [[-0.15, -100], [-0.08, -30], [-0.03, -2], [0.0, 1.5], [0.05, 6], [0.1, 40], [0.15, 120]]
UNLOAD = [[-0.15, -115], [-0.1, -55], [-0.04, -8], [0.02, -0.5], [0.07, 4], [0.15, 95]]


def test_measured_curves_reproduce_the_tables():
    _, p = damper(f"""\
        loading_curve: {LOAD}
        unloading_curve: {UNLOAD}
        hysteresis: tanh
        omega_eps: 1e-3
        k_stop: 5e3
        """)
    xl, yl = np.array(LOAD, dtype=float).T
    xu, yu = np.array(UNLOAD, dtype=float).T
    pts = np.concatenate([xl, xu, np.linspace(-0.15, 0.15, 61)])
    theta, omega = np.zeros(2), np.zeros(2)
    ports = np.array([0, 1], dtype=np.int64)
    y, e, tau = np.zeros(5), np.zeros(3), np.zeros(2)
    x0 = np.zeros(0)
    for phi in pts:
        Tl, Tu = np.interp(phi, xl, yl), np.interp(phi, xu, yu)
        T, V, Th, stage, pen = characteristic(phi, p)
        assert T == pytest.approx(0.5 * (Tl + Tu), rel=1e-12, abs=1e-12)
        assert Th == pytest.approx(0.5 * (Tl - Tu), rel=1e-12, abs=1e-12)
        # sliding (|phidot| = 1000 omega_eps, tanh = 1): the torque runs along the branches
        for rate, branch in ((1.0, Tl), (-1.0, Tu)):
            theta[0], omega[0] = phi, rate
            clutch_damper_kernel(0.0, theta, omega, ports, p, x0, x0, x0, y, tau, e)
            assert y[0] == pytest.approx(branch, rel=1e-12, abs=1e-12)
    # beyond the measured range: the end stop, T_h held at its end value
    T, _, Th, stage, pen = characteristic(0.17, p)
    assert T == pytest.approx(0.5 * (120 + 95) + 5e3 * 0.02, rel=1e-12)
    assert Th == pytest.approx(12.5) and pen == pytest.approx(0.02)
    # one full sweep dissipates the area between the branches, integral of (T_l - T_u) dphi
    A, w = 0.14, 2 * math.pi * 10.0
    W, D, _, _, e1_min = cycle(p, 0, 0.0, A, w, 40000)
    grid = np.linspace(-A, A, 200001)
    area = np.trapezoid(np.interp(grid, xl, yl) - np.interp(grid, xu, yu), grid)
    assert W == pytest.approx(area, rel=1e-7)  # tanh deficit ~ (pi^2/24) delta^2
    assert D == pytest.approx(W, rel=1e-9) and e1_min >= 0.0


@njit(cache=False, error_model="numpy")
def cycle(p, nx, phi0, A, w, nsteps):
    """Prescribed phi = phi0 + A sin(w t): RK4 on [z, W, D] over two periods with W' = T phidot
    (power taken) and D' = e[1] (dissipated power); returns W and D of the second period,
    the stored energy at its start and end, and the least dissipated power seen."""
    theta = np.zeros(2)
    omega = np.zeros(2)
    ports = np.array([0, 1], dtype=np.int64)
    x = np.zeros(nx)
    dx = np.zeros(nx)
    u = np.zeros(0)
    y = np.zeros(5)
    tau = np.zeros(2)
    e = np.zeros(3)
    n = nx + 2
    s = np.zeros(n)
    ks = np.zeros((4, n))
    period = 2.0 * math.pi / w
    h = period / nsteps
    e1_min = np.inf
    e0_start = 0.0

    def rhs(t, st, out):
        theta[0] = phi0 + A * math.sin(w * t)
        omega[0] = A * w * math.cos(w * t)
        tau[0] = 0.0
        tau[1] = 0.0
        for i in range(nx):
            x[i] = st[i]
        clutch_damper_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e)
        for i in range(nx):
            out[i] = dx[i]
        out[nx] = y[0] * omega[0]
        out[nx + 1] = e[1]
        return e[0], e[1]

    for step in range(2 * nsteps):
        t = step * h
        if step == nsteps:
            e0_start = rhs(t, s, ks[0])[0]
            s[nx] = 0.0
            s[nx + 1] = 0.0
        e1_min = min(e1_min, rhs(t, s, ks[0])[1])
        rhs(t + 0.5 * h, s + 0.5 * h * ks[0], ks[1])
        rhs(t + 0.5 * h, s + 0.5 * h * ks[1], ks[2])
        rhs(t + h, s + h * ks[2], ks[3])
        s = s + h / 6.0 * (ks[0] + 2.0 * ks[1] + 2.0 * ks[2] + ks[3])
    e0_end = rhs(2 * nsteps * h, s, ks[0])[0]
    return s[nx], s[nx + 1], e0_start, e0_end, e1_min


# one-stage cycles in the main drive stage (3-10 deg, T_h = 8 N m, the largest T_h)
PHI0, AMP, W_CYC, T_H = 6.5 * DEG, 3.0 * DEG, 2 * math.pi * 20.0, 8.0


def test_coulomb_limit_tanh():
    """delta = omega_eps / (A w): E/(4 T_h A) = 1 - (pi^2/24) delta^2 + O(delta^4)."""
    errors = []
    for delta in (0.08, 0.04, 0.02, 0.01):
        _, p = damper(f"drive_stages: {DRIVE}\ncoast_stages: {COAST}\nhysteresis: tanh\n"
                      f"omega_eps: {delta * AMP * W_CYC}\n")
        W, D, e0a, e0b, e1_min = cycle(p, 0, PHI0, AMP, W_CYC, 40000)
        err = 1.0 - W / (4 * T_H * AMP)
        errors.append(err)
        # the next term is about 0.37 delta^4 (quadrature of the integral above)
        assert abs(err / delta**2 - math.pi**2 / 24) < 0.5 * delta**2
        assert D == pytest.approx(W - (e0b - e0a), rel=1e-10)  # the kernel's own ledger
        assert e1_min >= 0.0
    assert all(b < a / 3.9 for a, b in zip(errors, errors[1:]))  # second order
    assert errors[-1] < 5e-5


def elastoplastic_coefficient(beta):
    """c with E/(4 T_h A) = 1 - c z_ss/A: the loading branch from z = -z_ss to z_ss lags the
    Coulomb loop by z_ss^2 I, I = integral_-1^1 (1 - w) / g(w) dw, g = dz/dphi in units of
    z_ss: g = 1 below breakaway, 1 - alpha(w) w above it; c = I / 2 (c = 1 for beta -> 1)."""
    def alpha(w):
        return 0.5 * (1 + math.sin(math.pi * (w - 0.5 * (1 + beta)) / (1 - beta)))
    ramp = quad(lambda w: (1 - w) / (1 - alpha(w) * w), beta, 1.0, epsabs=0, epsrel=1e-13)[0]
    return 0.5 * (1.5 + beta - 0.5 * beta**2 + ramp)


@pytest.mark.parametrize("beta", [0.7, 0.3])
def test_coulomb_limit_elastoplastic(beta):
    c = elastoplastic_coefficient(beta)
    errors = []
    for ratio in (0.04, 0.02, 0.01, 0.005):  # z_max / A; z_ss = z_max in the 8 N m stage
        _, p = damper(f"drive_stages: {DRIVE}\ncoast_stages: {COAST}\n"
                      f"z_max: {ratio * AMP}\nbreakaway: {beta}\n")
        W, D, e0a, e0b, e1_min = cycle(p, 1, PHI0, AMP, W_CYC, 50000)
        err = 1.0 - W / (4 * T_H * AMP)
        errors.append(err)
        # no higher-order terms: the turning points are saturated to exp(-A / z_ss)
        assert err == pytest.approx(c * ratio, rel=1e-8)
        assert D == pytest.approx(W - (e0b - e0a), rel=1e-10)
        assert e1_min >= 0.0
    assert all(0.49 < b / a < 0.51 for a, b in zip(errors, errors[1:]))  # first order
    assert errors[-1] < 0.01


def test_elastoplastic_is_elastic_below_breakaway():
    """An oscillation that keeps |z| below breakaway dissipates nothing (a Dahl law would):
    the state follows phi exactly and the cycle's work is zero."""
    beta, z_max = 0.7, 1e-4
    _, p = damper(f"drive_stages: {DRIVE}\ncoast_stages: {COAST}\nz_max: {z_max}\n"
                  f"breakaway: {beta}\n")
    W, D, e0a, e0b, e1_min = cycle(p, 1, PHI0, 0.99 * beta * z_max, W_CYC, 20000)
    assert D == 0.0 and e1_min == 0.0
    assert abs(W) < 1e-12 * T_H * z_max
    assert e0b == pytest.approx(e0a, rel=1e-12)
    # just above breakaway the friction slips and dissipates
    W, D, _, _, _ = cycle(p, 1, PHI0, 1.2 * beta * z_max, W_CYC, 20000)
    assert D > 1e-3 * T_H * z_max


def system_text(hysteresis, table, stages, J_fw, J_hub, extra=""):
    rows = [[float(t), float(T)] for t, T in table]
    return f"""
rattle: 1
name: damper_system
blocks:
  fw: {{type: inertia, J: {J_fw}}}
  hub: {{type: inertia, J: {J_hub}}}
  engine: {{type: torque_source, mode: time_table, connect: {{flange: fw}}, table: {rows}}}
  d:
    type: clutch_damper
    connect: {{a: fw, b: hub}}
    {stages}
    k_stop: {K_STOP}
    c_stop: 5
    hysteresis: {hysteresis}
    omega_eps: 0.01
    z_max: 1.0e-4
{extra}
scenario: {{t_end: 0.2 s, sample_rate: 20 kHz}}
solver: {{method: dopri5, rtol: 1e-9}}
"""


T_GRID = np.linspace(0.0, 0.2, 41)  # the same table length for every run: one topology


@pytest.mark.parametrize("hysteresis", ["tanh", "elastoplastic"])
def test_energy_ledger_closes(hysteresis):
    torque = 110 * np.sin(2 * np.pi * 40 * T_GRID) + 50 * np.sin(2 * np.pi * 15 * T_GRID + 1)
    r = run_text(system_text(hysteresis, zip(T_GRID, torque),
                             f"drive_stages: {DRIVE}\n    coast_stages: {COAST}", 0.02, 0.005))
    s = r.signals
    balance = (s["system.kinetic_energy"] + s["system.stored_energy"] + s["system.dissipated"]
               - s["system.work_in"])
    work = np.abs(s["system.work_in"]).max()
    assert np.abs(balance - balance[0]).max() < 1e-6 * work
    assert np.all(np.diff(s["system.dissipated"]) >= 0.0)
    # the run crossed every knee and reached both end stops
    assert set(np.unique(s["d.stage"])) >= {-3.0, -2.0, -1.0, 1.0, 2.0, 3.0}
    T = s["d.spring_torque"] + s["d.hysteresis_torque"]
    assert np.abs(s["d.torque"] - T).max() > 0  # stop damping acted
    assert np.all(np.abs(s["d.torque"] - T) <= K_STOP * np.maximum(
        np.abs(s["d.angle"]) - np.where(s["d.angle"] > 0, 10 * DEG, 8 * DEG), 0) + 1e-9)


# stick check: all stages T_h = 1 N m, the first drive stage without spring (k = 0)
STICK = 'drive_stages: [["3 deg", 0, 1.0], ["10 deg", 800, 1.0]]\n' \
        '    coast_stages: [["2 deg", 10, 1.0], ["8 deg", 500, 1.0]]'
J_STICK = 0.01
T_SOURCE = 0.6  # N m on the flywheel; the damper passes half of it to the equal hub


def stick_run(hysteresis):
    return run_text(system_text(hysteresis, [(t, T_SOURCE) for t in T_GRID], STICK,
                                J_STICK, J_STICK,
                                "initial:\n  steady: {body: fw, omega: 100 rad/s}"))


def test_friction_state_sticks():
    """Both bodies accelerate together; the damper carries T = T_source/2 < T_h. The bristle
    stays below breakaway, so phi = phi_eq (1 - cos w t) with phi_eq = T / k_h and
    w^2 = k_h (1/J_fw + 1/J_hub): bounded, no drift."""
    r = stick_run("elastoplastic")
    phi = r.signals["d.angle"]
    assert r.signals["hub.omega"][0] == pytest.approx(100.0)  # speed_ratio 1
    k_h = 1.0 / 1.0e-4
    phi_eq = 0.5 * T_SOURCE / k_h
    w = math.sqrt(k_h * 2 / J_STICK)
    assert np.abs(phi - phi_eq * (1 - np.cos(w * r.time))).max() < 1e-4 * phi_eq
    assert np.abs(phi).max() < 1e-4  # within z_max
    assert np.abs(r.states["d.z"] - phi).max() < 1e-12  # all of phi is bristle deflection
    # no drift: over the last whole periods the mean angle is phi_eq
    period = 2 * math.pi / w
    late = r.time >= r.time[-1] - math.floor(0.1 / period) * period
    assert np.trapezoid(phi[late], r.time[late]) / np.ptp(r.time[late]) == pytest.approx(
        phi_eq, rel=1e-3)


def test_tanh_creeps_under_the_same_torque():
    """The regularised law cannot stick: phidot -> omega_eps artanh(T / T_h)."""
    r = stick_run("tanh")
    t, phi = r.time, r.signals["d.angle"]
    late = t > 0.1
    rate = np.polyfit(t[late], phi[late], 1)[0]
    assert rate == pytest.approx(0.01 * math.atanh(0.5 * T_SOURCE / 1.0), rel=1e-6)


@pytest.mark.parametrize("fields, word", [
    ("hysteresis: tanh\n", "either drive_stages"),
    (f"drive_stages: {DRIVE}\nloading_curve: {LOAD}\nunloading_curve: {UNLOAD}\n",
     "either drive_stages"),
    ('drive_stages: [["5 deg", 100, 1], ["4 deg", 100, 1]]\n', "increase"),
    ('drive_stages: [["5 deg", 100, 0]]\n', "hysteresis torque > 0"),
    ('drive_stages: [["5 deg", 100, 1]]\nc_stop: 3\n', "needs an end stop"),
    (f"loading_curve: {UNLOAD}\nunloading_curve: {LOAD}\nhysteresis: tanh\n", "below"),
    (f"loading_curve: {LOAD}\nhysteresis: tanh\n", "give both"),
])
def test_bad_parameters_are_reported(fields, word):
    with pytest.raises(ModelError, match=word):
        damper(fields)
