"""Rigid couplings and ideal gears: reflected inertia and kinematic loops."""
import numpy as np
import pytest

from conftest import model_from, run_text
from rattle.core.errors import ModelError
from rattle.core.graph import build_graph

GEARED = """
rattle: 1
name: geared
blocks:
  motor: {type: inertia, J: 0.01}
  gear: {type: inertia, J: 0.5}
  hub: {type: inertia, J: 0.002}
  ratio: {type: gear_ratio, ratio: 3.5, connect: {a: motor, b: gear}}
  join: {type: rigid, connect: {a: motor, b: hub}}
  drive: {type: torque_source, torque: 2.0, connect: {flange: motor}}
scenario: {t_end: 0.5, sample_rate: 1000}
"""


def test_reflected_inertia_closed_form():
    res = run_text(GEARED)
    n, T = 3.5, 2.0
    J_eff = 0.01 + 0.002 + 0.5 / n**2
    t = res.time
    assert res.layout.ndof == 1
    np.testing.assert_allclose(res.signals["motor.omega"], T / J_eff * t, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res.signals["gear.omega"], T / J_eff * t / n, rtol=1e-9,
                               atol=1e-12)
    np.testing.assert_allclose(res.signals["hub.omega"], res.signals["motor.omega"], rtol=1e-12)
    # work in = kinetic energy (no losses)
    s = res.signals
    np.testing.assert_allclose(s["system.kinetic_energy"], s["system.work_in"], rtol=1e-9,
                               atol=1e-12)


def test_inconsistent_kinematic_loop_is_rejected():
    text = GEARED.replace(
        "  drive:", "  loop: {type: gear_ratio, ratio: 3.0, connect: {a: hub, b: gear}}\n  drive:")
    with pytest.raises(ModelError) as exc:
        build_graph(model_from(text))
    assert "inconsistent ratios" in str(exc.value)
    assert "test.yaml" in str(exc.value)


def test_consistent_kinematic_loop_is_accepted():
    text = GEARED.replace(
        "  drive:", "  loop: {type: gear_ratio, ratio: 3.5, connect: {a: hub, b: gear}}\n  drive:")
    sg = build_graph(model_from(text))
    assert len(sg.free_dofs) == 1
    assert sg.free_dofs[0].inertia == pytest.approx(0.012 + 0.5 / 3.5**2)
