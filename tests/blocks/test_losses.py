"""Plain losses (docs/physics.md section 12): housing_drag on a spinning-down inertia, the
pure damper (spring_damper with k = 0) between two inertias, road_load on a coasting car.

Closed forms:
- viscous drag: omega = omega0 exp(-c t / J);
- regularised Coulomb drag, J domega/dt = -T_c tanh(omega / omega_s): sinh(omega / omega_s)
  = sinh(omega0 / omega_s) exp(-T_c t / (J omega_s));
- damper between J1 and J2: the relative speed decays as exp(-t / tau),
  tau = 1 / (c (1/J1 + 1/J2)), towards the common speed of the momentum;
- road load: uniform deceleration g (sin(grade) + f_r cos(grade)) while v >> v_s (uphill),
  the tanh law's exact decay on the level, the vehicle block's grade force on a grade.
"""
import math

import numpy as np
import pytest

from conftest import model_from, run_text

J = 0.05

SPIN = """
rattle: 1
name: spin_down
blocks:
  rotor: {{type: inertia, J: {J}}}
  drag: {{type: housing_drag, connect: {{flange: rotor}}, {fields}}}
initial: {{rotor: {{omega: {w0}}}}}
scenario: {{t_end: {t_end}, sample_rate: 1000}}
solver: {{rtol: 1e-10, ledger_error: in_norm}}
record: [rotor.omega, drag.torque, system.kinetic_energy, system.dissipated]
"""


def spin(fields, w0=100.0, t_end=2.0):
    return run_text(SPIN.format(J=J, fields=fields, w0=w0, t_end=t_end))


def test_viscous_drag_exponential_decay():
    """c = 0.02 N m s/rad: omega = omega0 exp(-c t / J) (rel 1e-9), both signs of omega."""
    for w0 in (100.0, -40.0):
        res = spin("c: 0.02", w0=w0)
        np.testing.assert_allclose(res.signals["rotor.omega"],
                                   w0 * np.exp(-0.02 * res.time / J), rtol=1e-9)


def test_coulomb_drag_tanh_closed_form():
    """T_c = 0.3 N m, omega_s = 1 rad/s (default) from 20 rad/s: nearly linear run-down at
    T_c / J, then the tanh tail; omega = omega_s asinh(sinh(omega0/omega_s) exp(-T_c t /
    (J omega_s))) (abs 1e-8 rad/s), dissipation the kinetic energy lost (rel 1e-9)."""
    res = spin("T_c: 0.3 N m", w0=20.0, t_end=5.0)
    t, sig = res.time, res.signals
    expect = np.arcsinh(math.sinh(20.0) * np.exp(-0.3 * t / J))
    np.testing.assert_allclose(sig["rotor.omega"], expect, rtol=0, atol=1e-8)
    # nearly Coulomb: at 1 s the speed is within 1 rad/s of the linear 20 - T_c t / J = 14
    i = np.searchsorted(t, 1.0)
    assert abs(sig["rotor.omega"][i] - 14.0) < 1e-6
    assert sig["rotor.omega"][-1] < 1e-3  # stopped (creeps to zero, never reverses)
    lost = sig["system.kinetic_energy"][0] - sig["system.kinetic_energy"]
    np.testing.assert_allclose(sig["system.dissipated"], lost, rtol=1e-9, atol=1e-12)


def test_viscous_and_coulomb_ledger():
    """Both parts: the torque is -(c omega + T_c tanh(omega / omega_s)) at every sample
    (rel 1e-12); the dissipated energy grows monotonically and equals the kinetic energy
    lost (rel 1e-9)."""
    res = spin("c: 0.01, T_c: 0.2, omega_s: 0.5 rad/s", w0=-60.0)
    sig = res.signals
    w = sig["rotor.omega"]
    np.testing.assert_allclose(sig["drag.torque"], -(0.01 * w + 0.2 * np.tanh(w / 0.5)),
                               rtol=1e-12, atol=1e-15)
    assert np.all(np.diff(sig["system.dissipated"]) >= 0.0)
    lost = sig["system.kinetic_energy"][0] - sig["system.kinetic_energy"]
    np.testing.assert_allclose(sig["system.dissipated"], lost, rtol=1e-9, atol=1e-12)


# --- pure damper -------------------------------------------------------------------------
J1, J2, CD = 0.1, 0.3, 0.5

DAMPER = f"""
rattle: 1
name: pure_damper
blocks:
  one: {{type: inertia, J: {J1}}}
  two: {{type: inertia, J: {J2}}}
  damp: {{type: spring_damper, k: 0, c: {CD}, connect: {{a: one, b: two}}}}
initial: {{one: {{omega: 10.0}}, two: {{omega: 0.0}}}}
scenario: {{t_end: 1.0, sample_rate: 1000}}
solver: {{rtol: 1e-10, ledger_error: in_norm}}
record: [one.omega, two.omega, damp.torque, system.kinetic_energy, system.dissipated,
         system.stored_energy]
"""


def test_pure_damper_reaches_the_common_speed_exponentially():
    """k = 0 is allowed (a damper alone): omega_1 - omega_2 = 10 exp(-t / tau),
    tau = 1 / (c (1/J1 + 1/J2)) = 0.15 s, around the common speed J1 omega_10 / (J1 + J2)
    = 2.5 rad/s (abs 1e-9 rad/s); nothing is stored, the kinetic energy lost is dissipated."""
    res = run_text(DAMPER)
    t, sig = res.time, res.signals
    tau = 1.0 / (CD * (1 / J1 + 1 / J2))
    assert tau == pytest.approx(0.15, rel=1e-14)
    rel = 10.0 * np.exp(-t / tau)
    common = J1 * 10.0 / (J1 + J2)
    np.testing.assert_allclose(sig["one.omega"], common + J2 / (J1 + J2) * rel, rtol=0,
                               atol=1e-9)
    np.testing.assert_allclose(sig["two.omega"], common - J1 / (J1 + J2) * rel, rtol=0,
                               atol=1e-9)
    np.testing.assert_allclose(sig["damp.torque"], CD * rel, rtol=1e-8, atol=1e-12)
    assert np.all(sig["system.stored_energy"] == 0.0)
    lost = sig["system.kinetic_energy"][0] - sig["system.kinetic_energy"]
    np.testing.assert_allclose(sig["system.dissipated"], lost, rtol=1e-9, atol=1e-12)


def test_negative_stiffness_still_rejected():
    with pytest.raises(Exception, match="k"):
        model_from(DAMPER.replace("k: 0,", "k: -1,"))


# --- road load ---------------------------------------------------------------------------
MC, G = 1250.0, 9.81

ROAD = """
rattle: 1
name: road_load
blocks:
  car: {{type: mass, m: {M}}}
  road: {{type: road_load, m: {M}, connect: {{body: car}}, {fields}}}
initial: {{car: {{v: {v0}}}}}
scenario: {{t_end: {t_end}, sample_rate: 100}}
solver: {{rtol: 1e-10, ledger_error: in_norm}}
record: [car.x, car.v, road.force, road.rolling_force, road.grade_force,
         system.kinetic_energy, system.stored_energy, system.dissipated]
"""


def road(fields, v0, t_end):
    return run_text(ROAD.format(M=MC, fields=fields, v0=v0, t_end=t_end))


def test_rolling_resistance_on_the_level_tanh_closed_form():
    """grade 0, f_r = 0.012, v_s = 0.1 m/s from 5 m/s: m dv/dt = -f_r m g tanh(v / v_s), so
    sinh(v / v_s) = sinh(v0 / v_s) exp(-f_r g t / v_s) (abs 1e-8 m/s): the car coasts to
    rest in v0 / (f_r g) = 42.5 s at nearly constant deceleration f_r g."""
    fr, vs, v0 = 0.012, 0.1, 5.0
    res = road(f"f_r: {fr}, v_s: {vs}", v0, 50.0)
    t, v = res.time, res.signals["car.v"]
    log_sinh0 = v0 / vs + math.log1p(-math.exp(-2 * v0 / vs)) - math.log(2.0)
    expect = vs * np.arcsinh(np.exp(log_sinh0 - fr * G * t / vs))
    np.testing.assert_allclose(v, expect, rtol=0, atol=1e-8)
    i = np.searchsorted(t, 20.0)
    assert v[i] == pytest.approx(v0 - fr * G * 20.0, abs=1e-9)
    assert 0.0 <= v[-1] < 1e-3
    np.testing.assert_allclose(res.signals["road.force"],
                               -fr * MC * G * np.tanh(v / vs), rtol=1e-12, atol=1e-12)


def test_uphill_deceleration_roll_back_and_ledger():
    """grade 4 deg uphill, f_r = 0.015 from 10 m/s: a = -g (sin + f_r cos) until the car
    stops (abs 1e-9 m/s up to 0.05 s before), then it rolls back (gravity beats the rolling
    resistance: tan(4 deg) > f_r) at a = -g (sin - f_r cos) (abs 1e-8 once |v| >> v_s). The
    grade force is stored as m g sin(grade) x, the rolling loss is dissipated: the ledger
    closes (rel 1e-9 of the start energy)."""
    gr, fr, v0 = math.radians(4.0), 0.015, 10.0
    res = road(f"f_r: {fr}, grade: 4 deg", v0, 10.0)
    t, sig = res.time, res.signals
    a_up = -G * (math.sin(gr) + fr * math.cos(gr))
    t_stop = -v0 / a_up
    up = t < t_stop - 0.05
    np.testing.assert_allclose(sig["car.v"][up], v0 + a_up * t[up], rtol=0, atol=1e-9)
    a_back = -G * (math.sin(gr) - fr * math.cos(gr))
    back = t > t_stop + 0.2
    assert np.all(sig["car.v"][back] < -0.1)
    np.testing.assert_allclose(np.diff(sig["car.v"][back]) / np.diff(t[back]), a_back,
                               rtol=0, atol=1e-8)
    np.testing.assert_allclose(sig["road.grade_force"], MC * G * math.sin(gr), rtol=1e-15)
    np.testing.assert_allclose(sig["system.stored_energy"],
                               MC * G * math.sin(gr) * sig["car.x"], rtol=1e-13, atol=1e-12)
    total = sig["system.kinetic_energy"] + sig["system.stored_energy"] + sig["system.dissipated"]
    np.testing.assert_allclose(total, total[0], rtol=1e-9)


def test_grade_force_consistent_with_the_vehicle_block():
    """The same car on the same 3 deg grade from 8 m/s, once with road_load (f_r = 0), once
    with the vehicle block (C_D = 0, its own m): the same grade force and the same motion
    (rel 1e-12), since both write -m g sin(grade) with grade > 0 uphill."""
    gr = math.radians(3.0)
    with_road = road("f_r: 0, grade: 3 deg", 8.0, 3.0)
    vehicle = run_text(f"""
    rattle: 1
    name: vehicle_grade
    blocks:
      car: {{type: mass, m: {MC}}}
      veh: {{type: vehicle, C_D: 0, m: {MC}, grade: 3 deg, L_a: 1.05, L_b: 1.55,
            connect: {{body: car}}}}
    initial: {{car: {{v: 8}}, veh: {{v_f: 8}}}}
    scenario: {{t_end: 3.0, sample_rate: 100}}
    solver: {{rtol: 1e-10, ledger_error: in_norm}}
    record: [car.v, veh.acceleration, veh.load_front, veh.load_rear]
    """)
    np.testing.assert_allclose(with_road.signals["car.v"], vehicle.signals["car.v"],
                               rtol=1e-12)
    np.testing.assert_allclose(with_road.signals["car.v"], 8.0 - G * math.sin(gr)
                               * with_road.time, rtol=0, atol=1e-9)
    # coasting up the grade, the deceleration g sin(grade) cancels the load transfer of the
    # along-road gravity: once the pitch lag has settled (30 tau_pitch) the loads are the
    # split of m g cos(grade) by the lever arms (rel 1e-9; a_est to 1e-7, a difference of
    # two speeds over tau_pitch)
    sig = vehicle.signals
    assert sig["veh.acceleration"][-1] == pytest.approx(-G * math.sin(gr), rel=1e-7)
    assert sig["veh.load_front"][-1] == pytest.approx(MC * G * math.cos(gr) * 1.55 / 2.6,
                                                      rel=1e-9)
    np.testing.assert_allclose(sig["veh.load_front"] + sig["veh.load_rear"],
                               MC * G * math.cos(gr), rtol=1e-14)
