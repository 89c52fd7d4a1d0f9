"""Vehicle block: static axle split, load transfer under acceleration with the pitch lag,
aerodynamic and rolling coast-down (docs/physics.md section 8; docs/sources.md oracle 11).

One model topology: two wheels with LuGre tyres (lumped) on a car body, the vehicle block on
the car wiring the axle loads into the tyres, a torque on the front wheel.
"""
import math

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from conftest import run_text
from rattle.blocks.vehicle import Vehicle, axle_loads, vehicle_kernel
from rattle.core.block import REQUIRED, ParamError

M, G, L_A, L_B, H = 1250.0, 9.81, 1.05, 1.55, 0.55
R, J_WHEEL = 0.3, 0.1
CDA, RHO, F_RR = 0.63, 1.2, 0.011
TAU = 0.1


def vehicle_values(**kw):
    vals = {p.name: p.default for p in Vehicle.params if p.default is not REQUIRED}
    vals.update(C_D=0.3, A=CDA / 0.3, L_a=L_A, L_b=L_B, H=H, g=G, tau_pitch=TAU)
    vals.update(kw)
    return Vehicle.resolve(vals)


def call_kernel(values, x_pos, v, v_f, m=M):
    p = np.concatenate([Vehicle.pack(values), [m]])  # the layout appends the port inertia
    theta, omega = np.array([x_pos]), np.array([v])
    dx, y, tau, e = np.zeros(1), np.zeros(5), np.zeros(1), np.zeros(3)
    vehicle_kernel(0.0, theta, omega, np.zeros(1, np.int64), p, np.array([v_f]), dx,
                   np.zeros(0), y, tau, e)
    return dx, y, tau, e


# --- the kernel --------------------------------------------------------------------------------
def test_axle_loads_static_split_and_transfer():
    """a = 0, level: F_zf = m g L_b / (L_a + L_b); at acceleration a the front loses and the
    rear gains m a H / (L_a + L_b); the sum is m g cos(grade) always; on a grade at rest the
    along-road gravity transfers load like an acceleration g sin(grade)."""
    wb = L_A + L_B
    f, r = axle_loads(M, G, 0.0, 0.0, L_A, L_B, H)
    assert f == pytest.approx(M * G * L_B / wb, rel=1e-15)
    assert r == pytest.approx(M * G * L_A / wb, rel=1e-15)
    for a in (-3.0, 1.5, 4.0):
        fa, ra = axle_loads(M, G, 0.0, a, L_A, L_B, H)
        assert f - fa == pytest.approx(M * a * H / wb, rel=1e-13)
        assert ra - r == pytest.approx(M * a * H / wb, rel=1e-13)
    grade = math.radians(8.0)
    fg, rg = axle_loads(M, G, grade, 0.0, L_A, L_B, H)
    assert fg + rg == pytest.approx(M * G * math.cos(grade), rel=1e-15)
    # moment balance about the rear contact point, by hand: F_zf wb = m g cos L_b - m g sin H
    assert fg * wb == pytest.approx(M * G * (math.cos(grade) * L_B - math.sin(grade) * H),
                                    rel=1e-14)


def test_kernel_forces_outputs_and_energy():
    """Drag -1/2 rho C_D A v|v| and grade force -m g sin(grade) on the body; a_est =
    (v - v_f) / tau; stored energy m g sin(grade) x with d/dt = the grade force's power
    taken; dissipated = drag power taken >= 0; the outputs depend on the states only."""
    grade = math.radians(3.0)
    vals = vehicle_values(grade=grade)
    for v, v_f, x in ((25.0, 24.9, 120.0), (-7.0, -6.0, -3.0), (0.0, 0.0, 0.0)):
        dx, y, tau, e = call_kernel(vals, x, v, v_f)
        F_w = 0.5 * RHO * CDA * v * abs(v)
        F_g = M * G * math.sin(grade)
        assert tau[0] == pytest.approx(-F_w - F_g, rel=1e-14, abs=1e-12)
        a_est = (v - v_f) / TAU
        assert dx[0] == pytest.approx(a_est, rel=1e-13, abs=1e-15)
        assert y[2] == dx[0] and y[3] == pytest.approx(F_w, abs=1e-12) and y[4] == v
        np.testing.assert_allclose(y[:2], axle_loads(M, G, grade, a_est, L_A, L_B, H),
                                   rtol=1e-15)
        taken = -tau[0] * v
        assert e[0] == pytest.approx(F_g * x, rel=1e-15)
        assert e[1] == pytest.approx(taken - F_g * v, rel=1e-12, abs=1e-9)  # d e0/dt = F_g v
        assert e[1] >= 0.0 and e[2] == 0.0
    with pytest.raises(ParamError):
        vehicle_values(L_a=0.0, L_b=0.0)
    # the lag starts relaxed when v_f starts at the body's speed
    v_f0 = Vehicle.initial_states(vals, [0.0], [27.0])[0]
    assert call_kernel(vals, 0.0, 27.0, v_f0)[1][2] == 0.0


# --- framework runs --------------------------------------------------------------------------
CAR = f"""
rattle: 1
name: car
parameters: {{Jw: {J_WHEEL}, T: 0.0}}
blocks:
  front_wheel: {{type: inertia, J: $Jw}}
  rear_wheel: {{type: inertia, J: $Jw}}
  car: {{type: mass, m: {M}}}
  veh:
    type: vehicle
    C_D: 0.3
    A: {CDA / 0.3!r}
    rho_a: {RHO}
    L_a: {L_A}
    L_b: {L_B}
    H: {H}
    g: {G}
    tau_pitch: {TAU}
    connect: {{body: car}}
  tire_f:
    type: lugre_tire
    r: {R}
    f_rr: {F_RR}
    connect: {{wheel: front_wheel, vehicle: car}}
    inputs: {{normal_load: veh.load_front}}
  tire_r:
    type: lugre_tire
    r: {R}
    f_rr: {F_RR}
    connect: {{wheel: rear_wheel, vehicle: car}}
    inputs: {{normal_load: veh.load_rear}}
  drive: {{type: torque_source, torque: $T, connect: {{flange: front_wheel}}}}
initial:
  steady: {{body: front_wheel, omega: 0.0}}
scenario: {{t_end: 2 s, sample_rate: 100 Hz}}
solver: {{rtol: 1e-8}}
"""


def run_car(overrides=()):
    return run_text(CAR, list(overrides))


def ledger_defect(res):
    """kinetic + stored + dissipated - work in, minus its start value (J)."""
    sig = res.signals
    total = (sig["system.kinetic_energy"] + sig["system.stored_energy"]
             + sig["system.dissipated"] - sig["system.work_in"])
    return total - total[0]


def load_work(res, sigma0=40.0):
    """What the changing loads do to the tyres' stored energy F_n sigma0 z^2 / 2 without
    mechanical work: integral of sum over the tyres of dF_n/dt sigma0 z^2 / 2 (the tyres'
    e[1] is exact at constant load only, see the tyre's documentation)."""
    t = res.time
    rate = 0.0
    for tire, load in (("tire_f", "front"), ("tire_r", "rear")):
        dF = np.gradient(res.signals[f"veh.load_{load}"], t, edge_order=2)
        rate = rate + dF * sigma0 * res.states[f"{tire}.z"] ** 2 / 2
    return cumulative_trapezoid(rate, t, initial=0.0)


def assert_ledger_accounts_for_the_load(res, scale):
    defect = ledger_defect(res)
    tol = 1e-3 * np.abs(defect).max() + 1e-11 * scale
    assert np.abs(defect - load_work(res)).max() <= tol


def test_at_rest_static_axle_split():
    """Standing car, no torque: a = 0, the loads are the static split m g L_b / (L_a + L_b)
    and m g L_a / (L_a + L_b), nothing moves and nothing is NaN."""
    res = run_car(["scenario.t_end=60.0"])
    sig = res.signals
    for name, s in sig.items():
        assert np.all(np.isfinite(s)), name
    np.testing.assert_allclose(sig["veh.load_front"], M * G * L_B / (L_A + L_B), rtol=1e-15)
    np.testing.assert_allclose(sig["veh.load_rear"], M * G * L_A / (L_A + L_B), rtol=1e-15)
    for name in ("veh.acceleration", "car.v", "front_wheel.omega", "rear_wheel.omega",
                 "tire_f.force", "tire_r.force", "tire_f.slip_ratio"):
        assert np.all(sig[name] == 0.0), name


def test_load_transfer_under_steady_acceleration():
    """Front-wheel drive, 600 N m from rest. In the quasi-steady phase (t > 1 s) the loads
    follow eq. 27-28 with the measured acceleration a (central differences of the car's
    speed) within the pitch lag: |a - a_est| <= tau max|da/dt| over the last second
    + exp(-1 s / tau) max|a| (the lag is a first-order filter of a, starting from a = 0).
    The loads equal eq. 27-28 with a_est to round-off, the sum stays m g, and the energy
    ledger closes once the work of the changing loads on the tyres' bristles is counted
    (0.30 J of 25.7 kJ here; without it the ledger is open by that much)."""
    res = run_car(["T=600.0", "scenario.t_end=4.0", "scenario.sample_rate=1000.0"])
    sig = res.signals
    t = res.time
    a = np.gradient(sig["car.v"], t, edge_order=2)
    wb = L_A + L_B
    f_est, r_est = axle_loads(M, G, 0.0, sig["veh.acceleration"], L_A, L_B, H)
    np.testing.assert_allclose(sig["veh.load_front"], f_est, rtol=1e-13)
    np.testing.assert_allclose(sig["veh.load_rear"], r_est, rtol=1e-13)
    np.testing.assert_allclose(sig["veh.load_front"] + sig["veh.load_rear"], M * G, rtol=1e-13)
    # Newton: the measured acceleration is the force balance on the car (after the first
    # 0.1 s, where the wheel spins up within a few ms)
    force = sig["tire_f.force"] + sig["tire_r.force"] - sig["veh.aero_force"]
    smooth = (t > 0.1) & (t < t[-1])
    np.testing.assert_allclose(a[smooth], force[smooth] / M, rtol=0, atol=1e-5)
    # a steady launch: ~1.5 m/s^2, the front unloads by m a H / (L_a + L_b) ~ 400 N
    quasi = t > 1.0
    assert 1.0 < a[quasi].min() and a[quasi].max() < 2.0
    static_f = M * G * L_B / wb
    assert np.all(static_f - sig["veh.load_front"][quasi] > 250.0)
    adot = np.abs(np.gradient(a, t))
    window = int(round(1.0 / (t[1] - t[0])))
    for i in np.nonzero(quasi)[0]:
        bound = TAU * adot[i - window:i + 1].max() + math.exp(-1.0 / TAU) * np.abs(a).max()
        lag = abs(sig["veh.acceleration"][i] - a[i])
        assert lag <= bound, (t[i], lag, bound)
        expect_f = (L_B * M * G - M * a[i] * H) / wb
        assert abs(sig["veh.load_front"][i] - expect_f) <= M * H / wb * bound
    assert np.abs(ledger_defect(res)).max() > 0.1  # the load changes: the ledger is open
    assert_ledger_accounts_for_the_load(res, sig["system.work_in"][-1])


def coast_down(t, m_eff, v0=30.0, F_r=F_RR * M * G, k=0.5 * RHO * CDA):
    """docs/sources.md oracle 11: m dv/dt = -F_r - k v^2."""
    return np.sqrt(F_r / k) * np.tan(np.arctan(v0 * np.sqrt(k / F_r))
                                     - np.sqrt(k * F_r) * t / m_eff)


def test_coast_down_on_aero_and_rolling_drag():
    """From 30 m/s without torque the car slows on drag and the tyres' rolling resistance,
    F_r = f (F_zf + F_zr) = f m g. The oracle's mass is m + 2 J / r^2 (the wheels spin down
    with the car). What the oracle leaves out is the tyre slip: v = p / m_eff - delta with
    delta = (J / r^2) sum v_r / m_eff, p the momentum m v + J sum omega / r, so the speed may
    differ from it by |delta| plus the drag that delta changes, integrated. The oracle
    function reproduces the numbers of docs/sources.md (m = 1250 kg) to their 3 decimals."""
    published = {10.0: 26.512, 30.0: 20.968, 60.0: 14.846}
    for tt, v in published.items():
        assert coast_down(tt, M) == pytest.approx(v, abs=5e-4)
    res = run_car(["initial.steady.omega=100.0", "initial.veh.v_f=30.0",
                   "scenario.t_end=60.0", "scenario.sample_rate=10.0"])
    sig = res.signals
    t = res.time
    m_eff = M + 2 * J_WHEEL / R**2
    v_sim = sig["car.v"]
    oracle = coast_down(t, m_eff)
    delta = J_WHEEL / R**2 * (sig["tire_f.slip_velocity"] + sig["tire_r.slip_velocity"]) / m_eff
    drag_of_delta = np.concatenate([[0.0], np.cumsum(
        np.diff(t) * (RHO * CDA * np.abs(v_sim * delta))[1:] / m_eff)])
    bound = np.abs(delta) + drag_of_delta + 1e-6
    assert np.all(np.abs(v_sim - oracle) <= bound)
    for tt in published:
        i = int(np.argmin(np.abs(t - tt)))
        assert abs(v_sim[i] - oracle[i]) < 1.5e-4
    # rolling resistance takes f m g in total: the loads always sum to m g
    np.testing.assert_allclose(sig["veh.load_front"] + sig["veh.load_rear"], M * G, rtol=1e-13)
    np.testing.assert_allclose(sig["tire_f.rolling_moment"] + sig["tire_r.rolling_moment"],
                               F_RR * M * G * R, rtol=1e-13)
    # decelerating: the front gains load, the braking slip is small and negative
    assert np.all(sig["veh.load_front"][1:] > M * G * L_B / (L_A + L_B))
    assert np.all(sig["tire_f.slip_velocity"][1:] < 0.0)
    assert np.all(sig["tire_f.slip_ratio"][1:] < 5e-3)
    assert_ledger_accounts_for_the_load(res, sig["system.kinetic_energy"][0])
