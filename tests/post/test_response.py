"""rattle response: the linear forced response against a long time-domain run, and the
rattle-onset ratio against its closed form and the onset of impacts in time-domain runs."""
import math
import textwrap

import numpy as np
import pytest

from conftest import model_from, run_text
from rattle.post.response import forced_response, table

# --- (1) a linear chain: steady-state amplitudes against a long run ----------------------
W0 = 100.0  # rad/s, engine speed
C_G = 7.0  # N m s/rad, viscous loss of b3 to the housing (damps the rigid-body mode)
CHAIN = f"""
rattle: 1
name: chain
blocks:
  b1: {{type: inertia, J: 0.2}}
  b2: {{type: inertia, J: 0.05}}
  b3: {{type: inertia, J: 0.1}}
  engine: {{type: engine, connect: {{flange: b1}}, torque: {C_G * W0!r}, amplitudes: [0.05],
           orders: [2]}}
  s1: {{type: spring_damper, k: 2000.0, c: 1.8, connect: {{a: b1, b: b2}}}}
  s2: {{type: spring_damper, k: 5000.0, c: 2.0, connect: {{a: b2, b: b3}}}}
  loss: {{type: housing_drag, c: {C_G!r}, connect: {{flange: b3}}}}
initial:
  steady: {{body: b1, omega: {W0!r}}}
scenario: {{t_end: 1.0, sample_rate: 20000}}
solver: {{rtol: 1e-11}}
record: [b1.omega, b2.omega, b3.omega, s1.twist, s2.twist]
"""


def harmonic_amplitude(t, x, Omega, periods):
    """|x_hat| at Omega by least squares over the last whole ``periods`` (mean, Omega and
    2 Omega fitted together: over whole periods they are orthogonal)."""
    T = 2 * math.pi / Omega
    m = t >= t[-1] - periods * T
    tt = t[m]
    M = np.column_stack([np.ones_like(tt), np.cos(Omega * tt), np.sin(Omega * tt),
                         np.cos(2 * Omega * tt), np.sin(2 * Omega * tt)])
    c, *_ = np.linalg.lstsq(M, x[m], rcond=None)
    return math.hypot(c[1], c[2])


def test_chain_steady_state_amplitude_matches_a_long_run():
    """The chain's rigid mode decays in J/c = 0.05 s and its flexible modes (zeta about 0.1)
    in 0.05 s: after 1 s (20 time constants, e^-20) the run is the steady state. The
    crank-angle excitation A cos(2 theta) deviates from A cos(2 w0 t) by 2 |theta_hat|
    (7e-6 here): the linear prediction holds to well below the 1e-4 asked."""
    res = forced_response(model_from(CHAIN), [2], np.array([W0]))
    run = run_text(CHAIN)
    Omega = 2 * W0
    assert res.torque_amplitude[0, 0] == pytest.approx(0.05, rel=1e-12)
    for i, b in enumerate(res.bodies):
        fit = Omega * harmonic_amplitude(run.time, run.signals[f"{b}.omega"], Omega, 6)
        assert res.alpha[0, 0, i] == pytest.approx(fit, rel=1e-4), b
    for i, s in enumerate(res.springs):
        fit = harmonic_amplitude(run.time, run.signals[f"{s}.twist"], Omega, 6)
        assert res.twist[0, 0, i] == pytest.approx(fit, rel=1e-4), s
    # the oracle is not trivially met: the twists differ from each other by a factor > 2
    assert res.twist[0, 0, 0] > 2 * res.twist[0, 0, 1] or res.twist[0, 0, 1] > 2 * res.twist[0, 0, 0]


# --- (2) the onset of an idle gear with constant drag ------------------------------------
J_D, J_I, R_D, R_I, T_D = 0.01, 6.5e-4, 0.03, 0.04, 0.08
K_MESH, HALF = 2.0e8, 0.05e-3
W_STAR = 300.0  # rad/s, the onset speed the amplitude slope KAPPA is chosen for
RATIO = R_D / R_I
J_EFF = J_D + J_I * RATIO**2  # the driver with the idle gear on its flank (rigid mesh)
KAPPA = T_D * J_EFF / (J_I * RATIO * W_STAR)  # N m per rad/s: A_2(omega) = KAPPA omega
M_EQ = 1.0 / (R_I**2 / J_I + R_D**2 / J_D)
C_MESH = 0.2 * math.sqrt(K_MESH * M_EQ)  # mesh damping ratio 0.1


def idle_model(omega, drag=True):
    theta_i = -(HALF + T_D / (R_I * K_MESH)) / R_I  # on the drive flank, statically loaded
    drag_block = (f"  drag: {{type: torque_source, torque: {-T_D!r}, connect: {{flange: idler}}}}\n"
                  if drag else "")
    return textwrap.dedent(f"""\
        rattle: 1
        name: idle_gear
        blocks:
          driver: {{type: inertia, J: {J_D!r}}}
          idler: {{type: inertia, J: {J_I!r}}}
          engine:
            type: engine
            connect: {{flange: driver}}
            torque: {T_D * RATIO!r}
            orders: [2]
            phases: [{math.pi / 2!r}]
            amplitude_table: [[0, 0], [1000.0, {KAPPA * 1000.0!r}]]
          mesh: {{type: gear_mesh, connect: {{a: driver, b: idler}}, base_radius_a: {R_D!r},
                 base_radius_b: {R_I!r}, k: {K_MESH!r}, c: {C_MESH!r}, backlash: {2 * HALF!r},
                 law: no_pull}}
        """) + drag_block + textwrap.dedent(f"""\
        initial:
          steady: {{body: driver, omega: {omega!r}}}
          idler: {{theta: {theta_i!r}}}
        scenario: {{t_end: 0.12, sample_rate: 1000}}
        solver: {{rtol: 1e-9}}
        record: [driver.omega]
        """)


def test_linear_idle_gear_pair_against_its_two_dof_closed_form():
    """With the idle gear closed on its flank the linear model is the 2-DOF pair on the mesh
    spring k and damper c; its driver acceleration solves a 2x2 complex system exactly."""
    w = 0.97 * W_STAR
    res = forced_response(model_from(idle_model(w)), [2], np.array([w]))
    Omega = 2 * w
    K = K_MESH * np.array([[R_D**2, -R_D * R_I], [-R_D * R_I, R_I**2]])
    M = np.diag([J_D, J_I])
    Z = -Omega**2 * M + 1j * Omega * (C_MESH / K_MESH) * K + K
    q = np.linalg.solve(Z, np.array([KAPPA * w, 0.0]))
    alpha_d = Omega**2 * abs(q[0])
    assert res.drag[0, 0] == pytest.approx(T_D, rel=1e-12)
    assert res.torque_amplitude[0, 0] == pytest.approx(KAPPA * w, rel=1e-12)
    assert res.alpha[0, 0, res.bodies.index("driver")] == pytest.approx(alpha_d, rel=1e-7)
    assert res.ratio[0, 0, 0] == pytest.approx(J_I * RATIO * alpha_d / T_D, rel=1e-7)
    assert "closed (drive flank)" in res.contacts["mesh"]


def test_onset_speed_closed_form_response_and_time_domain_agree():
    """Closed form (rigid mesh): J_i (R_d / R_i) A_2(w) / J_eff = T_D at w* = W_STAR. The
    linear response's crossing lies above it by the mesh compliance: to first order the idle
    gear's share of the inertia, J_i r^2 / J_eff, times (Omega / w_mesh)^2, 2.5e-5 here.
    In the time domain no impact occurs at 0.99 w* and below, impacts occur at 1.01 w* and
    above: the onset lies in the bin [0.99, 1.01] w* that holds w*. Counted are the entries
    into contact (``entries``: the gear left its flank and came back), not the impacts above
    solver.impact_energy: near the onset the re-contacts are gentle (7e-10 J at 1.01 w*,
    below the 1e-7 J threshold), and the criterion predicts the separation."""
    from rattle.core.impacts import entries

    grid = W_STAR * np.array([0.97, 0.99, 1.01, 1.03])
    res = forced_response(model_from(idle_model(W_STAR)), [2], np.linspace(grid[0], grid[-1], 9))
    w_mesh = math.sqrt(K_MESH / M_EQ)
    compliance = J_I * RATIO**2 / J_EFF * (2 * W_STAR / w_mesh) ** 2
    shift = res.onset()["idler"] / W_STAR - 1.0
    assert 0.5 * compliance < shift < 2.0 * compliance
    impacts = []
    for w in grid:
        run = run_text(idle_model(float(w)))
        ev = entries(run.events["mesh"])
        impacts.append(int(np.sum(ev["time"] > 0.02)))  # after the start's transient
    assert impacts[0] == 0 and impacts[1] == 0
    assert impacts[2] > 0 and impacts[3] > 0
    # and the ratio on the grid says the same
    r = forced_response(model_from(idle_model(W_STAR)), [2], grid).ratio_sum[:, 0]
    assert list(r > 1.0) == [False, False, True, True]


# --- (3) bad input ------------------------------------------------------------------------
def test_bad_input_is_exit_2_with_file_line_and_field(tmp_path, capsys):
    from rattle.cli import main

    good = tmp_path / "idle.yaml"
    good.write_text(idle_model(W_STAR))
    bare = tmp_path / "bare.yaml"
    bare.write_text(idle_model(W_STAR, drag=False))
    cases = [
        ([str(bare), "--orders", "2", "--speed", "800rpm..6000rpm"],
         [f"{bare}:5", "blocks.idler", "no drag"]),
        ([str(good), "--orders", "2", "--speed", "800mm..6000mm"],
         ["--speed", "not a speed of the rotational body", "rpm or rad/s"]),
        ([str(good), "--orders", "2", "--speed", "6000rpm..800rpm"], ["--speed", "LOW < HIGH"]),
        ([str(good), "--orders", "3", "--speed", "800rpm..6000rpm"],
         [f"{good}:", "blocks.engine.orders", "no order 3", "its orders: 2"]),
        ([str(good), "--orders", "0", "--speed", "800rpm..6000rpm"], ["--orders", "positive"]),
        ([str(good), "--orders", "2,nan", "--speed", "800rpm..6000rpm"], ["--orders"]),
        ([str(good), "--orders", "-2", "--speed", "800rpm..6000rpm"], ["--orders"]),
        ([str(good), "--orders", "2", "--speed", "0..6000rpm"], ["--speed", "0 < LOW"]),
        ([str(good), "--orders", "2", "--speed", "1..2", "--points", "1"], ["--points"]),
        ([str(good), "--orders", "2", "--speed", "1..2", "--points", "x"], ["--points"]),
        ([str(good), "--orders", "2", "--speed", "1..2", "--engine", "mesh"],
         ["--engine", "no engine block 'mesh'", "engine"]),
    ]
    for argv, words in cases:
        assert main(["response", *argv]) == 2
        err = capsys.readouterr().err
        assert "Traceback" not in err
        for w in words:
            assert w in err, (argv, err)


def test_engine_blocks_on_one_body_are_summed_and_a_crank_engine_is_named():
    """The scenario models drive the flywheel with three engine blocks (gas, idle governor,
    inertia torque): their harmonics add. Two blocks of 0.03 and 0.02 N m give the response
    of one of 0.05 N m; a crank_engine (no order law) is named in the error."""
    from rattle.core.errors import ModelError

    two = CHAIN.replace("amplitudes: [0.05],", "amplitudes: [0.03],").replace(
        "  s1:", "  gas2: {type: engine, connect: {flange: b1}, torque: 0.0, amplitudes: [0.02],"
                " orders: [2]}\n  s1:")
    one = forced_response(model_from(CHAIN), [2], np.array([W0]))
    res = forced_response(model_from(two), [2], np.array([W0]))
    assert res.engine == "engine, gas2"
    assert res.torque_amplitude[0, 0] == pytest.approx(0.05, rel=1e-12)
    np.testing.assert_allclose(res.alpha, one.alpha, rtol=1e-9)
    only = forced_response(model_from(two), [2], np.array([W0]), engine="gas2")
    assert only.torque_amplitude[0, 0] == pytest.approx(0.02, rel=1e-12)
    from rattle.core.model import load_model
    from rattle.models import builtin

    crank = load_model(builtin("reference_crank"))
    with pytest.raises(ModelError, match="engine is a crank_engine"):
        forced_response(crank, [2], np.array([W0]))


def test_cli_table_hdf5_and_plot_without_matplotlib(tmp_path, capsys, monkeypatch):
    h5py = pytest.importorskip("h5py")
    from rattle.cli import main

    path = tmp_path / "idle.yaml"
    path.write_text(idle_model(W_STAR))
    out = tmp_path / "r.h5"
    assert main(["response", str(path), "--orders", "2", "--speed", "2000rpm..4000rpm",
                 "--points", "5", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "speed rpm" in text and "idler ratio" in text and "rattle onset" in text
    with h5py.File(out, "r") as f:
        g = f["response"]
        assert g["speed"].attrs["units"] == "rad/s"
        assert g["alpha"].attrs["units"] == "rad/s^2"
        assert g["onset_ratio_sum"].shape == (5, 1)
        assert g["onset_speed"][0] == pytest.approx(W_STAR, rel=2e-3)
        np.testing.assert_allclose(g["speed"][()], np.linspace(2000, 4000, 5) * math.pi / 30)
    monkeypatch.setitem(__import__("sys").modules, "matplotlib", None)
    assert main(["response", str(path), "--orders", "2", "--speed", "2000rpm..4000rpm",
                 "--plot", str(tmp_path / "r.png")]) == 2
    assert "matplotlib" in capsys.readouterr().err
    assert not (tmp_path / "r.png").exists()


def test_table_names_the_onset():
    res = forced_response(model_from(idle_model(W_STAR)), [2], W_STAR * np.array([0.5, 1.5]))
    text = table(res)
    assert f"{res.onset()['idler'] * 30 / math.pi:.1f} rpm" in text
    assert res.onset()["idler"] == pytest.approx(W_STAR, rel=2e-3)
