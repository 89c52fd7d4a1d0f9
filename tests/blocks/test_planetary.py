"""Oracles of the planetary set (blocks/planetary.py): Willis' kinematics through the
elastic planet meshes against the rigid closed form and the ideal_planetary constraint, the
steady torque split 1 : i0 : -(1 + i0), the energy ledger, the steady spread of initial
speeds, the contact records of unloaded (rattling) planet meshes and the linear modes."""
import numpy as np
import pytest

from conftest import model_from, run_text
from rattle.core.system import pair_masses

R_S, R_P, R_R = 0.020, 0.015, 0.050  # base radii (m): R_r = R_s + 2 R_p
I0 = R_R / R_S  # 2.5
J = {"sun": 2e-4, "ring": 6e-3, "carrier": 4e-3, "p1": 5e-5, "p2": 5e-5}
T_SUN = 10.0

# the sun, ring and carrier free, each of ring and carrier on a spring-damper mount
FREE = f"""
rattle: 1
name: planetary
parameters: {{b: 0, k_mount: 2e4, c_mount: 20, T1: 0}}
blocks:
  housing: {{type: ground}}
  sun: {{type: inertia, J: {J['sun']}}}
  ring: {{type: inertia, J: {J['ring']}}}
  carrier: {{type: inertia, J: {J['carrier']}}}
  p1: {{type: inertia, J: {J['p1']}}}
  p2: {{type: inertia, J: {J['p2']}}}
  sm1: {{type: planet_mesh, member: sun, connect: {{gear: sun, planet: p1, carrier: carrier}},
        base_radius_gear: {R_S}, base_radius_planet: {R_P}, k: 2e8, c: 500, backlash: $b}}
  rm1: {{type: planet_mesh, member: ring, connect: {{gear: ring, planet: p1, carrier: carrier}},
        base_radius_gear: {R_R}, base_radius_planet: {R_P}, k: 2e8, c: 500, backlash: $b}}
  sm2: {{type: planet_mesh, member: sun, connect: {{gear: sun, planet: p2, carrier: carrier}},
        base_radius_gear: {R_S}, base_radius_planet: {R_P}, k: 2e8, c: 500, backlash: $b}}
  rm2: {{type: planet_mesh, member: ring, connect: {{gear: ring, planet: p2, carrier: carrier}},
        base_radius_gear: {R_R}, base_radius_planet: {R_P}, k: 2e8, c: 500, backlash: $b}}
  ring_mount: {{type: spring_damper, connect: {{a: ring, b: housing}}, k: $k_mount, c: $c_mount}}
  carrier_mount: {{type: spring_damper, connect: {{a: carrier, b: housing}}, k: $k_mount,
                  c: $c_mount}}
  drive: {{type: harmonic_torque, connect: {{flange: sun}}, mean: {T_SUN}, amplitudes: [$T1],
          by: time, frequency: 60}}
scenario: {{t_end: 0.06, sample_rate: 5000}}
solver: {{rtol: 1e-9, ledger_error: in_norm}}
"""

# the ring held (the housing), one planet: the elastic set and the ideal one
HELD_ELASTIC = f"""
rattle: 1
name: planetary_held
blocks:
  housing: {{type: ground}}
  sun: {{type: inertia, J: {J['sun']}}}
  carrier: {{type: inertia, J: {J['carrier']}}}
  p1: {{type: inertia, J: {J['p1']}}}
  sm1: {{type: planet_mesh, member: sun, connect: {{gear: sun, planet: p1, carrier: carrier}},
        base_radius_gear: {R_S}, base_radius_planet: {R_P}, k: 2e8, c: 500}}
  rm1: {{type: planet_mesh, member: ring, connect: {{gear: housing, planet: p1,
        carrier: carrier}}, base_radius_gear: {R_R}, base_radius_planet: {R_P}, k: 2e8, c: 500}}
  drive: {{type: torque_source, connect: {{flange: sun}}, torque: {T_SUN}}}
initial: {{steady: {{body: sun, omega: 100}}}}
scenario: {{t_end: 0.05, sample_rate: 1000}}
solver: {{rtol: 1e-9}}
"""

HELD_IDEAL = f"""
rattle: 1
name: planetary_ideal
blocks:
  sun: {{type: inertia, J: {J['sun']}}}
  carrier: {{type: inertia, J: {J['carrier']}}}
  p1: {{type: inertia, J: {J['p1']}}}
  set: {{type: ideal_planetary, i0: {I0}, held: ring, connect: {{a: sun, b: carrier}}}}
  planet: {{type: gear_ratio, ratio: RATIO_SP, connect: {{a: sun, b: p1}}}}
  drive: {{type: torque_source, connect: {{flange: sun}}, torque: {T_SUN}}}
initial: {{steady: {{body: sun, omega: 100}}}}
scenario: {{t_end: 0.05, sample_rate: 1000}}
"""


def willis_matrix():
    """Body speeds (sun, ring, carrier, planet) from (omega_s, omega_r), rigid kinematics:
    omega_c = (omega_s + i0 omega_r) / (1 + i0), omega_p - omega_c = -(R_s/R_p)(omega_s - omega_c)."""
    c = np.array([1.0, I0]) / (1.0 + I0)
    s = np.array([1.0, 0.0])
    r = np.array([0.0, 1.0])
    p = c - R_S / R_P * (s - c)
    return np.array([s, r, c, p])


def planet_ratio_held():
    """omega_p / omega_s with the ring held."""
    return willis_matrix()[3, 0]


def test_speed_relation_spreads_steady_speeds():
    """initial.steady through the planet meshes (three ports each): Willis' speeds."""
    from rattle.core.graph import build_graph
    from rattle.core.system import build_layout, initial_state

    lay = build_layout(build_graph(model_from(HELD_ELASTIC)))
    y = initial_state(lay)
    om = {b: lay.body_ratio[lay.body_index[b]] * y[lay.ndof + lay.body_dof[lay.body_index[b]]]
          for b in ("sun", "carrier", "p1")}
    assert om["sun"] == 100.0
    assert om["carrier"] == pytest.approx(100.0 / (1 + I0), rel=1e-12)
    assert om["p1"] == pytest.approx(100.0 * planet_ratio_held(), rel=1e-12)


def test_rigid_and_elastic_held_ring_agree_with_willis():
    """Ring held, torque on the sun: the ideal set (ideal_planetary + the planet on a
    gear_ratio) is the closed form exactly; the stiff elastic set follows it, its Willis
    residual and its speeds within its vibration about the rigid motion."""
    rp = planet_ratio_held()
    J_eff = J["sun"] + J["carrier"] / (1 + I0) ** 2 + J["p1"] * rp ** 2
    ideal = run_text(HELD_IDEAL.replace("RATIO_SP", repr(float(1.0 / rp))))
    t = ideal.time
    w_s = 100.0 + T_SUN * t / J_eff
    s = ideal.signals
    assert np.allclose(s["sun.omega"], w_s, rtol=1e-9)
    assert np.allclose(s["carrier.omega"], w_s / (1 + I0), rtol=1e-9)
    el = run_text(HELD_ELASTIC)
    e = el.signals
    # the mesh vibration of the torque step decays by e every ~2 ms: 1e-8 of the speed
    # after 35 ms (6e-5 after 10 ms, 1e-10 after 45 ms)
    late = el.time >= 0.035
    assert np.allclose(e["sun.omega"][late], w_s[late], rtol=3e-8, atol=0)  # measured 3.8e-9
    residual = e["sun.omega"] - (1 + I0) * e["carrier.omega"]  # omega_r = 0
    assert np.max(np.abs(residual[late])) < 1e-7 * np.max(e["sun.omega"])
    rel = (e["p1.omega"] - e["carrier.omega"]) + R_S / R_P * (e["sun.omega"] - e["carrier.omega"])
    assert np.max(np.abs(rel[late])) < 1e-7 * np.max(e["sun.omega"])
    # the mesh forces carry the sun's torque: F R_s = T_s, and the planet's balance F_r = F_s
    assert np.allclose(e["sm1.force"][late] * R_S, T_SUN * (1 - J["sun"] / J_eff), rtol=1e-5)


def test_free_set_follows_two_dof_willis_closed_form():
    """Sun, ring, carrier all free (no mounts): two rigid-body DOFs; the elastic set's
    speeds follow M^-1 Q t of the rigid 2-DOF model, M = W^T diag(J) W (Willis' W)."""
    res = run_text(FREE, overrides=["k_mount=0", "c_mount=0"])
    W = willis_matrix()
    Jd = np.diag([J["sun"], J["ring"], J["carrier"], J["p1"]])
    M = W.T @ Jd @ W + J["p2"] * np.outer(W[3], W[3])
    acc = np.linalg.solve(M, W.T @ np.array([T_SUN, 0.0, 0.0, 0.0]))
    speeds = W @ acc  # sun, ring, carrier, planet accelerations
    s = res.signals
    late = res.time > 0.02
    t = res.time[late]
    for name, a in zip(("sun", "ring", "carrier", "p1"), speeds):
        assert np.allclose(s[f"{name}.omega"][late], a * t, rtol=1e-8,
                           atol=1e-8 * abs(speeds[0]) * t[-1]), name
    willis = s["sun.omega"] + I0 * s["ring.omega"] - (1 + I0) * s["carrier.omega"]
    assert np.max(np.abs(willis[late])) < 1e-6 * np.max(np.abs(s["sun.omega"]))


def test_static_torque_split_and_energy_ledger():
    """Ring and carrier on mounts, a constant sun torque: at rest the housing's torques on
    ring and carrier are i0 T_s and -(1 + i0) T_s, each mesh carries T_s / (n R_s); the
    energy ledger closes."""
    res = run_text(FREE)
    s = res.signals
    T_r = -s["ring_mount.torque"][-1]  # the mount's torque on the ring
    T_c = -s["carrier_mount.torque"][-1]
    assert T_r == pytest.approx(I0 * T_SUN, rel=1e-8)  # measured 2.5e-10
    assert T_c == pytest.approx(-(1 + I0) * T_SUN, rel=1e-8)
    for m in ("sm1", "rm1", "sm2", "rm2"):  # measured 2.6e-9: the mounts' last settling
        assert s[f"{m}.force"][-1] == pytest.approx(T_SUN / (2 * R_S), rel=3e-8)
    _ledger_closes(res)


def _ledger_closes(res, tol=1e-7):
    s = res.signals
    bal = s["system.kinetic_energy"] + s["system.stored_energy"] + s["system.dissipated"] \
        - s["system.work_in"]
    scale = max(np.max(np.abs(s["system.work_in"])), np.max(s["system.stored_energy"]))
    assert scale > 0.0
    assert np.max(np.abs(bal - bal[0])) < tol * scale
    assert np.all(np.diff(s["system.dissipated"]) >= -1e-12 * scale)


def test_unloaded_planet_meshes_rattle_with_contact_records():
    """No mean torque, a 60 Hz alternating sun torque of 2 N m: the planets fly through
    their backlash and hit both flanks; every entry is recorded with its flank and the
    m_eq of the three bodies, 1 / (R_g^2 / J_g + R_p^2 / J_p + a^2 / J_c); the ledger
    closes through the impacts, converging with the tolerance (drift 5e-5 of the work at
    rtol 1e-9, 1.3e-5 at 1e-10, 2e-6 at 1e-11: the integration's, not the law's)."""
    res = run_text(FREE, overrides=["b=0.05 mm", "T1=2", "drive.mean=0", "solver.rtol=1e-11"])
    for m in ("sm1", "rm2"):
        ev = res.events[m]
        flanks = set(np.asarray(ev["flank"]).tolist())
        assert flanks == {1.0, -1.0}, m
        assert np.sum(np.isfinite(ev["velocity"])) >= 6
        c = np.asarray(res.signals[f"{m}.contact"])
        assert np.any(c == 0.0) and np.any(c == 1.0) and np.any(c == -1.0)
    masses = pair_masses(res.layout)
    Rg = {"sm1": R_S, "rm2": R_R}
    for m, Jg in (("sm1", J["sun"]), ("rm2", J["ring"])):
        want = 1.0 / (Rg[m] ** 2 / Jg + R_P ** 2 / J["p1"] + (R_S + R_P) ** 2 / J["carrier"])
        assert masses[m] == pytest.approx(want, rel=1e-12)
    _ledger_closes(res, tol=5e-6)


def test_modes_of_the_planetary_set():
    """rattle modes on the mounted set (no backlash, the meshes linear): the natural
    frequencies are those of K = sum_m k g_m g_m^T + the mounts, M = diag(J), g_m = dX_m /
    dtheta; the strain energy is shared among the meshes and mounts."""
    from rattle.post.modes import analyse

    model = model_from(FREE, overrides=["c_mount=0", "sm1.c=0", "sm2.c=0", "rm1.c=0",
                                        "rm2.c=0"])
    res = analyse(model)
    order = ["sun", "ring", "carrier", "p1", "p2"]
    ix = {b: i for i, b in enumerate(order)}
    K = np.zeros((5, 5))
    a = R_S + R_P
    for p in ("p1", "p2"):
        for g in (np.array([R_S, 0, -a, R_P, 0]), np.array([0, R_R, -a, -R_P, 0])):
            g = g.copy()
            if p == "p2":
                g[4], g[3] = g[3], 0.0
            K += 2e8 * np.outer(g, g)
    K[ix["ring"], ix["ring"]] += 2e4
    K[ix["carrier"], ix["carrier"]] += 2e4
    M = np.diag([J[b] for b in order])
    w2 = np.linalg.eigvals(np.linalg.solve(M, K)).real
    f = np.sort(np.sqrt(np.abs(w2))) / (2 * np.pi)
    f = f[f > 1.0]
    assert len(res.f_n) == len(f)
    assert np.allclose(np.sort(res.f_n), f, rtol=1e-6)
    assert {"sm1", "rm1", "ring_mount"} <= set(res.strain_blocks)


def test_modes_place_the_sun_mesh_and_report_the_held_ring_mesh():
    """Contact placement with backlash (ring held, the sun the steady body): the sun mesh is
    closed on its drive flank by turning planet and carrier; the ring mesh cannot be closed
    kinematically (the ring is the housing: turned through the closed sun mesh, the planet
    and carrier keep its X) and is reported as left where it was."""
    from rattle.post.modes import analyse

    res = analyse(model_from(HELD_ELASTIC.replace("k: 2e8, c: 500}",
                                                  "k: 2e8, c: 500, backlash: 5e-5}")))
    assert res.contacts["sm1"] == "closed (drive flank)"
    assert res.placement.in_loop == ["rm1"]
    assert "rm1" in res.placement.describe()


@pytest.mark.parametrize("held, ratio", [("ring", 1 / (1 + I0)), ("sun", I0 / (1 + I0)),
                                         ("carrier", -1 / I0)])
def test_ideal_planetary_merges_with_willis_ratio(held, ratio):
    """Each held member: omega_b / omega_a from Willis' equation with that member at rest
    (held carrier: a fixed-axis gear of ratio -i0), and the reflected inertia of the DOF."""
    from rattle.core.graph import build_graph

    sg = build_graph(model_from(f"""
        rattle: 1
        blocks:
          a: {{type: inertia, J: 0.2}}
          b: {{type: inertia, J: 0.3}}
          set: {{type: ideal_planetary, i0: {I0}, held: {held}, connect: {{a: a, b: b}}}}
          drive: {{type: torque_source, connect: {{flange: a}}, torque: 1}}
        """))
    (dof,) = sg.free_dofs
    assert dof.ratios["b"] / dof.ratios["a"] == pytest.approx(ratio, rel=1e-15)
    assert dof.inertia == pytest.approx(0.2 + 0.3 * ratio ** 2, rel=1e-15)
