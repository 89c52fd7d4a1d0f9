"""Oracles of the electric machine (blocks/emachine.py): the torque-speed envelope at
steady speeds below and above the base speed, the first-order step response, the ripple's
frequencies p k omega / 2 pi and amplitudes, the power balance (mechanical in the energy
ledger, electrical through the efficiency) and its linearisation."""
import numpy as np
import pytest

from conftest import model_from, run_text

T_MAX, P_MAX, TAU, P = 300.0, 1.0e5, 5e-3, 4  # base speed 333.3 rad/s

# the rotor braked by a viscous drag to the housing: steady where T(omega) = c omega
MODEL = f"""
rattle: 1
name: emachine
parameters: {{cmd: 400, c: 2, J: 0.05, a6: 0, a12: 0}}
blocks:
  housing: {{type: ground}}
  rotor: {{type: inertia, J: $J}}
  motor: {{type: electric_machine, connect: {{flange: rotor}}, T_max: {T_MAX}, P_max: {P_MAX},
          tau: {TAU}, efficiency: 0.9, pole_pairs: {P}, ripple_orders: [6, 12],
          ripple_amplitudes: [$a6, $a12], inputs: {{torque_command: $cmd}}}}
  brake: {{type: spring_damper, connect: {{a: rotor, b: housing}}, k: 0, c: $c}}
scenario: {{t_end: 1.2, sample_rate: 2000}}
solver: {{rtol: 1e-9, ledger_error: in_norm}}
"""


def test_envelope_below_and_above_base_speed():
    # below: T_max / c = 150 rad/s < omega_b, the torque is T_max
    res = run_text(MODEL)
    s = res.signals
    assert s["rotor.omega"][-1] == pytest.approx(T_MAX / 2.0, rel=1e-9)
    assert s["motor.torque"][-1] == pytest.approx(T_MAX, rel=1e-9)
    assert s["motor.limit"][-1] == T_MAX
    # above: P_max / omega = c omega at omega = sqrt(P_max / c) = 447 rad/s > omega_b
    res = run_text(MODEL, overrides=["c=0.5", "scenario.t_end=2.5"])
    s = res.signals
    w = np.sqrt(P_MAX / 0.5)
    assert s["rotor.omega"][-1] == pytest.approx(w, rel=1e-9)
    assert s["motor.torque"][-1] == pytest.approx(P_MAX / w, rel=1e-9)
    assert s["motor.mechanical_power"][-1] == pytest.approx(P_MAX, rel=1e-9)


def test_first_order_step_response():
    """A 100 N m command from rest, the rotor nearly held (J 1e4): T_air = 100 (1 -
    exp(-t / tau)), 63.2 % at tau."""
    res = run_text(MODEL, overrides=["cmd=100", "J=1e4", "scenario.t_end=0.03",
                                     "scenario.sample_rate=10000"])
    t = res.time
    T_air = res.signals["motor.air_gap_torque"]
    assert np.allclose(T_air, 100.0 * (1.0 - np.exp(-t / TAU)), rtol=1e-7, atol=1e-7)
    i = int(np.argmin(np.abs(t - TAU)))
    assert t[i] == pytest.approx(TAU, abs=1e-12)
    assert T_air[i] / 100.0 == pytest.approx(1.0 - np.exp(-1.0), rel=1e-7)


def test_ripple_orders_in_the_spectrum():
    """At a steady 300 rad/s (J large, the drag balancing 100 N m, the torque state started
    at its steady value: no transient that would shift the speed) the 6th and 12th electrical
    orders of a 4-pole-pair machine lie at p k omega / 2 pi = 1145.9 and 2291.8 Hz with
    amplitudes a_k T (3 % and 1 %)."""
    w0 = 300.0
    res = run_text(MODEL, overrides=["cmd=100", f"c={100.0 / w0}", "J=100", "a6=0.03",
                                     "a12=0.01", "scenario.t_end=0.3",
                                     "scenario.sample_rate=20000",
                                     f"initial.rotor.omega={w0}", "initial.motor.T_air=100"])
    t, T = res.time, res.signals["motor.torque"]
    assert np.allclose(res.signals["rotor.omega"], w0, rtol=1e-7)
    n = len(t)
    spec = np.abs(np.fft.rfft((T - T.mean()) * np.hanning(n)))
    f = np.fft.rfftfreq(n, t[1] - t[0])
    local = np.nonzero((spec[1:-1] > spec[:-2]) & (spec[1:-1] >= spec[2:]))[0] + 1
    peaks = f[local[np.argsort(spec[local])[-2:]]]  # the two highest local maxima
    df = f[1] - f[0]
    f_k = [P * k * w0 / (2 * np.pi) for k in (6, 12)]
    for fk in f_k:
        assert np.min(np.abs(peaks - fk)) <= df  # the spectrum's peaks, to its resolution
    # the amplitudes at the exact frequencies, both fitted at once by least squares
    X = np.column_stack([g(2 * np.pi * fk * t) for fk in f_k for g in (np.cos, np.sin)]
                        + [np.ones(n)])
    coef, *_ = np.linalg.lstsq(X, T, rcond=None)
    for i, a in enumerate((0.03, 0.01)):
        assert np.hypot(coef[2 * i], coef[2 * i + 1]) == pytest.approx(a * 100.0, rel=1e-6)
    assert np.max(np.abs(T - X @ coef)) < 1e-6  # nothing else in the torque


def test_power_balance_motoring_and_generating():
    """The mechanical work is the ledger's work in (closed to 1e-8); the electrical energy
    is that work / eta motoring, eta times it generating (a heavy rotor at 300 rad/s braked
    by a -400 N m command: the machine takes power from it all along)."""
    generating = ["cmd=-400", "J=100", "initial.rotor.omega=300"]
    for over, eta_pow in ((["cmd=400"], -1.0), (generating, 1.0)):
        res = run_text(MODEL, overrides=over + ["a6=0.03", "scenario.t_end=0.4"])
        s = res.signals
        bal = s["system.kinetic_energy"] + s["system.stored_energy"] + s["system.dissipated"] \
            - s["system.work_in"]
        scale = np.max(np.abs(s["system.work_in"]))
        assert np.max(np.abs(bal - bal[0])) < 1e-8 * scale
        t = res.time
        E_mech = np.trapezoid(s["motor.mechanical_power"], t)
        E_el = np.trapezoid(s["motor.electrical_power"], t)
        assert E_mech == pytest.approx(s["system.work_in"][-1], rel=1e-4)  # trapezoid rule
        assert E_el == pytest.approx(E_mech * 0.9 ** eta_pow, rel=1e-12)
        assert np.all(s["motor.loss"] >= 0.0)
        assert np.sign(E_mech) == -eta_pow


def test_modes_ignore_the_ripple_and_see_the_lag():
    """rattle modes: the ripple is switched off for the linearisation (its angle
    derivative would be a spurious stiffness); the torque lag is the real eigenvalue
    -1/tau below the base speed."""
    from rattle.post.modes import analyse

    model = model_from(MODEL, overrides=["a6=0.05", "a12=0.02", "cmd=100",
                                         "initial.rotor.omega=100"])
    res = analyse(model)
    assert np.any(np.isclose(res.real, -1.0 / TAU, rtol=1e-7))
    assert np.any(np.isclose(res.real, -2.0 / 0.05, rtol=1e-7))  # the drag: -c / J
    assert len(res.f_n) == 0


MAP = ("motor.efficiency_map={speed: [0, 150, 400 rad/s], torque: [0, 100 N m, 300], "
       "efficiency: [[0.70, 0.80, 0.85], [0.80, 0.90, 0.95], [0.75, 0.88, 0.92]]}")


def test_efficiency_map():
    """The map's bilinear efficiency: at the steady point (150 rad/s, 300 N m) its grid
    value 0.95; over the run's start (speed and torque rising through the cells) the
    electrical power is P / eta(|omega|, |T_air|) of scipy's independent interpolation."""
    from scipy.interpolate import RegularGridInterpolator

    res = run_text(MODEL, overrides=[MAP])
    s = res.signals
    assert s["rotor.omega"][-1] == pytest.approx(150.0, rel=1e-7)
    P = s["motor.mechanical_power"]
    assert s["motor.electrical_power"][-1] == pytest.approx(P[-1] / 0.95, rel=1e-7)
    grid = RegularGridInterpolator(([0.0, 150.0, 400.0], [0.0, 100.0, 300.0]),
                                   [[0.70, 0.80, 0.85], [0.80, 0.90, 0.95], [0.75, 0.88, 0.92]])
    eta = grid(np.column_stack([np.abs(s["rotor.omega"]), np.abs(s["motor.air_gap_torque"])]))
    moving = P > 0
    assert np.count_nonzero(moving) > 100
    assert np.allclose(s["motor.electrical_power"][moving], P[moving] / eta[moving],
                       rtol=1e-12)
    assert np.min(eta[moving]) < 0.8 < 0.9 < np.max(eta[moving])  # it crossed the cells


def test_efficiency_map_is_checked():
    from rattle.core.errors import ModelError

    bad = MAP.replace("[0.75, 0.88, 0.92]]", "[0.75, 0.88]]")
    with pytest.raises(ModelError, match="efficiency_map.efficiency"):
        model_from(MODEL, overrides=[bad])
    with pytest.raises(ModelError, match=r"\(0, 1\]"):
        model_from(MODEL, overrides=[MAP.replace("0.95", "1.2")])


def test_ripple_as_an_order_excitation_of_rattle_response():
    """The machine's ripple drives ``rattle response`` (Block.excitation_orders): the rotor
    braked by c answers torque U_k = T_air a_k at Omega = p k omega with the angular
    acceleration Omega |U_k| / |Z|, T_air the command held to the envelope (T_max below
    the base speed, P_max / omega above). Z = c + i Omega J - T_lim'(omega) / (1 + i Omega
    tau): above the base speed the saturated command follows the envelope's slope
    -P_max / omega^2 through the machine's lag, a damper of its own."""
    from rattle.post.response import forced_response

    model = model_from(MODEL + "initial: {steady: {body: rotor, omega: 100}}\n",
                       overrides=["a6=0.02", "a12=0.005"])
    omega = np.array([100.0, 200.0, 500.0])
    res = forced_response(model, [24.0, 48.0], omega)
    k = res.bodies.index("rotor")
    T_air = np.minimum(T_MAX, P_MAX / omega)
    slope = np.where(omega * T_MAX > P_MAX, -P_MAX / omega**2, 0.0)
    for i, (order, a) in enumerate(((24.0, 0.02), (48.0, 0.005))):
        big_omega = order * omega
        Z = 2.0 + 1j * big_omega * 0.05 - slope / (1.0 + 1j * big_omega * TAU)
        want = big_omega * T_air * a / np.abs(Z)
        np.testing.assert_allclose(np.abs(res.alpha[i, :, k]), want, rtol=1e-6)
