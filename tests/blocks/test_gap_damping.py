"""Damping in the gap of a gear mesh (gap_damping): the oil between the flanks brakes the
relative motion while the gap is open (Kahraman & Singh damp at all times, the seed only in
contact). Oracle: two free gears across a wide gap, Xdot(t) = Xdot0 exp(-c_gap t / m_eq)."""
import math

import numpy as np
import pytest

J_A, J_B, R_A, R_B = 0.02, 0.005, 0.03, 0.04
M_EQ = 1.0 / (R_A**2 / J_A + R_B**2 / J_B)
MODEL = """
rattle: 1
name: gap
blocks:
  a: {{type: inertia, J: {J_A}}}
  b: {{type: inertia, J: {J_B}}}
  mesh:
    type: gear_mesh
    connect: {{a: a, b: b}}
    base_radius_a: {R_A}
    base_radius_b: {R_B}
    k: 1e8
    c: 300
    backlash: 1 m        # never closed in this run
    law: {law}
    gap_damping: {c_gap}
initial:
  a: {{omega: 10}}
  b: {{omega: 0}}
scenario: {{t_end: 0.05, sample_rate: 2 kHz}}
solver: {{rtol: 1e-10}}
"""


@pytest.mark.parametrize("law", ["seed", "no_pull", "elasto_backlash"])
def test_relative_speed_decays_in_the_open_gap(run_yaml, law):
    c_gap = 100.0  # m_eq / c_gap = 27 ms: the speed falls to 16 % in the run
    res = run_yaml(MODEL.format(J_A=J_A, J_B=J_B, R_A=R_A, R_B=R_B, law=law, c_gap=c_gap))
    t = res.time
    xdot = R_A * res.signals["a.omega"] - R_B * res.signals["b.omega"]
    expected = R_A * 10.0 * np.exp(-c_gap * t / M_EQ)
    np.testing.assert_allclose(xdot, expected, rtol=1e-7)
    # the force is the damping force, and the momentum R_b J_a w_a + R_a J_b w_b is kept
    np.testing.assert_allclose(res.signals["mesh.force"], c_gap * xdot, rtol=1e-9)
    L = J_A * res.signals["a.omega"] / R_A + J_B * res.signals["b.omega"] / R_B
    np.testing.assert_allclose(L, L[0], rtol=1e-9)


def test_without_gap_damping_the_gears_fly_free(run_yaml):
    res = run_yaml(MODEL.format(J_A=J_A, J_B=J_B, R_A=R_A, R_B=R_B, law="seed", c_gap=0))
    assert np.all(res.signals["mesh.force"] == 0.0)
    np.testing.assert_allclose(res.signals["a.omega"], 10.0, rtol=1e-12)


def test_dissipated_energy_is_the_kinetic_energy_lost(run_yaml):
    res = run_yaml(MODEL.format(J_A=J_A, J_B=J_B, R_A=R_A, R_B=R_B, law="no_pull",
                                c_gap=100.0))
    ke = res.signals["system.kinetic_energy"]
    lost = ke[0] - ke[-1]
    assert lost > 0.05 * ke[0]  # the relative motion is 12 % of the kinetic energy
    assert res.signals["system.dissipated"][-1] == pytest.approx(lost, rel=1e-6)
    assert math.isclose(res.signals["system.work_in"][-1], 0.0, abs_tol=1e-12)
