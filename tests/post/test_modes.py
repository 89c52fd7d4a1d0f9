"""rattle modes: the linearised model against closed forms, numpy eig of M^-1 K and a run."""
import math
import textwrap

import numpy as np
import pytest

from conftest import model_from, run_text
from rattle.post.modes import analyse, table


def chain(J, k, c=None, ground_k=None, extra=""):
    """YAML of a chain of inertias b1..bn joined by springs (optionally b1 to ground)."""
    c = c or [0.0] * len(k)
    lines = ["rattle: 1", "name: chain", "blocks:"]
    for i, j in enumerate(J):
        lines.append(f"  b{i + 1}: {{type: inertia, J: {j!r}}}")
    for i, (ki, ci) in enumerate(zip(k, c)):
        lines.append(f"  s{i + 1}: {{type: spring_damper, k: {ki!r}, c: {ci!r}, "
                     f"connect: {{a: b{i + 1}, b: b{i + 2}}}}}")
    if ground_k is not None:
        kg, cg = ground_k
        lines.append("  g: {type: ground}")
        lines.append(f"  s0: {{type: spring_damper, k: {kg!r}, c: {cg!r}, "
                     f"connect: {{a: b1, b: g}}}}")
    lines.append("scenario: {t_end: 1.0, sample_rate: 20000}")
    return "\n".join(lines) + "\n" + textwrap.dedent(extra)


def matrices(J, k, ground_k=None):
    n = len(J)
    K = np.zeros((n, n))
    for i, ki in enumerate(k):
        K[np.ix_([i, i + 1], [i, i + 1])] += ki * np.array([[1, -1], [-1, 1]])
    if ground_k is not None:
        K[0, 0] += ground_k
    return np.diag(J), K


def reference_frequencies(J, k, ground_k=None):
    """Natural frequencies (Hz) from numpy eig of M^-1 K, ascending."""
    M, K = matrices(J, k, ground_k)
    w2 = np.sort(np.linalg.eigvals(np.linalg.solve(M, K)).real)
    return np.sqrt(np.clip(w2, 0.0, None)) / (2 * np.pi)


def test_jacobian_of_a_linear_chain_is_k_c_j_at_a_moving_operating_point():
    """The step choice: at angles of radians and speeds of hundreds of rad/s the
    central-difference Jacobian still equals [[0, I], [-M^-1 K, -M^-1 C]]."""
    J, k, c = [0.2, 0.05, 0.11], [2.0e3, 5.0e3], [0.3, 0.7]
    extra = """
    initial:
      b1: {theta: 2.5, omega: 300.0}
      b2: {theta: 2.4, omega: 310.0}
      b3: {theta: 2.45, omega: 290.0}
    """
    res = analyse(model_from(chain(J, k, c, ground_k=(1.0e3, 0.2), extra=extra)))
    M, K = matrices(J, k, 1.0e3)
    _, C = matrices(J, c, 0.2)
    n = 3
    A_ref = np.block([[np.zeros((n, n)), np.eye(n)],
                      [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    assert res.A.shape == (2 * n, 2 * n)  # the ledger states are left out
    for rows, cols in ((slice(0, n), slice(0, n)), (slice(0, n), slice(n, 2 * n)),
                       (slice(n, 2 * n), slice(0, n)), (slice(n, 2 * n), slice(n, 2 * n))):
        ref = A_ref[rows, cols]
        scale = max(np.max(np.abs(ref)), 1.0)
        assert np.max(np.abs(res.A[rows, cols] - ref)) <= 1e-7 * scale
    # the documented step: sqrt(eps) max(|y|, scale)
    assert res.steps[0] == pytest.approx(math.sqrt(np.finfo(float).eps) * 2.5)
    assert res.steps[n] == pytest.approx(math.sqrt(np.finfo(float).eps) * 300.0)


@pytest.mark.parametrize("J, k, ground", [
    ([0.3, 0.02], [1.5e4], None),
    ([0.20, 0.05, 0.11], [2.0e3, 5.0e3], None),
    ([0.3, 0.02], [1.5e4], 4.0e3),
    ([0.20, 0.05, 0.11], [2.0e3, 5.0e3], 1.0e3),
])
def test_chain_frequencies_against_eig_of_m_inv_k(J, k, ground):
    res = analyse(model_from(chain(J, k, ground_k=None if ground is None else (ground, 0.0))))
    ref = reference_frequencies(J, k, ground)
    if ground is None:  # free-free: one rigid-body mode (a double zero eigenvalue)
        assert ref[0] < 1e-6
        ref = ref[1:]
        assert len(res.rigid) == 2
    else:
        assert len(res.rigid) == 0
    assert len(res.f_n) == len(ref)
    np.testing.assert_allclose(res.f_n, ref, rtol=1e-9)
    np.testing.assert_allclose(res.f_d, ref, rtol=1e-9)
    np.testing.assert_allclose(res.zeta, 0.0, atol=1e-9)
    np.testing.assert_allclose(res.kinetic.sum(axis=1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(res.strain.sum(axis=1), 1.0, rtol=1e-12)
    assert np.allclose(np.max(np.abs(res.shapes), axis=1), 1.0)


def test_two_inertia_closed_form_shape_and_energy():
    J1, J2, k = 0.3, 0.02, 1.5e4
    res = analyse(model_from(chain([J1, J2], [k])))
    w = math.sqrt(k * (J1 + J2) / (J1 * J2))
    assert res.f_n[0] == pytest.approx(w / (2 * np.pi), rel=1e-9)
    shape = res.shapes[0]
    # momentum: J1 q1 + J2 q2 = 0; the light inertia moves most
    assert shape[1] == pytest.approx(1.0)
    assert shape[0].real == pytest.approx(-J2 / J1, rel=1e-9)
    # kinetic fractions J_i q_i^2 / sum: J2 / (J1 + J2) on b1
    assert res.kinetic[0, 0] == pytest.approx(J2 / (J1 + J2), rel=1e-9)
    assert res.dominant_dof(0) == "b2"
    assert res.dominant_block(0) == "s1"


def test_damped_single_dof_damping_ratio():
    J, kg, c = 0.05, 2.0e4, 3.0
    res = analyse(model_from(chain([J], [], ground_k=(kg, c))))
    zeta = c / (2 * math.sqrt(kg * J))
    wn = math.sqrt(kg / J)
    assert res.zeta[0] == pytest.approx(zeta, rel=1e-9)
    assert res.f_n[0] == pytest.approx(wn / (2 * np.pi), rel=1e-9)
    assert res.f_d[0] == pytest.approx(wn * math.sqrt(1 - zeta**2) / (2 * np.pi), rel=1e-9)


def crossing_period(t, x):
    s = np.sign(x)
    idx = np.nonzero(s[:-1] * s[1:] < 0)[0]
    tc = t[idx] - x[idx] * (t[idx + 1] - t[idx]) / (x[idx + 1] - x[idx])
    return 2 * (tc[-1] - tc[0]) / (len(tc) - 1)


def test_simulated_free_vibration_has_the_damped_frequency():
    """A damped 2-DOF grounded chain started in its first mode's shape: the twist of its
    ground spring crosses zero at f_d (a single damped mode crosses every pi / w_d)."""
    J, k, kg, cg = [0.2, 0.05], [2.0e3], 1.0e3, 0.05
    text = chain(J, k, ground_k=(kg, cg))
    res = analyse(model_from(text))
    shape = res.shapes[0].real * 1e-3  # nearly real at this light damping
    text += "initial:\n" + "\n".join(f"  b{i + 1}: {{theta: {float(shape[i])!r}}}"
                                     for i in range(2)) + "\n"
    text += "solver: {rtol: 1e-10}\n"
    run = run_text(text.replace("t_end: 1.0", "t_end: 0.5"))
    T = crossing_period(run.time, run.signals["s0.twist"])
    assert 1.0 / T == pytest.approx(res.f_d[0], rel=1e-4)


GEARS = """
rattle: 1
name: gears
blocks:
  p: {{type: inertia, J: 2.0e-4}}
  w: {{type: inertia, J: 1.5e-3}}
  m: {{type: gear_mesh, base_radius_a: 0.02, base_radius_b: 0.05, k: 2.0e8, c: 0.0,
       backlash: {backlash}, connect: {{a: p, b: w}}}}
scenario: {{t_end: 0.1}}
"""


def test_geared_pair_in_contact_against_reflected_inertia():
    Jp, Jw, Ra, Rb, k = 2.0e-4, 1.5e-3, 0.02, 0.05, 2.0e8
    res = analyse(model_from(GEARS.format(backlash=0.0)))
    w = math.sqrt(k * (Ra**2 / Jp + Rb**2 / Jw))
    assert res.f_n[0] == pytest.approx(w / (2 * np.pi), rel=1e-9)
    assert len(res.f_n) == 1 and len(res.rigid) == 2
    assert res.contacts == {"m": "closed (no backlash)"}
    assert res.strain[0, 0] == pytest.approx(1.0)
    # J_p q_p'' = -F R_a, J_w q_w'' = F R_b: J_p q_p / R_a + J_w q_w / R_b = 0 in the mode
    q = res.shapes[0]
    assert Jp * q[0] / Ra == pytest.approx(-Jw * q[1] / Rb, rel=1e-9)


def test_backlash_gap_is_open_and_has_no_mode():
    res = analyse(model_from(GEARS.format(backlash="0.1 mm")))
    assert res.contacts == {"m": "open (gap)"}
    assert len(res.f_n) == 0 and len(res.rigid) == 4
    assert "open (gap)" in table(res)


STEADY = GEARS.format(backlash=0.0) + """
initial:
  steady: {body: p, omega: 1000 rpm}
"""


def test_at_sets_the_speed_of_the_steady_motion():
    res = analyse(model_from(STEADY), at=2000 * math.pi / 30)
    assert res.speed[1] == pytest.approx(2000 * math.pi / 30)
    assert res.y0[2] == pytest.approx(2000 * math.pi / 30)  # p.omega
    assert res.y0[3] == pytest.approx(2000 * math.pi / 30 * 0.02 / 0.05)  # w.omega
    assert "2000.0 rpm" in table(res)


def test_at_without_steady_is_bad_input():
    from rattle.core.errors import ModelError

    with pytest.raises(ModelError, match="initial.steady"):
        analyse(model_from(GEARS.format(backlash=0.0)), at=100.0)


def test_cli_modes_table_and_hdf5(tmp_path, capsys):
    h5py = pytest.importorskip("h5py")
    from rattle.cli import main

    path = tmp_path / "gears.yaml"
    path.write_text(textwrap.dedent(STEADY))
    out = tmp_path / "modes.h5"
    assert main(["modes", str(path), "--at", "1500rpm", "-o", str(out),
                 "--set", "m.k=1e8"]) == 0
    text = capsys.readouterr().out
    assert "1500.0 rpm" in text and "f_n Hz" in text and "closed (no backlash)" in text
    w = math.sqrt(1e8 * (0.02**2 / 2.0e-4 + 0.05**2 / 1.5e-3))
    with h5py.File(out, "r") as f:
        g = f["modes"]
        assert g["f_n"].attrs["units"] == "Hz"
        assert g["f_n"][0] == pytest.approx(w / (2 * np.pi), rel=1e-9)
        assert g["zeta"].attrs["units"] == "1"
        assert g["shapes_real"].shape == (1, 2)
        assert list(g["dof"].asstr()[()]) == ["p", "w"]
        assert g["contacts"].attrs["m"] == "closed (no backlash)"
    assert main(["modes", str(path), "--at", "fast"]) == 2


def test_shape_along_the_driveline_and_its_figure(tmp_path):
    """A 3-DOF chain: the shape drawn is the eigenvector of M^-1 K (signs kept, the largest
    component 1); --plot writes the PNG of the shapes."""
    pytest.importorskip("matplotlib")
    from rattle.cli import main
    from rattle.post.modes import shape_along

    J, k = [0.2, 0.05, 0.1], [2.0e4, 1.0e4]
    res = analyse(model_from(chain(J, k)))
    M, K = matrices(J, k)
    w2, V = np.linalg.eig(np.linalg.solve(M, K))
    for m in range(2):
        v = V[:, np.argsort(w2.real)[m + 1]].real  # skip the rigid-body mode
        v = v / v[np.argmax(np.abs(v))]
        np.testing.assert_allclose(shape_along(res, m), v, atol=1e-9)
    path = tmp_path / "chain.yaml"
    path.write_text(chain(J, k))
    png = tmp_path / "shapes.png"
    assert main(["modes", str(path), "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_engine_harmonics_are_left_out_of_the_linear_model():
    """The engine's harmonic torque depends on the crank angle: its derivative at the
    operating point's angle would be a spurious stiffness to the housing (with it, this
    chain showed a 1.55 Hz mode and its spring mode 2.4e-4 off). The modes with harmonics
    equal those with zero amplitudes: the spring's mode alone."""
    text = chain([0.2, 0.05], [2.0e3]) + textwrap.dedent("""\
        initial: {steady: {body: b1, omega: 150.0}}
        """)
    text = text.replace("blocks:\n", "blocks:\n  engine: {type: engine, connect: {flange: b1}, "
                        "torque: 0.0, amplitudes: [40.0], orders: [2], phases: [0.3]}\n")
    with_harmonics = analyse(model_from(text))
    without = analyse(model_from(text, ["engine.amplitudes=[0]"]))
    assert len(with_harmonics.f_n) == 1
    np.testing.assert_allclose(with_harmonics.f_n, without.f_n, rtol=1e-12)
    np.testing.assert_allclose(with_harmonics.zeta, without.zeta, rtol=1e-9, atol=1e-15)
    # the spring alone: sqrt(k (1/J1 + 1/J2)) / (2 pi)
    w = math.sqrt(2.0e3 * (1 / 0.2 + 1 / 0.05))
    assert with_harmonics.f_n[0] == pytest.approx(w / (2 * np.pi), rel=1e-9)
