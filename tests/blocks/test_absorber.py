"""Centrifugal pendulum absorber (blocks/absorber.py, docs/physics.md section 17).

Oracles:
- linear modes at a steady speed Omega (``rattle modes --at``): the pendulums swinging
  against each other (the carrier at rest) at exactly n_t Omega, n_t = sqrt(R / l), and
  the mode of the pendulums in unison with a free carrier at the closed form
  n_t Omega sqrt(1 + N m R^2 (1 + n_t^2)^2 / (n_t^4 J)), at two speeds;
- the order it removes: a free carrier excited at its tuned order by a harmonic_torque of
  its angle, the pendulums started on their small-amplitude steady swing: the carrier's
  angular acceleration at that order falls by more than three orders of magnitude against
  the same rotor with the pendulums' mass fixed at their rest radius, and the residue
  (the circular path's nonlinearity) falls as the square of the amplitude;
- large swings at a constant carrier speed: the plane pendulum's amplitude-dependent
  frequency n_t Omega pi / (2 K(sin^2(A/2))), to 2e-7, at A = 0.3 and 1 rad;
- the forced response (``rattle response``): an engine at the absorber's order drives the
  carrier, which drives a load through a shaft: the linear carrier acceleration at that
  order vanishes (antiresonance) against the same driveline without the absorber;
- the energy ledger closes, with the pendulums swinging into their damped end stops too;
- a carrier joined rigidly to another body, two absorbers on one body, or a block reading
  the absorber's outputs are refused.
Topologies compiled: rotor + absorber, rotor alone, engine driveline with and without it.
"""
import math

import numpy as np
import pytest

from rattle.core.errors import ModelError
from rattle.core.run import prepare
from rattle.post import modes as modes_mod
from rattle.post.campbell import natural_frequencies
from rattle.post.response import forced_response
from rattle.tests.conftest import model_from, run_text

J, N, M, R, ORDER = 0.05, 2, 0.2, 0.08, 2.0
L = R / ORDER**2
OMEGA = 157.0  # rad/s
LINEAR_STIFFNESS = N * M * R * (R + L)  # N m per rad of unison swing, per (rad/s)^2


def rotor_text(amplitude, absorber=True, t_end=0.4, extra=""):
    """A free rotor excited at the tuned order by its angle; with the absorber, its
    pendulums start on the steady swing of the linear theory, phi = phi0 cos(n theta) with
    phi0 = -A / (N m R (R + l) Omega^2), which holds the rotor at constant speed."""
    phi0 = -amplitude / (LINEAR_STIFFNESS * OMEGA**2)
    inertia = J if absorber else J + N * M * (R + L) ** 2
    cpa = f"""
  cpa:
    type: pendulum_absorber
    connect: {{carrier: rotor}}
    count: {N}
    mass: {M}
    radius: {R}
    order: {ORDER}
    initial: {{"phi[0]": {phi0!r}, "phi[1]": {phi0!r}}}
{extra}""" if absorber else ""
    return f"""
rattle: 1
name: cpa_rotor
blocks:
  rotor: {{type: inertia, J: {inertia!r}}}
  exc: {{type: harmonic_torque, connect: {{flange: rotor}}, amplitudes: [{amplitude}],
         orders: [{ORDER}]}}
{cpa}
initial: {{steady: {{body: rotor, omega: {OMEGA}}}}}
scenario: {{t_end: {t_end}, sample_rate: 20000}}
solver: {{rtol: 1e-10, ledger_error: in_norm}}
"""


def order_amplitude(res, order):
    """Amplitude of the rotor's angular acceleration at ``order`` of its angle: omega
    fitted over whole revolutions with orders 1-4 of the angle, times order x Omega."""
    th, w = res.signals["exc.phase"], res.signals["rotor.omega"]
    keep = th - th[0] <= 2 * math.pi * int((th[-1] - th[0]) / (2 * math.pi))
    th, w = th[keep], w[keep]
    orders = (1.0, 2.0, 3.0, 4.0)
    cols = [np.ones_like(th)] + [f(o * th) for o in orders for f in (np.cos, np.sin)]
    c, *_ = np.linalg.lstsq(np.array(cols).T, w, rcond=None)
    k = orders.index(order)
    return order * OMEGA * math.hypot(c[1 + 2 * k], c[2 + 2 * k])


def ledger_drift(res):
    s = res.signals
    bal = (s["system.kinetic_energy"] + s["system.stored_energy"] + s["system.dissipated"]
           - s["system.work_in"])
    return np.max(np.abs(bal - bal[0])) / np.max(s["system.kinetic_energy"])


def test_modes_at_the_tuned_order_times_speed():
    model = model_from(rotor_text(0.0))  # pendulums at rest on the carrier
    unison = math.sqrt(1.0 + N * M * R**2 * (1 + ORDER**2) ** 2 / (ORDER**4 * J))
    for at in (100.0, 300.0):
        res = modes_mod.analyse(model, at=at)
        f_t = ORDER * at / (2 * math.pi)
        assert len(res.f_n) == 2
        assert res.f_n[0] == pytest.approx(f_t, rel=1e-7)
        assert res.internal[0] == "cpa" and res.dominant_dof(0) == "-"  # carrier at rest
        assert res.f_n[1] == pytest.approx(f_t * unison, rel=1e-7)
        assert res.dominant_dof(1) == "rotor"
        np.testing.assert_allclose(res.zeta, 0.0, atol=1e-7)
        assert "none (cpa only)" in modes_mod.table(res)


def test_removes_its_order_at_small_amplitude():
    ratios = []
    for amplitude in (1.0, 0.5):
        with_cpa = run_text(rotor_text(amplitude))
        without = run_text(rotor_text(amplitude, absorber=False))
        a_without = order_amplitude(without, ORDER)
        # without the absorber the rotor takes the whole torque: A / J_total
        assert a_without == pytest.approx(amplitude / (J + N * M * (R + L) ** 2), rel=2e-3)
        ratios.append(order_amplitude(with_cpa, ORDER) / a_without)
        assert ledger_drift(with_cpa) < 1e-10
        phi = with_cpa.signals["cpa.angle"]
        assert np.max(np.abs(phi)) == pytest.approx(
            amplitude / (LINEAR_STIFFNESS * OMEGA**2), rel=2e-2)
    assert ratios[0] < 1e-3  # measured 2.8e-4 (A = 1 N m, phi0 = 0.013 rad)
    assert ratios[1] < 0.3 * ratios[0]  # the residue is the path's nonlinearity: ~ A^2


def test_energy_ledger_with_end_stops():
    """Pendulums flung against damped stops at a low carrier speed: the ledger closes and
    the stops bound the travel."""
    extra = ("    travel: 0.3\n    k_stop: 200.0\n    c_stop: 0.01\n    c: 1e-5\n")
    text = rotor_text(1.0, extra=extra, t_end=0.3).replace(
        'initial: {"phi[0]', 'initial: {"phidot[0]": 60.0, "phidot[1]": -40.0, "phi[0]')
    res = run_text(text, overrides=["initial.rotor.omega=20"])
    stop = res.signals["cpa.stop_torque"]
    assert np.count_nonzero(stop) > 0  # the stops were hit
    # the stops' kinks are not located events: the ledger closes to the solver's accuracy,
    # 8e-9 of the energy at rtol 1e-10 (measured), 3.5e-7 at rtol 1e-8
    assert ledger_drift(res) < 3e-8
    coarse = run_text(text, overrides=["initial.rotor.omega=20", "solver.rtol=1e-8"])
    assert ledger_drift(res) < 0.1 * ledger_drift(coarse)
    d = res.signals["system.dissipated"]
    assert d[-1] > 0.0 and np.all(np.diff(d) >= -1e-12)
    assert np.max(np.abs(res.signals["cpa.angle_max"])) < 0.3 + 0.2


def test_large_swings_soften_as_a_pendulum_in_the_centrifugal_field():
    """At a constant carrier speed (J = 1e4 kg m^2) the equation of a pendulum is
    phi'' = -(R/l) Omega^2 sin phi, the plane pendulum's: released from rest at phi = A it
    swings at n_t Omega pi / (2 K(sin^2(A/2))) (K: the complete elliptic integral of the
    first kind), 6 % below the tuned order at A = 1 rad: the circular path's softening."""
    from scipy.special import ellipk

    for A in (0.3, 1.0):
        text = rotor_text(0.0, extra="    travel: 1.5\n", t_end=0.3).replace(
            "J: 0.05}", "J: 1.0e4}").replace('"phi[0]": -0.0, "phi[1]": -0.0',
                                             f'"phi[0]": {A}, "phi[1]": {A}')
        res = run_text(text)
        t, phi = res.time, res.signals["cpa.angle"]
        k = np.nonzero(np.sign(phi[:-1]) != np.sign(phi[1:]))[0]
        zeros = t[k] - phi[k] * (t[k + 1] - t[k]) / (phi[k + 1] - phi[k])
        period = 2.0 * (zeros[-1] - zeros[0]) / (len(zeros) - 1)
        expected = ORDER * OMEGA * math.pi / (2.0 * ellipk(math.sin(A / 2) ** 2))
        assert 2 * math.pi / period == pytest.approx(expected, rel=1e-6), A  # 1.2e-7, 1.9e-7
        assert np.max(np.abs(phi)) == pytest.approx(A, rel=1e-6)


DRIVELINE = """
rattle: 1
name: cpa_driveline
blocks:
  flywheel: {type: inertia, J: 0.05}
  engine: {type: engine, connect: {flange: flywheel}, torque: 0, orders: [2, 4],
           amplitudes: [50, 20]}
  load: {type: inertia, J: 0.3}
  shaft: {type: spring_damper, k: 2.0e3, c: 0.5, connect: {a: flywheel, b: load}}
CPA
initial: {steady: {body: flywheel, omega: 2000 rpm}}
scenario: {t_end: 0.1}
"""
CPA = ("  cpa: {type: pendulum_absorber, connect: {carrier: flywheel}, count: 1, mass: 0.4,"
       " radius: 0.08, order: 2}")


def test_forced_response_antiresonance_and_campbell():
    """One pendulum of 0.4 kg (two identical undamped ones would have their mode against
    each other exactly at the forcing frequency: a singular system, solved least-squares)."""
    speeds = np.array([150.0, 250.0, 400.0])
    with_cpa = forced_response(model_from(DRIVELINE.replace("CPA", CPA)), [2.0, 4.0], speeds)
    without = forced_response(model_from(DRIVELINE.replace("CPA", "")), [2.0, 4.0], speeds)
    k = with_cpa.bodies.index("flywheel")
    tuned = with_cpa.alpha[0, :, k] / without.alpha[0, :, k]
    assert np.all(tuned < 1e-6), tuned  # the tuned order: none left on the carrier
    other = with_cpa.alpha[1, :, k] / without.alpha[1, :, k]
    assert np.all((other > 0.1) & (other < 10.0))  # order 4 is not removed
    # the Campbell diagram of the free rotor: the pendulums' own mode at 2 Omega, and the
    # unison mode above it, at every speed
    f_n = natural_frequencies(model_from(rotor_text(0.0)), speeds)[0]
    unison = math.sqrt(1.0 + N * M * R**2 * (1 + ORDER**2) ** 2 / (ORDER**4 * J))
    np.testing.assert_allclose(f_n, ORDER * speeds[:, None] / (2 * math.pi) * [1.0, unison],
                               rtol=1e-7)


@pytest.mark.parametrize("change, message", [
    ("    length: 0.02\n", "give the tuned order or the length"),
    ("  other: {type: pendulum_absorber, connect: {carrier: rotor}, mass: 0.1, radius: 0.05, "
     "order: 4}\n", "one such block per body"),
    ("  hub: {type: inertia, J: 0.01}\n  lock: {type: rigid, connect: {a: rotor, b: hub}}\n",
     "shares its degree of freedom with hub"),
    ("  eng: {type: engine, connect: {flange: rotor}, torque: 1, inputs: {throttle: "
     "cpa.angle}}\n", "cannot be wired"),
])
def test_refused_layouts(change, message):
    text = rotor_text(1.0).replace("initial: {steady", change.replace("\n  ", "\n  ", 1)
                                   + "initial: {steady")
    if change.startswith("    length"):
        text = rotor_text(1.0, extra=change)
    with pytest.raises(ModelError, match=message):
        prepare(model_from(text))
