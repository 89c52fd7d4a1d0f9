"""Oracles of the open differential (blocks/differential.py): the carrier at the mean of
the side speeds, equal torques without limited slip, the viscous limited slip's closed
form, the torque bias and the lock of a plate-type unit (a friction_clutch between the
sides), the spider mode's frequency, contact records of the backlash and the energy
ledger. Each side is braked by a viscous drag to the housing, so the speeds settle at
closed-form values."""
import numpy as np
import pytest

from conftest import model_from, run_text

T, C_L, C_R = 200.0, 2.0, 8.0  # carrier torque (N m), side drags (N m s/rad)
J_C, J_S = 0.01, 0.02
K = 1e5

MODEL = f"""
rattle: 1
name: differential
parameters: {{b: 0, clsd: 0, Fn: 0, TA: 0}}
blocks:
  housing: {{type: ground}}
  crown: {{type: inertia, J: {J_C}}}
  left: {{type: inertia, J: {J_S}}}
  right: {{type: inertia, J: {J_S}}}
  diff: {{type: open_differential, connect: {{carrier: crown, left: left, right: right}},
         k: {K}, c: 20, backlash: $b, c_lsd: $clsd}}
  drag_l: {{type: spring_damper, connect: {{a: left, b: housing}}, k: 0, c: {C_L}}}
  drag_r: {{type: spring_damper, connect: {{a: right, b: housing}}, k: 0, c: {C_R}}}
  lsd: {{type: friction_clutch, connect: {{a: left, b: right}}, mu_k: 0.1, normal_force: $Fn,
        R_eff: 0.05, n_surfaces: 2}}
  drive: {{type: harmonic_torque, connect: {{flange: crown}}, mean: {T}, amplitudes: [$TA],
          by: time, frequency: 25}}
scenario: {{t_end: 0.3, sample_rate: 1000}}
solver: {{rtol: 1e-9, ledger_error: in_norm}}
"""


def final(res, name):
    return res.signals[name][-1]


def ledger_drift(res):
    s = res.signals
    bal = s["system.kinetic_energy"] + s["system.stored_energy"] + s["system.dissipated"] \
        - s["system.work_in"]
    return np.max(np.abs(bal - bal[0])) / np.max(np.abs(s["system.work_in"]))


def test_open_equal_split_and_mean_speed():
    res = run_text(MODEL)
    w_l, w_r, w_c = (final(res, f"{b}.omega") for b in ("left", "right", "crown"))
    assert w_l == pytest.approx(T / (2 * C_L), rel=1e-9)  # each side takes T / 2
    assert w_r == pytest.approx(T / (2 * C_R), rel=1e-9)
    assert w_c == pytest.approx(0.5 * (w_l + w_r), rel=1e-9)
    assert final(res, "diff.torque") == pytest.approx(T, rel=1e-9)
    assert ledger_drift(res) < 1e-7


def test_viscous_limited_slip_closed_form():
    c_v = 3.0
    res = run_text(MODEL, overrides=[f"clsd={c_v}"])
    # T/2 - c_v (w_l - w_r) = C_L w_l,  T/2 + c_v (w_l - w_r) = C_R w_r
    A = np.array([[C_L + c_v, -c_v], [-c_v, C_R + c_v]])
    w_l, w_r = np.linalg.solve(A, [T / 2, T / 2])
    assert final(res, "left.omega") == pytest.approx(w_l, rel=1e-9)
    assert final(res, "right.omega") == pytest.approx(w_r, rel=1e-9)
    assert final(res, "diff.lsd_torque") == pytest.approx(c_v * (w_l - w_r), rel=1e-9)
    assert ledger_drift(res) < 1e-7


@pytest.mark.parametrize("Fn, locked", [(3000.0, False), (9000.0, True)])
def test_friction_limited_slip_bias_and_lock(Fn, locked):
    """Capacity T_k = mu F_n R n = 30 N m: slips, the sides take T/2 -+ T_k (bias ratio
    130 : 70); 90 N m: above the 60 N m the locked sides need, so they turn together at
    T / (C_L + C_R)."""
    res = run_text(MODEL, overrides=[f"Fn={Fn}"])
    T_k = 0.1 * Fn * 0.05 * 2
    w_l, w_r = final(res, "left.omega"), final(res, "right.omega")
    if locked:
        w = T / (C_L + C_R)
        assert w_l == pytest.approx(w, rel=1e-9) and w_r == pytest.approx(w, rel=1e-9)
        assert final(res, "lsd.torque") == pytest.approx(T / 2 - C_L * w, rel=1e-9)  # left drives right
    else:
        assert C_L * w_l == pytest.approx(T / 2 - T_k, rel=1e-9)
        assert C_R * w_r == pytest.approx(T / 2 + T_k, rel=1e-9)
        assert (C_R * w_r) / (C_L * w_l) == pytest.approx(130.0 / 70.0, rel=1e-9)
    assert final(res, "crown.omega") == pytest.approx(0.5 * (w_l + w_r), rel=1e-9)
    assert ledger_drift(res) < 1e-7


def test_spider_mode_frequency():
    """One elastic mode: omega^2 = k / m_eq, m_eq = 1 / (1/J_c + 1/(4 J_l) + 1/(4 J_r))."""
    from rattle.post.modes import analyse

    model = model_from(MODEL, overrides=["diff.c=0", "drag_l.c=0", "drag_r.c=0"])
    res = analyse(model)
    want = np.sqrt(K * (1 / J_C + 1 / (4 * J_S) + 1 / (4 * J_S))) / (2 * np.pi)
    assert len(res.f_n) == 1
    assert res.f_n[0] == pytest.approx(want, rel=1e-7)
    assert res.strain_blocks == ["diff"]


def test_backlash_contact_records_and_ledger():
    """Backlash 0.02 rad and an alternating carrier torque of 300 N m about the 200 N m
    mean: the spider crosses its gap to the coast flank and back; every entry recorded,
    the impact energy's m_eq from the lever arms (1, 1/2, 1/2)."""
    from rattle.core.system import pair_masses

    res = run_text(MODEL, overrides=["b=0.02", "TA=300"])
    ev = res.events["diff"]
    assert set(np.asarray(ev["flank"]).tolist()) == {1.0, -1.0}
    m_eq = 1.0 / (1 / J_C + 1 / (4 * J_S) + 1 / (4 * J_S))
    assert pair_masses(res.layout)["diff"] == pytest.approx(m_eq, rel=1e-12)
    assert ledger_drift(res) < 1e-6
