"""Rotational backlash (blocks/backlash.py, Modelica ElastoBacklash; docs/physics.md section
12): two free inertias closing the gap with a relative speed w0, the closed forms of the
impact (contact duration, rebound speed, restitution of each law), the time to cross the gap
and the energy ledger with the stored energy of the contact spring.

Relative motion of two free inertias is that of one body of J_eq = 1 / (1/J_a + 1/J_b)
against a fixed flank, so the one-body closed forms hold with J_eq.
"""
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from conftest import model_from, run_text
from rattle.core.impacts import entries
from rattle.blocks.backlash import Backlash
from rattle.core.errors import ModelError

JA, JB, C, B, W0 = 0.02, 0.03, 1.0e4, 0.02, 1.0
J_EQ = 1.0 / (1.0 / JA + 1.0 / JB)

# a turns at w0, b stands still, both start at the centre of the gap (phi_rel = 0)
PAIR = """
rattle: 1
name: backlash_pair
blocks:
  a: {{type: inertia, J: {JA}}}
  b: {{type: inertia, J: {JB}}}
  bl: {{type: backlash, c: {C}, d: {d}, b: {B}, law: {law}, connect: {{a: a, b: b}}}}
initial:
  a: {{omega: {W0}}}
  b: {{omega: 0.0}}
scenario: {{t_end: {t_end}, sample_rate: 10000}}
solver: {{rtol: 1e-10, speed_error: absolute, max_step_fraction: 0.02, ledger_error: in_norm}}
record: [a.omega, b.omega, bl.torque, bl.phi_rel, bl.contact, system.kinetic_energy,
         system.stored_energy, system.dissipated, system.work_in]
"""


def run_pair(d=0.0, law="elasto_backlash", t_end=0.1):
    return run_text(PAIR.format(JA=JA, JB=JB, C=C, B=B, W0=W0, d=d, law=law, t_end=t_end))


def test_undamped_contact_duration_rebound_and_gap_crossing():
    """d = 0: the first impact at t = (b/2) / w0 (from the centre), on the drive flank (a
    drives b) with Xdot = w0; the contact lasts pi sqrt(J_eq / c) and returns the relative
    speed reversed (elastic: energy conserved); the flight to the other flank takes b / w0.
    Tolerances: 1e-9 s on the times (located events), 1e-7 on the speeds."""
    Tc = math.pi * math.sqrt(J_EQ / C)
    res = run_pair()
    ev = entries(res.events["bl"])
    assert list(ev["flank"]) == [1, -1, 1, -1]
    t1 = B / 2 / W0
    period = Tc + B / W0  # one contact and one crossing of the whole gap
    np.testing.assert_allclose(ev["time"], t1 + period * np.arange(4), rtol=0, atol=1e-9)
    np.testing.assert_allclose(ev["velocity"], W0 * np.array([1, -1, 1, -1]), rtol=1e-7)
    assert ev["time_contact_drive"] == pytest.approx(2 * Tc, rel=1e-7)
    assert ev["time_contact_coast"] == pytest.approx(2 * Tc, rel=1e-7)
    # the block's contact duration (the step cap's) is the same closed form
    assert Backlash.contact_duration({"c": C}, JA, JB) == pytest.approx(Tc, rel=1e-15)
    assert res.stats["shortest_contact"] == pytest.approx(Tc, rel=1e-15)
    assert Backlash.contact_duration({"c": C}, JA, math.inf) == pytest.approx(
        math.pi * math.sqrt(JA / C), rel=1e-15)
    # after the first contact: elastic collision of two bodies, momentum conserved
    t = res.time
    i = np.searchsorted(t, t1 + Tc + 0.25 * B / W0)
    wa, wb = res.signals["a.omega"][i], res.signals["b.omega"][i]
    assert wa == pytest.approx((JA - JB) / (JA + JB) * W0, rel=1e-7)
    assert wb == pytest.approx(2 * JA / (JA + JB) * W0, rel=1e-7)


def elasto_backlash_restitution(m, k, c, v0):
    """Piecewise closed form of one ElastoBacklash impact (as tests/core/test_backlash.py
    for the gear mesh): while k x < c xdot the torque is 2 k x (undamped, w2 = sqrt(2k/m));
    then k x + c xdot (damped oscillator) until it falls to 0 and the flank releases.
    Returns (restitution, contact duration)."""
    w2 = math.sqrt(2 * k / m)
    t1 = math.atan(c * w2 / k) / w2
    x1 = v0 / w2 * math.sin(w2 * t1)
    v1 = v0 * math.cos(w2 * t1)
    wn = math.sqrt(k / m)
    z = c / (2 * math.sqrt(k * m))
    wd = wn * math.sqrt(1 - z * z)
    A, Bc = x1, (v1 + z * wn * x1) / wd

    def x(t):
        return math.exp(-z * wn * t) * (A * math.cos(wd * t) + Bc * math.sin(wd * t))

    def xd(t):
        e = math.exp(-z * wn * t)
        return e * ((-z * wn * A + wd * Bc) * math.cos(wd * t)
                    + (-z * wn * Bc - wd * A) * math.sin(wd * t))

    t_end = brentq(lambda t: k * x(t) + c * xd(t), 1e-3 / wn, math.pi / wd)
    return abs(xd(t_end)) / v0, t1 + t_end


@pytest.mark.parametrize("zeta", [0.05, 0.3])
def test_damped_rebound_is_reduced_by_the_closed_form(zeta):
    """With damping the rebound speed is below w0: the elasto_backlash law (Modelica's,
    the default) to its piecewise closed form, the seed law (linear, pulls) to
    exp(-zeta pi / sqrt(1 - zeta^2)) after pi / omega_d (rel 1e-6). The kinetic energy of
    the relative motion that the impact takes, 1/2 J_eq (w0^2 - w1^2), is what the ledger
    dissipated: rel 2e-5 (measured 5e-6 for elasto_backlash: where the torque has released
    but the flanks still overlap, the rhs has a kink inside a step, which the error estimate
    underrates; 1e-12 for the seed law)."""
    d = 2 * zeta * math.sqrt(C * J_EQ)
    e_eb, _ = elasto_backlash_restitution(J_EQ, C, d, W0)
    wd = math.sqrt(C / J_EQ) * math.sqrt(1 - zeta ** 2)
    cases = (("elasto_backlash", e_eb, None),
             ("seed", math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2)), math.pi / wd))
    for law, e_expected, duration in cases:
        res = run_pair(d=d, law=law, t_end=0.03)
        ev = entries(res.events["bl"])
        assert ev["flank"][0] == 1 and ev["velocity"][0] == pytest.approx(W0, rel=1e-7)
        t = res.time
        after = np.searchsorted(t, ev["time"][0] + 0.006)  # in flight after the first contact
        w_rel = res.signals["a.omega"][after] - res.signals["b.omega"][after]
        assert -w_rel / W0 == pytest.approx(e_expected, rel=1e-6), law
        assert -w_rel < W0
        lost = 0.5 * J_EQ * (W0 ** 2 - w_rel ** 2)
        assert res.signals["system.dissipated"][after] == pytest.approx(lost, rel=2e-5), law
        if duration is not None:
            assert ev["time_contact_drive"] == pytest.approx(duration, rel=1e-6)


def test_elasto_backlash_never_pulls():
    """Modelica's law: the torque keeps the sign of the spring torque in contact (the
    damping part never outweighs it), is zero in the gap and starts from zero at the entry."""
    d = 2 * 0.8 * math.sqrt(C * J_EQ)  # heavy damping: the seed law would pull
    res = run_pair(d=d, t_end=0.03)
    T = res.signals["bl.torque"]
    phi = res.signals["bl.phi_rel"]
    contact = res.signals["bl.contact"]
    gap = np.abs(phi) < B / 2
    assert np.all(T[gap] == 0.0) and np.all(contact[gap] == 0.0)
    drive = phi <= -B / 2
    assert np.all(T[drive] >= 0.0) and np.all(contact[drive] == 1.0)
    spring = C * (-phi[drive] - B / 2)
    assert np.all(T[drive] <= 2 * spring + 1e-12)  # tau_c + min(tau_c, tau_d) <= 2 tau_c
    seed = run_pair(d=d, law="seed", t_end=0.03)
    assert seed.signals["bl.torque"].min() < -1e-3  # the printed linear law pulls


def test_energy_ledger_and_stored_energy_in_contact():
    """d = 0: the stored energy is 1/2 c (|phi_rel| - b/2)^2 in contact and 0 in the gap
    (rel 1e-12); kinetic + stored stays at its start value 1/2 J_a w0^2 (rel 1e-7 over four impacts). The
    transmitted torque is c (|phi_rel| - b/2) with the sign of the flank (a drives b: T > 0)."""
    res = run_pair()
    sig = res.signals
    phi = sig["bl.phi_rel"]
    pen = np.maximum(np.abs(phi) - B / 2, 0.0)
    np.testing.assert_allclose(sig["system.stored_energy"], 0.5 * C * pen ** 2, rtol=1e-12,
                               atol=1e-15)
    # at the deepest point the whole relative kinetic energy is in the spring (sampled:
    # the samples fall within 5e-5 s of it)
    peak = 0.5 * J_EQ * W0 ** 2
    assert 0.99 * peak < sig["system.stored_energy"].max() <= peak * (1 + 1e-9)
    total = sig["system.kinetic_energy"] + sig["system.stored_energy"]
    np.testing.assert_allclose(total, 0.5 * JA * W0 ** 2, rtol=1e-7)  # measured 2.4e-8
    assert np.all(sig["system.dissipated"] == 0.0) and np.all(sig["system.work_in"] == 0.0)
    np.testing.assert_allclose(sig["bl.torque"], -np.sign(phi) * C * pen, rtol=1e-12,
                               atol=1e-12)


def test_parameters_checked():
    text = """
    rattle: 1
    name: bad
    blocks:
      a: {type: inertia, J: 1}
      b: {type: inertia, J: 1}
      bl: {type: backlash, c: 0, b: 1 deg, connect: {a: a, b: b}}
    """
    with pytest.raises(ModelError, match="c"):
        model_from(text)
    spec = model_from(text.replace("c: 0", "c: 100")).blocks["bl"]
    assert spec.values["b"] == pytest.approx(math.radians(1.0), rel=1e-15)
    assert spec.values["law"] == "elasto_backlash" and spec.values["d"] == 0.0
