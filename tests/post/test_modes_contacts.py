"""rattle modes / campbell with the contacts placed (loaded mesh closed on its drive flank,
idle gear locked or free) against eig(K, J) of the hand-built chain, and the general modal
strain energy (second difference of every block's stored energy) against 1/2 k |dtheta|^2."""
import math
import textwrap

import numpy as np
import pytest

from conftest import model_from
from rattle.post.campbell import campbell
from rattle.post.modes import analyse, modal_strain, table

# b1 -s1- b2 =m1 (loaded)= b3 -s2- b4, and b2 =m2= idler (the idle gear, a braking drag)
J = {"b1": 0.2, "b2": 0.01, "b3": 0.05, "b4": 0.5, "idler": 6.5e-4}  # kg m^2
K1, K2 = 3.0e3, 8.0e3  # N m/rad
R1A, R1B, KM1 = 0.02, 0.05, 2.0e8  # m, m, N/m
R2A, R2B, KM2 = 0.03, 0.04, 1.5e8
T_D = 0.08  # N m, the idle gear's drag
GEARBOX = f"""
rattle: 1
name: gearbox
blocks:
  b1: {{type: inertia, J: {J['b1']!r}}}
  b2: {{type: inertia, J: {J['b2']!r}}}
  b3: {{type: inertia, J: {J['b3']!r}}}
  b4: {{type: inertia, J: {J['b4']!r}}}
  idler: {{type: inertia, J: {J['idler']!r}}}
  engine: {{type: engine, connect: {{flange: b1}}, torque: 10.0, amplitudes: [0.0], orders: [2]}}
  s1: {{type: spring_damper, k: {K1!r}, c: 0.0, connect: {{a: b1, b: b2}}}}
  m1: {{type: gear_mesh, connect: {{a: b2, b: b3}}, base_radius_a: {R1A!r},
       base_radius_b: {R1B!r}, k: {KM1!r}, c: 0.0, backlash: 0.1 mm}}
  s2: {{type: spring_damper, k: {K2!r}, c: 0.0, connect: {{a: b3, b: b4}}}}
  m2: {{type: gear_mesh, connect: {{a: b2, b: idler}}, base_radius_a: {R2A!r},
       base_radius_b: {R2B!r}, k: {KM2!r}, c: 0.0, backlash: 0.1 mm}}
  drag: {{type: torque_source, torque: {-T_D!r}, connect: {{flange: idler}}}}
initial:
  steady: {{body: b1, omega: 1000 rpm}}
scenario: {{t_end: 0.1}}
"""
DOFS = ["b1", "b2", "b3", "b4", "idler"]


def coupling(n, i, j, ri, rj, k):
    """Stiffness matrix of k (ri q_i - rj q_j)^2 / 2 on n DOFs."""
    K = np.zeros((n, n))
    g = np.zeros(n)
    g[i], g[j] = ri, -rj
    return k * np.outer(g, g)


def stiffness(idle_locked):
    n = len(DOFS)
    ix = DOFS.index
    K = (coupling(n, ix("b1"), ix("b2"), 1, 1, K1) + coupling(n, ix("b3"), ix("b4"), 1, 1, K2)
         + coupling(n, ix("b2"), ix("b3"), R1A, R1B, KM1))
    if idle_locked:
        K += coupling(n, ix("b2"), ix("idler"), R2A, R2B, KM2)
    return K


def chain_frequencies(K):
    """Nonzero natural frequencies (Hz) of eig(K, J), ascending, and the count of zeros."""
    M = np.diag([J[d] for d in DOFS])
    w2 = np.sort(np.linalg.eigvals(np.linalg.solve(M, K)).real)
    zero = w2 < 1e-9 * w2.max()
    return np.sqrt(w2[~zero]) / (2 * math.pi), int(zero.sum())


def closed_form_strain(res):
    """(mode, block) 1/2 k |R_a q_a - R_b q_b|^2 of the springs and meshes (J)."""
    q = {d: res.shapes[:, res.dof_names.index(d)] for d in DOFS}
    terms = {"s1": (K1, q["b1"] - q["b2"]), "s2": (K2, q["b3"] - q["b4"]),
             "m1": (KM1, R1A * q["b2"] - R1B * q["b3"]),
             "m2": (KM2, R2A * q["b2"] - R2B * q["idler"])}
    return {b: 0.5 * k * np.abs(x) ** 2 for b, (k, x) in terms.items()}


@pytest.fixture(scope="module")
def locked():
    return analyse(model_from(GEARBOX))


def test_locked_idle_gear_gives_the_chain_with_both_meshes(locked):
    ref, zeros = chain_frequencies(stiffness(idle_locked=True))
    assert zeros == 1  # the driveline's rigid-body mode
    assert locked.dof_names == DOFS
    np.testing.assert_allclose(locked.f_n, ref, rtol=1e-9)
    assert len(locked.rigid) == 2  # its double zero
    assert locked.contacts == {"m1": "closed (drive flank)", "m2": "closed (drive flank)"}
    assert locked.placement.driving_body == "b1" and locked.placement.drags == [T_D]
    assert "loaded meshes closed on the drive flank" in table(locked)


def test_free_idle_gear_has_a_zero_mode_and_the_chain_without_its_mesh():
    res = analyse(model_from(GEARBOX), idle="free")
    ref, zeros = chain_frequencies(stiffness(idle_locked=False))
    assert zeros == 2  # the driveline and the idle gear
    np.testing.assert_allclose(res.f_n, ref, rtol=1e-9)
    assert len(res.rigid) == 4
    assert res.contacts == {"m1": "closed (drive flank)", "m2": "open (gap)"}
    assert "m2" not in res.strain_blocks  # an open mesh stores nothing
    # the locked chain's frequencies differ: the oracle separates the two cases
    assert not np.allclose(chain_frequencies(stiffness(True))[0][:3], ref, rtol=1e-3)


def test_general_strain_energy_reproduces_the_closed_forms(locked):
    ref = closed_form_strain(locked)
    assert sorted(locked.strain_blocks) == ["m1", "m2", "s1", "s2"]
    total = locked.strain_energy.sum(axis=1)
    for b, e in ref.items():
        got = locked.strain_energy[:, locked.strain_blocks.index(b)]
        np.testing.assert_allclose(got, e, rtol=1e-9)  # 7e-11 reached
        np.testing.assert_allclose(got / total, e / sum(ref.values()), atol=1e-9)
    np.testing.assert_allclose(locked.strain.sum(axis=1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(locked.kinetic.sum(axis=1), 1.0, rtol=1e-12)
    # undamped: the strain energy equals the peak kinetic energy 1/2 w^2 sum J |q|^2
    Jv = np.array([J[d] for d in DOFS])
    kinetic = 0.5 * (2 * math.pi * locked.f_n) ** 2 * (Jv * np.abs(locked.shapes) ** 2).sum(1)
    np.testing.assert_allclose(total, kinetic, rtol=1e-8)


DAMPER = """
rattle: 1
name: damper_chain
blocks:
  fly: {type: inertia, J: 0.12}
  hub: {type: inertia, J: 2.5e-3}
  out: {type: inertia, J: 0.05}
  damper: {type: clutch_damper, connect: {a: fly, b: hub}, drive_stages: [[10 deg, 900, 5.0]],
           hysteresis: elastoplastic, z_max: 1.0e-3}
  shaft: {type: spring_damper, k: 2.0e4, c: 0.0, connect: {a: hub, b: out}}
scenario: {t_end: 0.1}
"""
K_H = 5.0 / 1.0e-3  # N m/rad: the sticking bristle, max T_h / z_max


def test_internal_state_energy_of_a_clutch_damper():
    """At rest the elasto-plastic friction sticks: its bristle z follows the twist and adds
    k_h to the stage stiffness. Its stored energy 1/2 k phi^2 + 1/2 k_h z^2 then has the
    quadratic part 1/2 (k + k_h) |phi|^2 per mode, and the modes are eig(K, J) of the chain
    with k + k_h: the bristle state counts in the strain energy."""
    res = analyse(model_from(DAMPER))
    Jv = np.array([0.12, 2.5e-3, 0.05])
    k_d = 900.0 + K_H
    K = coupling(3, 0, 1, 1, 1, k_d) + coupling(3, 1, 2, 1, 1, 2.0e4)
    w2 = np.sort(np.linalg.eigvals(np.linalg.solve(np.diag(Jv), K)).real)[1:]
    # 1e-6, not 1e-9: the damper evaluates its coast-side torque from the outer knee
    # (157 N m), which costs its 1.5e-11 rad Jacobian step 2e-7 of the stage stiffness
    np.testing.assert_allclose(res.f_n, np.sqrt(w2) / (2 * math.pi), rtol=1e-6)
    q = res.vectors
    z = q[:, res.state_names.index("damper.z")]
    np.testing.assert_allclose(z, q[:, 0] - q[:, 1], rtol=1e-9)  # the bristle sticks
    e_damper = 0.5 * 900.0 * np.abs(q[:, 0] - q[:, 1]) ** 2 + 0.5 * K_H * np.abs(z) ** 2
    e_shaft = 0.5 * 2.0e4 * np.abs(q[:, 1] - q[:, 2]) ** 2
    assert res.strain_blocks == ["damper", "shaft"]
    np.testing.assert_allclose(res.strain_energy[:, 0], e_damper, rtol=1e-8)
    np.testing.assert_allclose(res.strain_energy[:, 1], e_shaft, rtol=1e-8)
    np.testing.assert_allclose(res.strain.sum(axis=1), 1.0, rtol=1e-12)


@pytest.mark.parametrize("text", [GEARBOX, DAMPER], ids=["gearbox", "damper"])
def test_strain_energy_does_not_depend_on_the_perturbation(text):
    """Against the default eps (1e-2 of the state scales): a decade below and above it. The
    gearbox's meshes move by their own amplitude (0.1 of their contact depth); the damper's
    coast-side energy, read from its outer knee (13.7 J), rounds to about 2e-15 J: 2e-7 of
    the modal energy at eps = 1e-3, 3e-10 at the default (2e-3 at 1e-5: the test can fail)."""
    from rattle.core.codegen import compile_system
    from rattle.core.run import prepare

    res = analyse(model_from(text))
    _, mod = prepare(res.model)
    compile_system(mod)
    scale = res.strain_energy.sum(axis=1, keepdims=True)
    for eps in (1e-3, 1e-1):
        names, E = modal_strain(res.layout, mod, 0.0, res.y0, res.vectors, eps)
        assert names == res.strain_blocks
        assert np.max(np.abs(E - res.strain_energy) / scale) < 1e-6, eps


def test_contacts_placed_at_standstill():
    """At rest the loaded mesh m1 is still closed by turning b3 and b4 by the ratio of m1
    (the blocks' speed ratios, not the speeds, which are 0): the modes are those at speed,
    and a Campbell grid may start at 0 rpm."""
    res = analyse(model_from(GEARBOX), at=0.0)
    ref, _ = chain_frequencies(stiffness(idle_locked=True))
    np.testing.assert_allclose(res.f_n, ref, rtol=1e-9)
    assert res.contacts == {"m1": "closed (drive flank)", "m2": "closed (drive flank)"}
    assert res.speed == ("b1", 0.0)
    cb = campbell(model_from(GEARBOX), np.array([0.0, 100.0]), orders=[2])
    np.testing.assert_allclose(cb.f_n, np.tile(ref, (2, 1)), rtol=1e-9)


VARYING = GEARBOX.replace("base_radius_b: {R1B!r}, k: {KM1!r}, c: 0.0, backlash: 0.1 mm}}".format(
    R1B=R1B, KM1=KM1), f"base_radius_b: {R1B!r}, k: {KM1!r}, c: 0.0, backlash: 0.1 mm,\n"
    "       teeth_a: 23, stiffness_harmonics: [0.3, 0.1], stiffness_phases: [0.2, 0.0],\n"
    "       te_amplitude: 5 um, te_phase: 0.4}")


def test_modes_of_a_time_varying_mesh_are_those_of_its_mean_stiffness(locked, monkeypatch):
    """Stiffness harmonics and a TE on m1: rattle modes linearises with them off (the mean
    k_m, no TE), so the modes are the constant mesh's; with them on, the Jacobian would see
    k(theta_a) at the operating angle and the TE would shift the contact (a mode is lost)."""
    assert "stiffness_harmonics" in VARYING
    res = analyse(model_from(VARYING))
    np.testing.assert_allclose(res.f_n, locked.f_n, rtol=1e-9)
    np.testing.assert_allclose(res.zeta, locked.zeta, rtol=1e-9, atol=1e-12)
    assert res.contacts == locked.contacts
    import rattle.post.modes as modes

    monkeypatch.setattr(modes, "linear_model", lambda model, engines=(): model)
    raw = analyse(model_from(VARYING))
    assert raw.f_n.shape != locked.f_n.shape or np.max(np.abs(raw.f_n / locked.f_n - 1)) > 1e-3


def test_campbell_places_the_contacts_at_every_speed():
    omega = np.array([800.0, 2500.0]) * math.pi / 30
    lock = campbell(model_from(GEARBOX), omega, orders=[2])
    free = campbell(model_from(GEARBOX), omega, orders=[2], idle="free")
    for res, idle in ((lock, True), (free, False)):
        ref, _ = chain_frequencies(stiffness(idle))
        np.testing.assert_allclose(res.f_n, np.tile(ref, (2, 1)), rtol=1e-9)
    assert lock.contacts["m2"] == "closed (drive flank)" and free.contacts["m2"] == "open (gap)"


def test_cli_idle_option(tmp_path, capsys):
    from rattle.cli import main

    path = tmp_path / "gearbox.yaml"
    path.write_text(textwrap.dedent(GEARBOX))
    assert main(["modes", str(path), "--idle", "free"]) == 0
    out = capsys.readouterr().out
    assert "idle gears free, mid-gap: idler" in out and "m2                 open (gap)" in out
    for cmd in (["modes", str(path)], ["campbell", str(path), "--speed", "1000rpm..2000rpm"]):
        assert main([*cmd, "--idle", "loose"]) == 2  # argparse's refusal, returned
        err = capsys.readouterr().err
        assert "--idle" in err and "invalid choice" in err and "Traceback" not in err


def test_reference_closes_every_mesh_and_frees_one_rigid_mode_per_idle_gear():
    """The reference at 2000 rpm: locked, all six meshes closed; free, the four idle gears'
    meshes open, each idle gear's angle a zero eigenvalue (its speed is damped by its drag)."""
    from pathlib import Path

    import rattle
    from rattle.core.model import load_model

    def ref():
        return load_model(path=str(Path(rattle.__file__).parent / "models" / "reference.yaml"),
                          max_samples=None)

    at = 2000 * math.pi / 30
    lock, free = analyse(ref(), at=at), analyse(ref(), at=at, idle="free")
    assert all(s.startswith("closed") for s in lock.contacts.values()), lock.contacts
    idle = [g.mesh for g in free.placement.idle_gears]
    assert idle == ["mesh2", "mesh3", "mesh4", "mesh5"]
    assert all(free.contacts[m] == "open (gap)" for m in idle)
    assert len(free.rigid) - len(lock.rigid) == len(idle)
    np.testing.assert_allclose(lock.strain.sum(axis=1), 1.0, rtol=1e-9)
    # the clutch damper and the tyres' bristles now count (before: springs and meshes only)
    assert {"clutch", "tire_front", "tire_rear"} <= set(lock.strain_blocks)
