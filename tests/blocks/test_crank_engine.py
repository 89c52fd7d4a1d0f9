"""crank_engine (docs/physics.md section 13) against oracles: the slider-crank derivatives by
finite differences, the in-line four's inertia torque against the closed-form lambda series
(2nd order to the series' truncation error, odd orders zero), the cycle-mean torque against
the indicated work / (4 pi) minus friction, every order of the combined torque against the
per-order closed forms, the full-load scaling, and the energy ledger of a run."""
import math

import numpy as np
import pytest

from conftest import model_from, run_text
from rattle.blocks.crank_engine import CrankEngine, crank_torque
from rattle.blocks.crank_kinematics import (cylinder_volume, indicated_work,
                                            piston_acceleration_ratio, piston_position,
                                            piston_velocity_ratio)
from rattle.core.errors import ModelError

RPM = 2 * math.pi / 60
BORE, STROKE, ROD, M_REC = 0.079, 0.0814, 0.133, 0.5
R = STROKE / 2
AREA = math.pi * BORE**2 / 4
FLAT = "pressure_table: [[0, 101325], ['720 deg', 101325]], fmep_0: 0, fmep_speed: 0, " \
       "fmep_speed2: 0"


def engine_values(params="", con_rod=ROD):
    text = f"""
    rattle: 1
    name: crank_params
    blocks:
      fly: {{type: inertia, J: 0.15}}
      eng: {{type: crank_engine, connect: {{flange: fly}}, bore: {BORE}, stroke: {STROKE},
             con_rod: {con_rod}, m_rec: {M_REC}, {params}}}
    """
    return model_from(text).blocks["eng"].values


def torque_on_grid(p, theta, omega, throttle=1.0):
    """The kernel's torque parts, one call per angle: (T_gas, T_inertia, T_friction)."""
    out = np.array([crank_torque(t, omega, throttle, p)[:3] for t in theta])
    return out[:, 0], out[:, 1], out[:, 2]


def inline4_inertia_series(lam, n_terms, order):
    """Closed form of the in-line four's inertia torque coefficient of sin(order x), per
    m_rec r^2 omega^2, as the lambda series summed to lambda^(2 n_terms).

    Firing at 0, 180, 360, 540 deg puts the throws at 0, 180, 180, 0 deg: the odd part of
    s'^2 cancels and T = -2 m r^2 omega^2 dE/dx with
    E = sin^2 x + lambda^2 sum_k lambda^2k (sin^(2k+2) x - sin^(2k+4) x)
    (s'^2 / r^2 = sin^2 x [1 + lambda cos x / D]^2, expanded in 1/D^2 = sum (lambda sin x)^2k).
    sin^2n x has the cos(2 j x) coefficient 2 (-1)^j C(2n, n-j) / 4^n."""
    j = order // 2

    def a(n):
        return 0.0 if n < j else 2.0 * (-1) ** j * math.comb(2 * n, n - j) / 4.0**n

    e_j = a(1) + sum(lam ** (2 * k + 2) * (a(k + 1) - a(k + 2)) for k in range(n_terms))
    return 4.0 * j * e_j  # T = 4 m r^2 omega^2 sum_j j e_j sin(2 j x)


def test_slider_crank_derivatives_match_finite_differences():
    x = np.linspace(-7.0, 7.0, 101)
    h = 1e-4
    s = lambda y: piston_position(y, R, ROD)  # noqa: E731
    fd1 = (s(x + h) - s(x - h)) / (2 * h)
    fd2 = (s(x + h) - 2 * s(x) + s(x - h)) / h**2
    # central differences: truncation h^2 |s'''| / 6 with |s'''| < 4 r for lambda 0.31
    assert np.max(np.abs(piston_velocity_ratio(x, R, ROD) - fd1)) < h**2 * R
    assert np.max(np.abs(piston_acceleration_ratio(x, R, ROD) - fd2)) < 1e-6 * R
    assert piston_position(np.pi, R, ROD) == pytest.approx(STROKE, rel=1e-15)
    # the kernel's inertia torque is -m_rec s' s'' omega^2 of these s', s'' (one
    # slider_crank function serves both)
    p = CrankEngine.pack(engine_values(FLAT + ", cylinders: 1"))
    for xi in (0.1, 1.3, 2.9, 4.4):
        T_in = crank_torque(xi, 100.0, 1.0, p)[1]
        expect = -M_REC * piston_velocity_ratio(xi, R, ROD) * \
            piston_acceleration_ratio(xi, R, ROD) * 100.0**2
        assert T_in == pytest.approx(expect, rel=1e-13)


@pytest.mark.parametrize("con_rod", [0.163, 0.133, 0.116])  # lambda 0.25, 0.31, 0.35
def test_inline_four_inertia_torque_second_order_and_no_odd_orders(con_rod):
    lam = R / con_rod
    p = CrankEngine.pack(engine_values(FLAT, con_rod))
    omega = 3000 * RPM
    N = 1024  # one revolution
    theta = 2 * np.pi * np.arange(N) / N
    T_gas, T_in, T_f = torque_on_grid(p, theta, omega)
    assert np.all(T_gas == 0.0) and np.all(T_f == 0.0)
    X = np.fft.rfft(T_in) / N
    unit = M_REC * R**2 * omega**2
    # sin(2x) coefficient b_2 = -2 Im X[2]
    b2 = -2 * X[2].imag
    assert abs(X[2].real) < 1e-12 * abs(b2)  # a pure sine: the torque is odd in x
    assert -b2 / unit == pytest.approx(2.0, rel=lam**4)  # the textbook 2 m r^2 omega^2
    for K in (1, 2, 3):  # series through lambda^2K: the error is the next term
        err = b2 / unit - inline4_inertia_series(lam, K, 2)
        nxt = inline4_inertia_series(lam, K + 1, 2) - inline4_inertia_series(lam, K, 2)
        assert 0.7 * abs(nxt) < abs(err) < 1.6 * abs(nxt), K
    assert b2 / unit == pytest.approx(inline4_inertia_series(lam, 40, 2), rel=1e-13)
    # odd orders (and the mean) vanish to rounding
    scale = abs(b2)
    assert np.max(np.abs(X[1::2])) < 1e-13 * scale
    assert abs(X[0]) < 1e-13 * scale


def simpson_mean(f):
    """Mean of periodic samples on a uniform grid whose table nodes fall on even points."""
    w = np.tile([2.0, 4.0], f.size // 2)
    return float(np.sum(w * f) / (3.0 * f.size))


def test_cycle_mean_is_indicated_work_over_4pi_minus_friction():
    v = engine_values("fmep_0: 0.7 bar, fmep_peak: 0.004, fmep_speed: 0.06 bar s/m, "
                      "fmep_speed2: 0.001 bar s^2/m^2, imep: 11 bar")
    p = CrankEngine.pack(v)
    W = indicated_work(v["_phi"], v["_p"], BORE, R, ROD)
    assert W == pytest.approx(11e5 * AREA * STROKE, rel=1e-12)  # the default curve's imep
    n_nodes = v["_phi"].size - 1
    theta = 4 * np.pi * np.arange(n_nodes * 8) / (n_nodes * 8)
    for omega, throttle in ((1500 * RPM, 1.0), (4200 * RPM, 0.55)):
        T_gas, T_in, T_f = torque_on_grid(p, theta, omega, throttle)
        v_p = STROKE * omega / math.pi
        fmep = 0.7e5 + 0.004 * throttle * np.max(v["_p"]) + 0.06e5 * v_p + 0.001e5 * v_p**2
        T_fric = 4 * AREA * STROKE * fmep / (4 * math.pi)
        expect = throttle * 4 * W / (4 * math.pi) - T_fric
        mean = simpson_mean(T_gas + T_in - T_f)
        assert mean == pytest.approx(expect, rel=1e-12)  # achieved 8e-14
        assert abs(simpson_mean(T_in)) < 1e-15 * abs(expect)  # achieved 6e-17
        assert np.all(T_f == pytest.approx(T_fric, rel=1e-14))


def gas_order_single_cylinder(phi, p, q, p_cc):
    """Complex coefficient c_q = (1/4 pi) int (p - p_cc) A s' e^(-i q phi) dphi of one
    cylinder's gas torque, by parts with V (not s'): -(1/4 pi) int V [p' - i q (p - p_cc)]
    e^(-i q phi) dphi, 8-point Gauss-Legendre on each table segment (p linear there)."""
    gx, gw = np.polynomial.legendre.leggauss(8)
    a, b = phi[:-1, None], phi[1:, None]
    h = b - a
    xs = 0.5 * (a + b) + 0.5 * h * gx[None, :]
    slope = (np.diff(p) / h[:, 0])[:, None]
    pp = p[:-1, None] + slope * (xs - a) - p_cc
    V = AREA * piston_position(xs, R, ROD)
    f = -V * (slope - 1j * q * pp) * np.exp(-1j * q * xs)
    return np.sum(0.5 * h[:, 0] * (f @ gw)) / (4 * np.pi)


def test_orders_of_the_combined_torque_match_the_per_order_closed_forms():
    v = engine_values("fmep_0: 0.7 bar")
    p = CrankEngine.pack(v)
    phi, pr = v["_phi"], v["_p"]
    omega = 2500 * RPM
    N = (phi.size - 1) * 8  # over one cycle: FFT line k is order k / 2
    theta = 4 * np.pi * np.arange(N) / N
    T_gas, T_in, T_f = torque_on_grid(p, theta, omega)
    X = np.fft.fft(T_gas + T_in - T_f) / N
    lam = R / ROD
    firing = np.array(v["_firing"])
    peak = np.max(np.abs(X[1:]))
    for k in range(1, 25):  # orders 0.5 .. 12
        q = k / 2
        phasor = np.sum(np.exp(-1j * q * firing))  # 4 at orders 2, 4, 6, ..., else 0
        gas = phasor * gas_order_single_cylinder(phi, pr, q, 101325.0)
        inertia = 0.0
        if k % 4 == 0:  # in-line four: orders 2, 4, 6 ...; b sin(q x) = (b / 2i) e^(iqx)
            inertia = M_REC * R**2 * omega**2 * inline4_inertia_series(lam, 40, int(q)) / 2j
        expect = gas + inertia
        if k % 4 == 0:
            assert abs(X[k] - expect) < 1e-5 * abs(expect), q
        else:
            assert abs(X[k]) < 1e-12 * peak, q  # half and odd orders cancel
    assert 2 * abs(X[4]) > 100  # the 2nd-order amplitude is large (N m)


def test_full_load_curve_sets_the_cycle_mean():
    rows = [[1000, 110], [3000, 150], [6000, 120]]  # rpm, N m
    tab = ", ".join(f"['{n} rpm', {T}]" for n, T in rows)
    v = engine_values(f"full_load: [{tab}], fmep_peak: 0.003")
    p = CrankEngine.pack(v)
    n_nodes = v["_phi"].size - 1
    theta = 4 * np.pi * np.arange(n_nodes * 4) / (n_nodes * 4)
    for rpm in (1000, 2200, 5000):
        omega = rpm * RPM
        T_gas, T_in, T_f = torque_on_grid(p, theta, omega, 1.0)
        expect = np.interp(rpm, [r[0] for r in rows], [r[1] for r in rows])
        # achieved 1.1e-12
        assert simpson_mean(T_gas + T_in - T_f) == pytest.approx(expect, rel=1e-11)
        # the kernel's mean_torque output says the same
        y = np.zeros(6)
        from rattle.blocks.crank_engine import crank_engine_kernel
        crank_engine_kernel(0.0, np.zeros(1), np.array([omega]), np.zeros(1, np.int64), p,
                            np.zeros(0), np.zeros(0), np.array([1.0]), y, np.zeros(1),
                            np.zeros(3))
        assert y[4] == pytest.approx(expect, rel=1e-12)


def test_throttle_is_clamped_to_0_1():
    """A throttle below 0 is shut (no negative absolute cylinder pressure: the gas torque is
    the crankcase pressure's alone), one above 1 is full load; with and without full_load."""
    theta = np.linspace(0.0, 4 * np.pi, 37)
    for params in ("", "full_load: [['1000 rpm', 110], ['6000 rpm', 120]]"):
        v = engine_values(params)
        p = CrankEngine.pack(v)
        omega = 2000 * RPM
        shut = torque_on_grid(p, theta, omega, 0.0)
        full = torque_on_grid(p, theta, omega, 1.0)
        for throttle, same in ((-0.5, shut), (1.7, full)):
            got = torque_on_grid(p, theta, omega, throttle)
            for a, b in zip(got, same):
                assert np.array_equal(a, b), (params, throttle)
        assert crank_torque(0.3, omega, -0.5, p)[3] == 0.0  # load
        # shut: only the crankcase pressure under the piston, -p_cc A sum_i s'(x_i)
        fire = 4 * np.pi * np.arange(4) / 4
        s1 = sum(piston_velocity_ratio(theta - f, R, ROD) for f in fire)
        np.testing.assert_allclose(shut[0], -101325.0 * AREA * s1, rtol=0,
                                   atol=1e-12 * 101325.0 * AREA * R)


def test_default_curve_tends_to_the_otto_cycle():
    """As the burn gets short and centred on TDC, the closed-cycle work tends to
    Q (1 - eps^(1 - n)) plus the pumping loop (p_intake - p_exhaust) V_d."""
    eps, n = 10.0, 1.3
    errs = []
    for deg in (16, 8, 4):
        v = engine_values(f"compression_ratio: {eps}, n_poly: {n}, burn_start: '{-deg / 2} deg',"
                          f" burn_duration: '{deg} deg', wiebe_a: 20")
        W_otto = v["_heat_release"] * (1 - eps ** (1 - n)) + (1.0e5 - 1.05e5) * AREA * STROKE
        errs.append(abs(v["_work"] - W_otto) / v["_work"])
    assert errs[0] < 0.02
    assert errs[2] < errs[1] < errs[0]  # converges as the burn shortens
    assert cylinder_volume(0.0, BORE, R, ROD, eps) == pytest.approx(
        AREA * STROKE / (eps - 1), rel=1e-15)


def test_bad_crank_engine_parameters_are_reported():
    for params, con_rod, what in [
        ("", 0.03, "con_rod"),
        ("firing_angles: [0, 1]", ROD, "firing_angles"),
        ("pressure_table: [[0, 1 bar], ['700 deg', 1 bar]]", ROD, "span exactly 720"),
        ("pressure_table: [[0, 1 bar], ['720 deg', 2 bar]]", ROD, "repeat the first"),
    ]:
        with pytest.raises(ModelError, match=what) as info:
            engine_values(params, con_rod)
        assert "test.yaml:" in str(info.value) and "eng" in str(info.value)


RUN = """
rattle: 1
name: crank_run
blocks:
  fly: {type: inertia, J: 0.13}
  eng: {type: crank_engine, connect: {flange: fly}, bore: 79 mm, stroke: 81.4 mm,
        con_rod: 133 mm, m_rec: 0.5, inputs: {throttle: 0.8}}
  load: {type: torque_source, connect: {flange: fly}, torque: -60}
initial: {fly: {omega: 1500 rpm}}
scenario: {t_end: 0.08, sample_rate: 20000}
solver: {rtol: 1e-9}
"""


def test_run_follows_the_kernel_and_the_ledger_balances():
    res = run_text(RUN)
    s = res.signals
    theta, omega = res.states["fly.theta"], s["fly.omega"]
    p = CrankEngine.pack(model_from(RUN).blocks["eng"].values)
    idx = np.arange(0, theta.size, 97)
    T = np.array([sum(np.array(crank_torque(theta[i], omega[i], 0.8, p)[:3]) * [1, 1, -1])
                  for i in idx])
    # achieved 0 (the same kernel at the same state); a margin for rounding
    assert np.max(np.abs(s["eng.torque"][idx] - T)) < 1e-13 * np.max(np.abs(T))
    assert np.ptp(omega) > 5.0  # the firing pulses are visible in the speed
    # ledger: work in - dissipated = change of kinetic energy
    W = s["system.work_in"]
    D = s["system.dissipated"]
    dKE = s["system.kinetic_energy"] - s["system.kinetic_energy"][0]
    scale = np.max(np.abs(W))
    assert np.max(np.abs(W - D - dKE)) < 1e-10 * scale  # achieved 1.2e-11
    # dissipated = integral of the friction power T_f omega (trapezoid over the samples)
    expect = np.trapezoid(s["eng.friction_torque"] * omega, res.time)
    assert D[-1] == pytest.approx(expect, rel=2e-7)  # achieved 1.4e-8 (20 kHz samples)


def test_reference_crank_model_keeps_the_reference_mean_torque():
    """models/reference_crank.yaml: the crank engine's cycle mean at wide-open throttle is
    the reference model's full-load curve, so only the harmonics differ."""
    from rattle.core.model import load_model
    from rattle.models import builtin

    ref = load_model(builtin("reference")).blocks["engine"].values
    v = load_model(builtin("reference_crank")).blocks["engine"].values
    p = CrankEngine.pack(v)
    n_nodes = v["_phi"].size - 1
    theta = 4 * np.pi * np.arange(n_nodes * 2) / (n_nodes * 2)
    for rpm in (1200, 3000):
        T_gas, T_in, T_f = torque_on_grid(p, theta, rpm * RPM)
        expect = np.interp(rpm * RPM, ref["_full_x"], ref["_full_y"])
        # achieved 1.7e-11
        assert simpson_mean(T_gas + T_in - T_f) == pytest.approx(expect, rel=2e-10)
