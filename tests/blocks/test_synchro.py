"""Synchroniser: rigid and spline engagement, open oil-film drag, gear selection by --set.

Three model topologies are compiled: the two-gear box (once per selected gear: the engaged
synchroniser drops out of the kernels), two free inertias, and a gear on a fixed hub.
"""
import math
import textwrap

import numpy as np
import pytest

from rattle.blocks.synchro import Synchronizer, petroff_coefficient, synchronizer_kernel
from rattle.core.errors import ModelError, ModelErrors
from rattle.core.graph import build_graph
from rattle.core.model import load_model
from rattle.core.run import simulate


def model(text, overrides=()):
    return load_model(text=textwrap.dedent(text), overrides=list(overrides), filename="t.yaml")


# --- gearbox: one hub, two idling gears, the selected one engaged -----------------------------
J_HUB, J_G1, J_G2, T_DRIVE = 0.01, 0.002, 0.003, 2.0

GEARBOX = f"""
rattle: 1
name: box
parameters: {{gear: 1, drag: 0.0}}
blocks:
  hub:   {{type: inertia, J: {J_HUB}}}
  gear1: {{type: inertia, J: {J_G1}}}
  gear2: {{type: inertia, J: {J_G2}}}
  drive: {{type: torque_source, torque: {T_DRIVE}, connect: {{flange: hub}}}}
  sync1:
    type: synchronizer
    gear_number: 1
    selected: $gear
    c_open: $drag
    connect: {{hub: hub, gear: gear1}}
  sync2:
    type: synchronizer
    gear_number: 2
    selected: $gear
    c_open: $drag
    connect: {{hub: hub, gear: gear2}}
scenario: {{t_end: 0.5 s, sample_rate: 200 Hz}}
solver: {{rtol: 1e-10}}
"""


def test_gear_selection_by_set_merges_the_engaged_gear():
    """--set gear=N engages synchroniser N: its gear joins the hub's DOF, the other stays free."""
    for gear, engaged, idle, J_eng in ((1, "gear1", "gear2", J_G1), (2, "gear2", "gear1", J_G2)):
        sg = build_graph(model(GEARBOX, [f"gear={gear}"]))
        free = sg.free_dofs
        assert len(free) == 2
        assert sg.body_dof["hub"] is sg.body_dof[engaged]
        assert sg.body_dof[idle] is not sg.body_dof["hub"]
        assert sg.body_dof["hub"].inertia == pytest.approx(J_HUB + J_eng, rel=1e-15)
        # the engaged synchroniser is a constraint (no kernel), the open one a kernel block
        assert f"sync{gear}" not in sg.order and f"sync{3 - gear}" in sg.order
    # without an override the model's parameters: {gear: 1} applies
    assert build_graph(model(GEARBOX)).body_dof["gear1"].bodies == ["hub", "gear1"]


@pytest.mark.parametrize("gear", [1, 2])
def test_rigid_engaged_gear_moves_with_the_hub(gear):
    """No drag: the hub with the engaged gear accelerates at T / (J_hub + J_gear) exactly and
    the open gear stays at rest."""
    J_eng = J_G1 if gear == 1 else J_G2
    res = simulate(model(GEARBOX, [f"gear={gear}"]))
    t = res.time
    w_exact = T_DRIVE / (J_HUB + J_eng) * t
    np.testing.assert_allclose(res.signals["hub.omega"], w_exact, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(res.signals[f"gear{gear}.omega"], res.signals["hub.omega"])
    np.testing.assert_array_equal(res.signals[f"gear{3 - gear}.omega"], 0.0)
    # the open synchroniser reports itself open and carries no torque without drag
    np.testing.assert_array_equal(res.signals[f"sync{3 - gear}.engaged"], 0.0)
    np.testing.assert_array_equal(res.signals[f"sync{3 - gear}.torque"], 0.0)
    assert f"sync{gear}.torque" not in res.signals  # merged: no kernel, no outputs


def test_open_gear_is_dragged_by_the_oil_film():
    """Gear 1 engaged, gear 2 dragged by c (omega_hub - omega_gear2). Closed form of the two-DOF
    linear system: M w + J2 v = T t and s = w - v = s_inf (1 - exp(-lambda t)) with
    lambda = c (1/M + 1/J2), s_inf = T / (M lambda)."""
    c = 4e-3
    res = simulate(model(GEARBOX, ["gear=1", f"drag={c}"]))
    t = res.time
    M, J2 = J_HUB + J_G1, J_G2
    lam = c * (1.0 / M + 1.0 / J2)
    s = T_DRIVE / (M * lam) * (1.0 - np.exp(-lam * t))
    w = (T_DRIVE * t + J2 * s) / (M + J2)
    np.testing.assert_allclose(res.signals["hub.omega"], w, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(res.signals["gear2.omega"], w - s, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(res.signals["sync2.torque"], c * s, rtol=1e-9, atol=1e-12)
    # energy: work in = kinetic + dissipated (nothing stored)
    sig = res.signals
    balance = sig["system.kinetic_energy"] + sig["system.dissipated"] - sig["system.work_in"]
    assert np.max(np.abs(balance)) < 1e-9 * np.max(sig["system.work_in"])
    np.testing.assert_array_equal(sig["system.stored_energy"], 0.0)


# --- two free inertias: spline engagement and open drag share one topology --------------------
J1, J2_, K_SPLINE = 0.02, 0.005, 5.0e4

PAIR = f"""
rattle: 1
name: pair
parameters: {{engage: true, c: 0.0, cs: 0.0}}
blocks:
  hub:  {{type: inertia, J: {J1}}}
  gear: {{type: inertia, J: {J2_}}}
  sync:
    type: synchronizer
    engaged: $engage
    mode: spline
    k_spline: {K_SPLINE}
    c_spline: $cs
    c_open: $c
    connect: {{hub: hub, gear: gear}}
initial:
  hub: {{theta: 1.0e-3, omega: 10}}
  gear: {{omega: 10}}
scenario: {{t_end: 0.2 s, sample_rate: 50 kHz}}
solver: {{rtol: 1e-10}}
"""


def _crossings(t, y):
    """Times where y changes sign (linear interpolation between samples)."""
    i = np.nonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0)[0]
    return t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])


def test_spline_engaged_two_inertia_natural_frequency():
    """Free vibration of the spline twist: omega_n = sqrt(k (J1 + J2) / (J1 J2))."""
    res = simulate(model(PAIR))
    tc = _crossings(res.time, res.signals["sync.torque"])
    assert len(tc) > 40
    period = 2.0 * (tc[-1] - tc[0]) / (len(tc) - 1)
    wn = math.sqrt(K_SPLINE * (J1 + J2_) / (J1 * J2_))
    assert abs(2.0 * math.pi / period / wn - 1.0) < 1e-6
    np.testing.assert_array_equal(res.signals["sync.engaged"], 1.0)
    # undamped: stored + kinetic is conserved; the amplitude is the initial twist
    sig = res.signals
    total = sig["system.kinetic_energy"] + sig["system.stored_energy"]
    assert np.max(np.abs(total - total[0])) < 1e-8 * total[0]
    assert np.max(np.abs(sig["sync.torque"])) == pytest.approx(K_SPLINE * 1e-3, rel=1e-6)


def test_spline_damped_energy_ledger():
    """With c_spline > 0: kinetic + stored + dissipated stays at its initial value."""
    res = simulate(model(PAIR, ["cs=2.0"]))
    sig = res.signals
    total = sig["system.kinetic_energy"] + sig["system.stored_energy"] + sig["system.dissipated"]
    assert np.max(np.abs(total - total[0])) < 1e-8 * total[0]
    # the vibration energy (1/2 k A^2 = 0.025 J) is almost all gone after 0.2 s
    assert sig["system.dissipated"][-1] == pytest.approx(0.5 * K_SPLINE * 1e-6, rel=1e-6)


def test_open_pair_relative_speed_decays_exponentially():
    """Open (engaged: false): slip s = omega_hub - omega_gear obeys s' = -c (1/J1 + 1/J2) s;
    the spline stiffness is not applied."""
    c = 0.05
    m = model(PAIR, ["engage=false", f"c={c}", "initial.gear.omega=2"])
    assert build_graph(m).order == ["sync"]
    res = simulate(m)
    t = res.time
    s = res.signals["hub.omega"] - res.signals["gear.omega"]
    exact = 8.0 * np.exp(-c * (1.0 / J1 + 1.0 / J2_) * t)
    np.testing.assert_allclose(s, exact, rtol=1e-8, atol=1e-10)
    np.testing.assert_array_equal(res.signals["sync.engaged"], 0.0)
    # momentum is conserved by the equal and opposite drag torques
    p = J1 * res.signals["hub.omega"] + J2_ * res.signals["gear.omega"]
    np.testing.assert_allclose(p, J1 * 10 + J2_ * 2, rtol=1e-12)


# --- gear on a fixed hub: Couette spin-down ---------------------------------------------------
FIXED = """
rattle: 1
name: couette
parameters: {eta: 0.022 Pa s}
blocks:
  shaft: {type: ground}
  gear:  {type: inertia, J: 7.0e-4 kg m^2}
  sync:
    type: synchronizer
    gear_number: 3
    selected: 2
    film_length: 20 mm
    film_radius: 20 mm
    film_gap: 50 um
    connect: {hub: shaft, gear: gear}
    inputs: {eta: $eta}
initial:
  gear: {omega: 100 rad/s}
scenario: {t_end: 3 s, sample_rate: 100 Hz}
solver: {rtol: 1e-10}
"""


def test_couette_spin_down_on_a_fixed_hub():
    """omega = omega0 exp(-c t / J) with Petroff c = films 2 pi eta L R^3 / j."""
    J = 7.0e-4
    for films, eta in ((1, 0.022), (2, 0.011), (1, 0.05)):
        m = model(FIXED, [f"sync.films={films}", f"eta={eta}"])
        c = films * 2.0 * math.pi * eta * 0.02 * 0.02**3 / 50e-6
        res = simulate(m)
        t = res.time
        exact = 100.0 * np.exp(-c * t / J)
        np.testing.assert_allclose(res.signals["gear.omega"], exact, rtol=1e-8)
        # drag torque on the gear: c (omega_hub - omega_gear) = -c omega_gear
        np.testing.assert_allclose(res.signals["sync.torque"], -c * exact, rtol=1e-8)
        # all kinetic energy goes to dissipation
        sig = res.signals
        total = sig["system.kinetic_energy"] + sig["system.dissipated"]
        np.testing.assert_allclose(total, 0.5 * J * 100.0**2, rtol=1e-9)


# --- the law itself, without a simulation ----------------------------------------------------
def _call(values, theta, omega, eta=0.022):
    p = Synchronizer.pack(Synchronizer.resolve(dict(values)))
    tau = np.zeros(2)
    y = np.zeros(2)
    e = np.zeros(3)
    synchronizer_kernel(0.0, np.array(theta, float), np.array(omega, float),
                        np.array([0, 1], np.int64), p, np.zeros(0), np.zeros(0),
                        np.array([eta]), y, tau, e)
    return tau, y, e


BASE = {"gear_number": None, "selected": None, "engaged": None, "mode": "spline",
        "k_spline": 3.0e4, "c_spline": 1.5, "c_open": None, "film_length": None,
        "film_radius": None, "film_gap": None, "films": 1.0}


def test_kernel_spline_law_and_energy():
    theta, omega = [0.01, 0.004], [30.0, 27.5]
    tau, y, e = _call(dict(BASE, engaged="true"), theta, omega)
    twist, slip = 0.006, 2.5
    T = 3.0e4 * twist + 1.5 * slip
    assert y[0] == pytest.approx(T, rel=1e-15) and y[1] == 1.0
    assert tau[0] == pytest.approx(-T, rel=1e-15) and tau[1] == pytest.approx(T, rel=1e-15)
    # dissipated = power taken from the bodies - d(stored)/dt
    taken = -(tau[0] * omega[0] + tau[1] * omega[1])
    assert e[0] == pytest.approx(0.5 * 3.0e4 * twist**2, rel=1e-15)
    assert e[1] == pytest.approx(taken - 3.0e4 * twist * slip, rel=1e-12)
    assert e[2] == 0.0


def test_kernel_open_petroff_drag():
    """Open: only the film drag, c = 2 pi eta L R^3 / j (twist ignored)."""
    vals = dict(BASE, gear_number=2, selected=1, film_length=0.025, film_radius=0.018,
                film_gap=4e-5, films=2.0)
    tau, y, e = _call(vals, [0.3, 0.0], [100.0, 20.0], eta=0.03)
    c = 2.0 * 2.0 * math.pi * 0.03 * 0.025 * 0.018**3 / 4e-5
    assert c / 0.03 == pytest.approx(petroff_coefficient(0.025, 0.018, 4e-5, 2.0), rel=1e-15)
    assert y[0] == pytest.approx(c * 80.0, rel=1e-14) and y[1] == 0.0
    assert tau[0] == -y[0] and tau[1] == y[0]
    assert e[0] == 0.0 and e[1] == pytest.approx(c * 80.0**2, rel=1e-14)


def test_engagement_logic():
    r = Synchronizer.resolve
    assert Synchronizer.constraint_ratio(r(dict(BASE, mode="rigid", gear_number=2,
                                                selected=2))) == 1.0
    assert Synchronizer.constraint_ratio(r(dict(BASE, mode="rigid", gear_number=2,
                                                selected=3))) is None
    assert Synchronizer.constraint_ratio(r(dict(BASE, gear_number=2, selected=2))) is None
    # an explicit engaged value overrides the selection; YAML booleans arrive as text
    assert r(dict(BASE, gear_number=2, selected=2, engaged="False"))["_engaged"] is False
    assert r(dict(BASE, engaged="1"))["_engaged"] is True
    # only an engaged synchroniser ties the speeds for the initial condition
    assert Synchronizer.speed_ratio(r(dict(BASE, engaged="yes"))) == 1.0
    assert Synchronizer.speed_ratio(r(dict(BASE, engaged="no"))) is None


BAD = """
rattle: 1
blocks:
  a: {type: inertia, J: 1}
  b: {type: inertia, J: 1}
  s: {type: synchronizer, connect: {hub: a, gear: b}, %s}
"""


@pytest.mark.parametrize("extra, field", [
    ("gear_number: 1", "blocks.s.selected"),
    ("mode: rigid", "blocks.s.engaged"),
    ("engaged: maybe", "blocks.s.engaged"),
    ("engaged: true, mode: spline", "blocks.s.k_spline"),
    ("engaged: false, film_length: 1 cm, film_radius: 1 cm", "blocks.s.film_gap"),
    ("engaged: false, c_open: 1, film_length: 1 cm, film_radius: 1 cm, film_gap: 1e-4",
     "blocks.s.c_open"),
    ("selected: 1.5, gear_number: 1", "blocks.s.selected"),
])
def test_bad_parameters_name_the_field(extra, field):
    with pytest.raises((ModelError, ModelErrors)) as info:
        model(BAD % extra)
    assert field in str(info.value)


def test_yaml_boolean_engaged_and_rigid_spline_choice():
    """engaged: true (a YAML boolean) engages; rigid merges, spline keeps two DOFs."""
    rigid = build_graph(model(BAD % "engaged: true"))
    assert len(rigid.free_dofs) == 1 and rigid.order == []
    spline = build_graph(model(BAD % "engaged: yes, mode: spline, k_spline: 1e3"))
    assert len(spline.free_dofs) == 2 and spline.order == ["s"]
