"""Engine torque (seed eq. 1-3, docs/physics.md 2) and the prescribed-speed drive, against oracles:
spectral lines at the firing orders, the mean over a revolution, table interpolation, the
seed's time form at constant speed, the closed form of the second-order tracking loop and
the energy ledger."""
import math

import numpy as np
import pytest

from conftest import model_from, run_text
from rattle.blocks.engine import (Engine, SpeedSource, engine_kernel, engine_torque,
                                  reference_speed, speed_source_kernel)
from rattle.core.errors import ModelError

RPM = 2 * math.pi / 60


def engine_p(params):
    """Packed engine parameters from a YAML flow mapping of its parameters."""
    text = f"""
    rattle: 1
    name: engine_params
    blocks:
      fly: {{type: inertia, J: 0.15}}
      eng: {{type: engine, connect: {{flange: fly}}, {params}}}
    """
    return Engine.pack(model_from(text).blocks["eng"].values)


def torque_on_grid(p, theta, omega, t=None, throttle=1.0):
    t = np.zeros_like(theta) if t is None else t
    out = np.empty_like(theta)
    for i in range(theta.size):
        T_m, T_p = engine_torque(t[i], theta[i], omega, throttle, p)
        out[i] = T_m + T_p
    return out


@pytest.mark.parametrize("params, orders, amps, phases, revs", [
    # four-cylinder four-stroke: orders 2, 4, 6 given
    ("torque: 120, orders: [2, 4, 6], amplitudes: [80, 25, 8], phases: [0.3, -1.1, 2.0]",
     [2, 4, 6], [80, 25, 8], [0.3, -1.1, 2.0], 1),
    # three cylinders, orders left to their default n z/2 = 1.5, 3, 4.5 (two revolutions)
    ("torque: 95, cylinders: 3, amplitudes: [60, 14, 5], phases: ['30 deg', 0, -0.5]",
     [1.5, 3.0, 4.5], [60, 14, 5], [math.radians(30), 0.0, -0.5], 2),
])
def test_spectrum_has_lines_only_at_the_orders(params, orders, amps, phases, revs):
    p = engine_p(params)
    n_rev = 256
    N = n_rev * revs
    theta = 2 * np.pi * np.arange(N) / n_rev
    T = torque_on_grid(p, theta, omega=200.0)
    X = np.fft.rfft(T) / N
    lines = [round(o * revs) for o in orders]
    for m, A, phi in zip(lines, amps, phases):
        assert 2 * abs(X[m]) == pytest.approx(A, rel=1e-12)
        assert np.angle(X[m]) == pytest.approx(phi, abs=1e-12)
    other = np.ones(X.size, bool)
    other[[0] + lines] = False
    assert np.sum(np.abs(X[other]) ** 2) < 1e-10 * np.sum(np.abs(X[lines]) ** 2)
    # mean over whole revolutions = T_m
    T_m = float(params.split(",")[0].split(":")[1])
    assert abs(np.mean(T) - T_m) < 1e-9 * T_m


def test_full_load_curve_times_throttle():
    table = [[1000, 90], [2000, 130], [4000, 150], [6000, 120]]  # rpm, N m
    rows = ", ".join(f"['{n} rpm', {T}]" for n, T in table)
    p = engine_p(f"mode: full_load, full_load: [{rows}]")
    xs = np.array([r[0] for r in table]) * RPM
    ys = np.array([r[1] for r in table], float)
    theta, omega = np.zeros(1), np.zeros(1)
    ports = np.zeros(1, np.int64)
    for w in (50.0, 1000 * RPM, 150.0, 333.3, 5999 * RPM, 900.0):
        for throttle in (1.0, 0.37, 0.0):
            omega[0] = w
            tau, y, e = np.zeros(1), np.zeros(3), np.zeros(3)
            engine_kernel(0.0, theta, omega, ports, p, np.zeros(0), np.zeros(0),
                          np.array([throttle]), y, tau, e)
            expect = throttle * np.interp(w, xs, ys)
            assert y[1] == pytest.approx(expect, rel=1e-14, abs=1e-12)
            assert y[0] == y[1] == tau[0]
            assert y[2] == w
            assert e[2] == pytest.approx(expect * w, rel=1e-14, abs=1e-12)
            assert e[0] == 0.0 and e[1] == 0.0


def test_throttle_is_clamped_to_0_1():
    """Below 0 the engine is shut (no pulling mean torque, no inverted load harmonics),
    above 1 it gives full load."""
    p = engine_p("torque: 50, orders: [2, 4], amplitudes: [30, 8], harmonic_load: throttle")
    for theta in (0.0, 0.7, 2.1):
        assert engine_torque(0.0, theta, 200.0, -0.4, p) == engine_torque(0.0, theta, 200.0,
                                                                         0.0, p) == (0.0, 0.0)
        assert engine_torque(0.0, theta, 200.0, 1.3, p) == engine_torque(0.0, theta, 200.0,
                                                                        1.0, p)
    assert engine_torque(0.0, 0.0, 200.0, 1.3, p) == (50.0, 38.0)


def test_amplitude_table_by_speed_scaled_by_throttle():
    tab = [[100, 60, 12], [300, 40, 10], [600, 20, 4]]  # omega rad/s, A_2, A_4 (N m)
    p = engine_p(f"torque: 50, orders: [2, 4], amplitude_table: {tab}, "
                 "harmonic_load: throttle")
    tab = np.array(tab, float)
    for w in (20.0, 100.0, 250.0, 480.0, 800.0):
        for throttle in (1.0, 0.6):
            # theta = 0: every cosine is 1, so T_p = throttle * sum A_k(omega)
            T_m, T_p = engine_torque(0.0, 0.0, w, throttle, p)
            expect = throttle * sum(np.interp(w, tab[:, 0], tab[:, j]) for j in (1, 2))
            assert T_m == pytest.approx(50 * throttle, rel=1e-15)
            assert T_p == pytest.approx(expect, rel=1e-14)


def test_time_phasing_equals_crank_angle_at_constant_speed():
    common = "torque: 80, orders: [2, 4, 6], amplitudes: [70, 20, 6], phases: [0.2, 1.0, -2.5]"
    w = 1800 * RPM
    p_crank = engine_p(common)
    p_time = engine_p(common + f", phasing: time, omega_ref: {w!r}")
    t = np.linspace(0.0, 0.5, 5001)
    T_crank = torque_on_grid(p_crank, w * t, w)
    T_time = torque_on_grid(p_time, w * t, w, t=t)
    assert np.max(np.abs(T_time - T_crank)) < 1e-10 * 70
    # and at another speed the time form is off the crank angle
    T_off = torque_on_grid(p_crank, 1.05 * w * t, w)
    assert np.max(np.abs(T_off - T_crank)) > 70


def test_bad_engine_parameters_are_reported():
    for params, what in [
        ("orders: [2, 4], amplitudes: [1, 2, 3]", "amplitudes"),
        ("orders: [2, 4]", "without amplitudes"),
        ("amplitudes: [1, 2], amplitude_table: [[0, 1, 2], [1, 1, 2]]", "not both"),
        ("orders: [2, 4], amplitude_table: [[0, 1], [1, 1]]", "orders"),
        ("amplitudes: [1, 2], phases: [0]", "phases"),
        ("amplitudes: [1], phasing: time", "omega_ref"),
        ("mode: full_load", "full_load"),
    ]:
        with pytest.raises(ModelError, match=what):
            engine_p(params)


# --- integrated runs: one topology for the engine, one for the speed source -------------
ENGINE_RUN = """
rattle: 1
name: engine_run
blocks:
  fly: {{type: inertia, J: {J}}}
  eng:
    type: engine
    connect: {{flange: fly}}
    torque: {T_m}
    orders: [2, 4, 6]
    amplitudes: [80, 25, 8]
    phases: [0.3, -1.1, 2.0]
    phasing: {phasing}
    omega_ref: {w0}
initial: {{fly: {{omega: {w0}}}}}
scenario: {{t_end: {t_end}, sample_rate: 20000}}
solver: {{rtol: 1e-9}}
"""
AMPS, ORDERS, PHASES = np.array([80, 25, 8.0]), np.array([2, 4, 6.0]), np.array([0.3, -1.1, 2.0])


def pulsation(arg_per_order):
    return sum(A * np.cos(n * arg_per_order + f) for A, n, f in zip(AMPS, ORDERS, PHASES))


def test_engine_run_constant_speed_and_run_up():
    w0 = 200.0
    runs = {}
    for case, J, T_m in (("steady", 1e6, 0.0), ("run_up", 0.15, 150.0)):
        for phasing in ("crank_angle", "time"):
            runs[case, phasing] = run_text(ENGINE_RUN.format(
                J=J, T_m=T_m, phasing=phasing, w0=w0, t_end=0.3))
    # constant speed (J = 1e6): both phasings give the same torque
    a, b = runs["steady", "crank_angle"], runs["steady", "time"]
    assert np.max(np.abs(a.signals["eng.torque"] - b.signals["eng.torque"])) < 1e-6 * 80
    # run-up: the crank-angle form follows theta, the time form follows omega_ref t
    a, b = runs["run_up", "crank_angle"], runs["run_up", "time"]
    theta = a.states["fly.theta"]
    assert np.max(np.abs(a.signals["eng.torque"] - (150.0 + pulsation(theta)))) < 1e-9 * 150
    assert np.max(np.abs(b.signals["eng.torque"] - (150.0 + pulsation(w0 * b.time)))) < 1e-9 * 150
    assert a.signals["eng.speed"][-1] > 2 * w0  # it did accelerate
    assert np.max(np.abs(a.signals["eng.torque"] - b.signals["eng.torque"])) > 80
    # ledger of the run-up: work in = change of kinetic energy (no storage, no losses)
    s = a.signals
    W = s["system.work_in"][-1]
    dKE = s["system.kinetic_energy"][-1] - s["system.kinetic_energy"][0]
    assert abs(W - dKE) < 1e-6 * W
    assert np.all(s["system.dissipated"] == 0.0)


SPEED_RUN = """
rattle: 1
name: speed_run
blocks:
  body: {{type: inertia, J: {J}}}
  drive: {{type: speed_source, connect: {{flange: body}}, {drive}}}
initial: {{body: {{omega: {w_init}}}}}
scenario: {{t_end: {t_end}, sample_rate: 20000}}
solver: {{rtol: 1e-10}}
"""


def gains(J, f_n, zeta):
    wn = 2 * np.pi * f_n
    return J * wn**2, 2 * zeta * J * wn, wn


def test_constant_speed_drive_reaches_omega_ref():
    J, zeta, w_ref = 0.2, 0.3, 150.0
    k, c, wn = gains(J, 50.0, zeta)
    res = run_text(SPEED_RUN.format(J=J, w_init=0.0, t_end=0.5, drive=(
        f"mode: constant, omega: {w_ref}, k: {k!r}, c: {c!r}")))
    t = res.time
    wd = wn * np.sqrt(1 - zeta**2)
    # closed form from rest: omega = w_ref (1 - e^(-zeta wn t) (cos wd t - zeta wn/wd sin wd t))
    lag = w_ref * np.exp(-zeta * wn * t) * (np.cos(wd * t) - zeta * wn / wd * np.sin(wd * t))
    omega = res.signals["body.omega"]
    assert np.max(np.abs(omega - (w_ref - lag))) < 1e-6 * w_ref
    assert abs(omega[-1] - w_ref) < 1e-9 * w_ref


def ramp_text(J, k="null", c="null", zeta=1.0):
    return SPEED_RUN.format(J=J, w_init=100.0, t_end=0.4, drive=(
        f"mode: ramp, omega0: 100, omega1: 400, t0: 0.05, t1: 0.25, k: {k}, c: {c}, "
        f"damping_ratio: {zeta}"))


def test_ramp_follows_with_the_second_order_lag_and_the_ledger_balances():
    J, zeta = 0.2, 0.3
    k, c, wn = gains(J, 50.0, zeta)
    res = run_text(ramp_text(J, repr(k), repr(c)))
    t = res.time
    a = 300.0 / 0.2  # rad/s^2 of omega_ref
    wd = wn * np.sqrt(1 - zeta**2)

    def h(s):  # response of the speed lag e' to a unit step of d(omega_ref)/dt, / (1/wd)
        s = np.clip(s, 0.0, None)
        return np.exp(-zeta * wn * s) * np.sin(wd * s)

    lag = a / wd * (h(t - 0.05) - h(t - 0.25))
    omega = res.signals["body.omega"]
    w_ref = res.signals["drive.omega_ref"]
    assert np.max(np.abs(w_ref - np.interp(t, [0, 0.05, 0.25, 0.4], [100, 100, 400, 400]))) \
        < 1e-12 * 400
    peak = np.max(np.abs(lag))
    assert peak > 1.0  # the lag is visible (a few rad/s)
    assert np.max(np.abs(omega - (w_ref - lag))) < 1e-6 * peak
    # energy ledger: work in - dissipated - (kinetic + stored) change = 0
    s = res.signals
    W = s["system.work_in"]
    E = s["system.kinetic_energy"] + s["system.stored_energy"]
    err = W - s["system.dissipated"] - (E - E[0])
    # dissipated = integral of c lag^2 (closed form, trapezoid over the 20 kHz samples)
    assert s["system.dissipated"][-1] == pytest.approx(c * np.trapezoid(lag**2, t), rel=1e-4)
    assert np.max(np.abs(err)) < 1e-6 * W[-1]


def test_default_gains_from_tracking_frequency():
    J = 0.05
    res = run_text(ramp_text(J))  # k, c from 200 Hz, zeta = 1 and the flange inertia
    wn = 2 * np.pi * 200.0
    a = 300.0 / 0.2
    # late in the ramp the transient has died out (e^(-wn 0.15) ~ 1e-82): twist = a / wn^2
    twist = res.signals["drive.twist"]
    i = np.searchsorted(res.time, 0.2)
    assert twist[i] == pytest.approx(a / wn**2, rel=1e-6)
    # and after the ramp the drive runs at omega1
    assert res.signals["body.omega"][-1] == pytest.approx(400.0, rel=1e-9)


def test_reference_speed_table_and_kernel_energy_entries():
    text = """
    rattle: 1
    name: speed_params
    blocks:
      body: {type: inertia, J: 0.1}
      drive: {type: speed_source, connect: {flange: body}, mode: time_table,
              table: [[0, '600 rpm'], [1, '1200 rpm'], [3, '1200 rpm']], k: 1000, c: 5}
    """
    p = SpeedSource.pack(model_from(text).blocks["drive"].values)
    p = np.append(p, 0.1)  # the layout appends the flange inertia
    for t, expect in ((-1, 600), (0, 600), (0.25, 750), (1, 1200), (2, 1200), (9, 1200)):
        assert reference_speed(t, p) == pytest.approx(expect * RPM, rel=1e-14)
    # the entries balance: supplied - dissipated - d(stored)/dt = power into the body
    theta, omega = np.zeros(1), np.array([70.0])
    x, dx = np.array([2e-3]), np.zeros(1)
    tau, y, e = np.zeros(1), np.zeros(3), np.zeros(3)
    speed_source_kernel(0.25, theta, omega, np.zeros(1, np.int64), p, x, dx, np.zeros(0), y,
                        tau, e)
    w_ref = 750 * RPM
    T = 1000 * 2e-3 + 5 * (w_ref - 70.0)
    assert tau[0] == pytest.approx(T, rel=1e-14) and y[0] == tau[0]
    assert dx[0] == pytest.approx(w_ref - 70.0, rel=1e-14)
    d_stored = 1000 * x[0] * dx[0]
    assert e[2] - e[1] - d_stored == pytest.approx(T * omega[0], rel=1e-13)
    assert e[0] == pytest.approx(0.5 * 1000 * 2e-3**2, rel=1e-14)


def test_bad_speed_source_parameters_are_reported():
    for drive, what in [("mode: ramp, omega1: 10", "t1"),
                        ("mode: ramp, t0: 1, t1: 0.5", "after t0"),
                        ("mode: time_table", "table")]:
        with pytest.raises(ModelError, match=what):
            model_from(SPEED_RUN.format(J=0.1, w_init=0, t_end=1, drive=drive))
