"""A wheel merged into the car body through a rolling constraint (one degree of freedom of
mixed bodies): the two defects of issue 11.

1. The merged DOF's kind and reference body followed the order of the file: a wheel listed
   before the car made it rotational (named after the wheel, inertia in kg m^2, angle
   tolerances). Now a group holding a translational body is translational, the reference
   the translational body (core/graph.py).
2. The vehicle block's axle loads took the inertia of its body's DOF as the weight, so a
   merged wheel's J / r^2 weighed on the axles. The vehicle's own mass m sets the weight and
   the load transfer now; the merged inertia still counts in the dynamics.
"""
import math

import numpy as np
import pytest

from conftest import model_from, run_text
from rattle.blocks.vehicle import axle_loads
from rattle.core.graph import build_graph

M, JW, R, T = 1250.0, 2.2, 0.3, 300.0
L_A, L_B, H, G = 1.05, 1.55, 0.55, 9.81

WHEEL = f"  wheel: {{type: inertia, J: {JW}}}\n"
CAR = f"  car: {{type: mass, m: {M}}}\n"
REST = f"""\
  roll: {{type: rolling, r: {R}, connect: {{wheel: wheel, body: car}}}}
  veh: {{type: vehicle, C_D: 0, m: {M}, L_a: {L_A}, L_b: {L_B}, H: {H}, g: {G},
        connect: {{body: car}}}}
  drive: {{type: torque_source, torque: $T, connect: {{flange: wheel}}}}
initial: {{car: {{v: 5.0}}, veh: {{v_f: 5.0}}}}
scenario: {{t_end: 2.0, sample_rate: 100}}
solver: {{rtol: 1e-10}}
record: [car.v, wheel.omega, veh.load_front, veh.load_rear, veh.acceleration]
"""


def text(first, second, rest=REST):
    return (f"rattle: 1\nname: merged\nparameters: {{T: {T}}}\nblocks:\n" + first + second
            + rest)


def test_merged_dof_kind_inertia_and_motion_do_not_depend_on_file_order():
    """Wheel before car and car before wheel: the same DOF, translational, named car, with
    inertia m + J / r^2 in kg (rel 1e-15), states car.x and car.v; the same motion (rel
    1e-12), which is the closed form v = v0 + (T / r) t / (m + J / r^2) (the drag is off)."""
    runs = []
    for first, second in ((WHEEL, CAR), (CAR, WHEEL)):
        model = model_from(text(first, second))
        (dof,) = build_graph(model).free_dofs
        assert dof.kind == "translational"
        assert dof.name == "car"
        assert dof.ratios == {"car": 1.0, "wheel": pytest.approx(1.0 / R, rel=1e-15)}
        assert dof.inertia == pytest.approx(M + JW / R ** 2, rel=1e-15)
        res = run_text(text(first, second))
        assert "car.x" in res.states and "car.v" in res.states
        runs.append(res)
    a, b = runs
    for name in ("car.v", "wheel.omega"):
        np.testing.assert_allclose(a.signals[name], b.signals[name], rtol=1e-12)
    v = 5.0 + T / R * a.time / (M + JW / R ** 2)
    np.testing.assert_allclose(a.signals["car.v"], v, rtol=1e-12)
    np.testing.assert_allclose(a.signals["wheel.omega"], v / R, rtol=1e-12)


def test_two_translational_bodies_keep_the_first_in_file_order():
    """Only the kind decides: rotational bodies in front of two rigidly joined masses do
    not change which mass is the reference (the first in file order)."""
    # two masses joined through one wheel rolling on both (no translational rigid block)
    rest = REST.replace("  drive:", "  trailer: {type: mass, m: 250}\n"
                        "  roll2: {type: rolling, r: 0.3, connect: {wheel: wheel, body: "
                        "trailer}}\n  drive:")
    model = model_from(text(WHEEL, CAR, rest))
    (dof,) = build_graph(model).free_dofs
    assert dof.kind == "translational" and dof.name == "car"
    assert dof.ratios["trailer"] == pytest.approx(1.0, rel=1e-15)
    assert dof.inertia == pytest.approx(M + 250.0 + JW / R ** 2, rel=1e-15)


def test_axle_loads_do_not_count_a_merged_wheel_as_weight():
    """At rest (no torque), the car with a wheel merged into its DOF and the car alone have
    the same static axle loads m g L_b / (L_a + L_b), m g L_a / (L_a + L_b) with the
    vehicle's own m (rel 1e-15), not (m + J / r^2) g ... (+1.8 % here). Driven, the loads
    follow eq. 27-28 with the vehicle's m and the lagged acceleration (rel 1e-13), while the
    acceleration itself comes from the whole inertia m + J / r^2."""
    wb = L_A + L_B
    rest = REST.replace("initial: {car: {v: 5.0}, veh: {v_f: 5.0}}", "")
    merged = run_text(text(WHEEL, CAR, rest), ["T=0"])
    alone = run_text(text("", CAR, rest.replace(
        "  roll: {type: rolling, r: 0.3, connect: {wheel: wheel, body: car}}\n", "").replace(
        "  drive: {type: torque_source, torque: $T, connect: {flange: wheel}}\n",
        "  drive: {type: force_source, force: 0, connect: {body: car}}\n").replace(
        ", wheel.omega", "")), ["T=0"])
    for res in (merged, alone):
        np.testing.assert_allclose(res.signals["veh.load_front"], M * G * L_B / wb,
                                   rtol=1e-15)
        np.testing.assert_allclose(res.signals["veh.load_rear"], M * G * L_A / wb, rtol=1e-15)
    driven = run_text(text(WHEEL, CAR))
    sig = driven.signals
    f, r = axle_loads(M, G, 0.0, sig["veh.acceleration"], L_A, L_B, H)
    np.testing.assert_allclose(sig["veh.load_front"], f, rtol=1e-13)
    np.testing.assert_allclose(sig["veh.load_rear"], r, rtol=1e-13)
    np.testing.assert_allclose(sig["veh.load_front"] + sig["veh.load_rear"], M * G, rtol=1e-14)
    assert sig["veh.acceleration"][-1] == pytest.approx(T / R / (M + JW / R ** 2), rel=1e-7)


def test_vehicle_without_m_weighs_the_translational_mass_of_its_dof():
    """Without m the vehicle weighs the mass of the translational bodies of its body's DOF
    (port_mass): the car's M, not M + J / r^2 with a merged wheel (which would be +1.96 %)."""
    rest = REST.replace(f"m: {M}, L_a", "L_a").replace(
        "initial: {car: {v: 5.0}, veh: {v_f: 5.0}}", "")
    assert f"m: {M}, L_a" in REST
    res = run_text(text(WHEEL, CAR, rest), ["T=0"])
    np.testing.assert_allclose(res.signals["veh.load_front"], M * G * L_B / (L_A + L_B),
                               rtol=1e-15)
    np.testing.assert_allclose(res.signals["veh.load_rear"], M * G * L_A / (L_A + L_B),
                               rtol=1e-15)
