"""Backlash pairs: free flight between the flanks and the restitution of each contact law."""
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from conftest import run_text
from rattle.core.impacts import entries

# An idle gear (J, R_g) meshes with a driver that turns at constant speed (huge inertia).
FLIGHT = """
rattle: 1
name: flight
blocks:
  driver: {type: inertia, J: 1.0e6}
  idler: {type: inertia, J: 6.5e-4}
  mesh:
    type: gear_mesh
    connect: {a: driver, b: idler}
    base_radius_a: 0.03
    base_radius_b: 0.04
    k: 2.0e8
    c: 500
    backlash: 1.0e-4
  drag: {type: torque_source, torque: -0.08, connect: {flange: idler}}
scenario: {t_end: 0.01, sample_rate: 10000}
solver: {rtol: 1e-9, speed_error: absolute, max_step_fraction: 0.2}
"""
# The precise settings (README, Numerics): these tests check single impacts against the
# closed form to 1e-7 of the impact velocity Xdot = R_a omega_a - R_b omega_b, a difference
# of pitch-line speeds ~75x larger. The defaults aim at impact statistics: relative speed
# control leaves an Xdot error of about rtol R |omega| (3e-9 m/s here, 8e-8 of Xdot), and
# without a step cap the flight is one long step whose dense output is read at the impact
# (2.6e-7 of Xdot). speed_error absolute (1 rad/s) and a cap of 0.2 contact durations
# resolve Xdot itself.


def flight_initial(V0, X0, omega_p=100.0, Rp=0.03, Rg=0.04):
    theta_g = -X0 / Rg  # X = Rp theta_p - Rg theta_g with theta_p = 0
    omega_g = (Rp * omega_p - V0) / Rg
    return (f"initial:\n  driver: {{omega: {omega_p!r}}}\n"
            f"  idler: {{theta: {theta_g!r}, omega: {omega_g!r}}}\n")


def test_free_flight_hits_the_other_flank_at_the_closed_form():
    b, J, Rg, TD = 1.0e-4, 6.5e-4, 0.04, 0.08
    a = Rg * TD / J  # Xddot under drag alone, m/s^2
    V0 = -0.05  # leaving the drive flank towards the coast flank
    res = run_text(FLIGHT + flight_initial(V0, b / 2))
    ev = entries(res.events["mesh"])
    # flight from X = +b/2 to X = -b/2: 1/2 a t^2 + V0 t + b = 0
    t_hit = (-V0 - math.sqrt(V0 ** 2 - 2 * a * b)) / a
    v_hit = -math.sqrt(V0 ** 2 - 2 * a * b)
    assert ev["flank"][0] == -1
    assert ev["time"][0] == pytest.approx(t_hit, rel=1e-8)
    assert ev["velocity"][0] == pytest.approx(v_hit, rel=1e-7)
    # leaving the drive flank at t = 0 is no impact
    assert ev["impacts_drive"] + ev["impacts_coast"] == len(ev["time"])


def test_flight_back_to_the_same_flank():
    b, J, Rg, TD = 1.0e-4, 6.5e-4, 0.04, 0.08
    a = Rg * TD / J
    V0 = -0.01  # too slow to cross the gap: drag brings it back to the drive flank
    assert V0 ** 2 < a * b
    res = run_text(FLIGHT + flight_initial(V0, 0.0))
    ev = entries(res.events["mesh"])
    t_hit = (-V0 + math.sqrt(V0 ** 2 + a * b)) / a
    assert ev["flank"][0] == 1
    assert ev["time"][0] == pytest.approx(t_hit, rel=1e-8)
    assert ev["velocity"][0] == pytest.approx(math.sqrt(V0 ** 2 + a * b), rel=1e-7)


def test_impact_velocity_at_the_default_settings():
    """With the defaults (rtol 1e-7, relative speeds, no cap) a free flight is a few long
    steps; the impact velocity comes from a step of the method to the located impact, not
    from the dense output (which alone was 8e-4 off here)."""
    b, J, Rg, TD = 1.0e-4, 6.5e-4, 0.04, 0.08
    a = Rg * TD / J  # Xddot under drag alone
    V0 = -0.01
    text = FLIGHT.replace("solver: {rtol: 1e-9, speed_error: absolute, max_step_fraction: 0.2}",
                          "solver: {}")
    res = run_text(text + flight_initial(V0, 0.0))
    ev = entries(res.events["mesh"])
    t_hit = (-V0 + math.sqrt(V0 ** 2 + a * b)) / a
    assert res.stats["steps"] < 100  # long steps: the case the refinement is for
    assert ev["time"][0] == pytest.approx(t_hit, rel=1e-6)
    assert ev["velocity"][0] == pytest.approx(math.sqrt(V0 ** 2 + a * b), rel=1e-6)


def test_resting_gear_produces_no_event_storm():
    """Under drag the gear bounces on the drive flank, then rests: the count stops growing.

    With c = 5000 N s/m the restitution is about 0.4: the bounces shrink geometrically until
    the contact's oscillation no longer overcomes the drag's preload of the flank
    (amplitude v / omega_c below F_drag / k), after a few entries within about 20 ms. Every
    entry is recorded; none is invented by numerical noise once the gear rests.
    """
    model = FLIGHT.replace("c: 500", "c: 5000")
    short = run_text(model.replace("t_end: 0.01", "t_end: 0.05") + flight_initial(-0.01, 0.0))
    long = run_text(model.replace("t_end: 0.01", "t_end: 0.2") + flight_initial(-0.01, 0.0))
    n_short = len(entries(short.events["mesh"])["time"])
    n_long = len(entries(long.events["mesh"])["time"])
    assert 1 <= n_short < 40
    assert n_long == n_short
    # it rests on the drive flank with the drag torque as the mesh load
    assert long.signals["mesh.contact"][-1] == 1
    assert long.signals["mesh.force"][-1] == pytest.approx(0.08 / 0.04, rel=1e-4)


# A gear between two fixed flanks (driver = ground), no drag: it bounces back and forth, and
# the ratio of successive impact speeds is the coefficient of restitution.
BOUNCE = """
rattle: 1
name: bounce
blocks:
  housing: {type: ground}
  gear: {type: inertia, J: 7.0e-4}
  mesh:
    type: gear_mesh
    connect: {a: housing, b: gear}
    base_radius_a: 0.03
    base_radius_b: 0.045
    k: 1.5e8
    c: @c@
    backlash: 1.0e-4
    law: @law@
initial: {gear: {omega: @omega@}}
scenario: {t_end: 0.012, sample_rate: 1000}
solver: {rtol: 1e-10, max_step_fraction: 0.02}
"""


def bounce_model(law, c, omega):
    return BOUNCE.replace("@c@", repr(c)).replace("@law@", law).replace("@omega@", repr(omega))


def restitution(law, c, v0=0.05):
    J, R = 7.0e-4, 0.045
    res = run_text(bounce_model(law, c, v0 / R))
    v = entries(res.events["mesh"])["velocity"]
    assert len(v) >= 2
    return abs(v[1] / v[0]), res


def zeta_of(c, J=7.0e-4, R=0.045, k=1.5e8):
    m = J / R ** 2
    return c / (2 * math.sqrt(k * m))


@pytest.mark.parametrize("c", [200.0, 1200.0])
def test_restitution_seed_law(c):
    z = zeta_of(c)
    e, res = restitution("seed", c)
    assert e == pytest.approx(math.exp(-z * math.pi / math.sqrt(1 - z * z)), rel=1e-6)


@pytest.mark.parametrize("c", [200.0, 1200.0])
def test_restitution_no_pull_law(c):
    z = zeta_of(c)
    phi = math.pi - math.atan2(2 * z * math.sqrt(1 - z * z), 1 - 2 * z * z)
    e, _ = restitution("no_pull", c)
    assert e == pytest.approx(math.exp(-z * phi / math.sqrt(1 - z * z)), rel=1e-6)


def elasto_backlash_restitution(m, k, c, v0):
    """Piecewise closed form of the ElastoBacklash impact of a mass on a fixed flank.

    Penetration x >= 0. While k x < c xdot: F = 2 k x (undamped, w2 = sqrt(2k/m)); after
    that F = k x + c xdot (damped oscillator) until F = 0, when the flank releases.
    """
    w2 = math.sqrt(2 * k / m)
    t1 = math.atan(c * w2 / k) / w2  # k x = c xdot with x = v0/w2 sin(w2 t)
    x1 = v0 / w2 * math.sin(w2 * t1)
    v1 = v0 * math.cos(w2 * t1)
    wn = math.sqrt(k / m)
    z = c / (2 * math.sqrt(k * m))
    wd = wn * math.sqrt(1 - z * z)
    A = x1
    B = (v1 + z * wn * x1) / wd

    def x(t):
        return math.exp(-z * wn * t) * (A * math.cos(wd * t) + B * math.sin(wd * t))

    def xd(t):
        e = math.exp(-z * wn * t)
        return e * ((-z * wn * A + wd * B) * math.cos(wd * t) + (-z * wn * B - wd * A)
                    * math.sin(wd * t))

    def force(t):
        return k * x(t) + c * xd(t)

    t_end = brentq(force, 1e-3 / wn, math.pi / wd)
    return abs(xd(t_end)) / v0


@pytest.mark.parametrize("c", [200.0, 1200.0])
def test_restitution_elasto_backlash_law(c):
    J, R, k, v0 = 7.0e-4, 0.045, 1.5e8, 0.05
    e, _ = restitution("elasto_backlash", c, v0)
    assert e == pytest.approx(elasto_backlash_restitution(J / R ** 2, k, c, v0), rel=1e-6)


def test_impacts_independent_of_output_rate():
    a, _ = restitution("no_pull", 600.0)
    res_fast = run_text(bounce_model("no_pull", 600.0, 0.05 / 0.045)
                        .replace("sample_rate: 1000", "sample_rate: 100000"))
    _, res_slow = restitution("no_pull", 600.0)
    np.testing.assert_allclose(res_fast.events["mesh"]["time"], res_slow.events["mesh"]["time"],
                               rtol=1e-9)
