"""Time-varying mesh stiffness and static transmission error of gear_mesh (issue 12 item 4).

Oracles:
- Mathieu equation. Gear a turns at constant speed (one-way coupling: it feels no reaction),
  gear b (m = J_b / R_b^2) rides on a linear mesh (no backlash) with
  k = k_m (1 + eps cos(z_a theta_a)). Then X = R_a theta_a - R_b theta_b obeys
  X'' + w_n^2 (1 + eps cos(Omega t)) X = 0, Omega = z_a omega_a, w_n^2 = k_m / m. Its
  principal instability zone is, to first order in eps, |Omega - 2 w_n| < eps w_n / 2 with
  the Floquet exponent eps w_n / 4 at the centre (Landau & Lifshitz, Mechanics, sec. 27;
  Nayfeh & Mook 1979, ch. 5). The numerical monodromy matrix over one period (scipy,
  rtol 1e-12) gives the boundaries and multipliers to the accuracy the tests assert.
- Transmission error: with gear a kinematic, q = X - e obeys m q'' + c q' + k q = -m e'',
  so X = e + q has the closed-form steady amplitude e_0 |1 + 2 i zeta r| / |1 - r^2 +
  2 i zeta r|, r = Omega / w_n (base-excitation transmissibility).
- Energy: kinetic + stored + dissipated - work_in stays constant, the parametric work
  omega_a (1/2 dk/dtheta_a f^2 - F de/dtheta_a) booked as work supplied.
"""
import cmath
import math

import numpy as np
import pytest
from conftest import run_text
from rattle.cli import main
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

J_B, R_A, R_B, K_M, Z_A = 1e-3, 0.04, 0.05, 1e6, 20
M_B = J_B / R_B**2  # kg, gear b on the line of action
W_N = math.sqrt(K_M / M_B)  # rad/s, 1581 rad/s
EPS = 0.1
X0 = 1e-4  # m, initial mesh displacement (linear problem: any value)

MODEL = """
rattle: 1
name: mesh_stiffness
blocks:
  a: {{type: inertia, J: {J_a}}}
  b: {{type: inertia, J: {J_b}}}
  mesh:
    type: gear_mesh
    connect: {{a: a, b: b}}
    base_radius_a: {R_a}
    base_radius_b: {R_b}
    k: {k}
{extra}
initial:
  a: {{theta: 0, omega: {omega_a!r}}}
  b: {{theta: {theta_b!r}, omega: {omega_b!r}}}
scenario: {{t_end: {t_end!r}, sample_rate: {rate!r}}}
solver: {{rtol: 1e-10}}
"""


def model(extra, omega_a, X=0.0, Xd=0.0, t_end=0.1, rate=20e3, J_a=1.0, k=K_M):
    """The two-gear model with gear a at theta 0, omega_a and the mesh at (X, Xd)."""
    return MODEL.format(J_a=J_a, J_b=J_B, R_a=R_A, R_b=R_B, k=k, extra=extra,
                        omega_a=omega_a, theta_b=-X / R_B, omega_b=(R_A * omega_a - Xd) / R_B,
                        t_end=t_end, rate=rate)


def mesh_state(res):
    """(X, Xdot) of the mesh from the recorded signals."""
    X = res.signals["mesh.X"]
    Xd = R_A * res.signals["a.omega"] - R_B * res.signals["b.omega"]
    return X, Xd


# --- the Mathieu oracle (dimensionless time w_n t, nu = Omega / w_n) ---------------------

def mathieu_rhs(eps, nu):
    return lambda tau, s: [s[1], -(1.0 + eps * math.cos(nu * tau)) * s[0]]


def monodromy(eps, nu):
    """State transition matrix of x'' + (1 + eps cos(nu tau)) x = 0 over one period."""
    period = 2.0 * math.pi / nu
    cols = [solve_ivp(mathieu_rhs(eps, nu), (0.0, period), s0, method="DOP853", rtol=1e-12,
                      atol=1e-14).y[:, -1] for s0 in ([1.0, 0.0], [0.0, 1.0])]
    return np.array(cols).T


def zone_boundaries(eps):
    """nu at both edges of the principal zone: there trace(M) = -2 (multiplier -1)."""
    edge = lambda nu: np.trace(monodromy(eps, nu)) + 2.0  # < 0 inside
    return brentq(edge, 2.0 - eps, 2.0, xtol=1e-12), brentq(edge, 2.0, 2.0 + eps, xtol=1e-12)


def boundary_second_order(eps, side):
    """Transition curve delta = 1/4 + side eps_M / 2 - eps_M^2 / 8 of the Mathieu form
    x'' + (delta + eps_M cos s) x = 0 (s = Omega t, delta = 1/nu^2, eps_M = eps delta),
    solved for nu (Nayfeh & Mook 1979, ch. 5)."""
    d = brentq(lambda d: d - 0.25 - side * eps * d / 2 + eps**2 * d**2 / 8, 0.1, 0.5)
    return 1.0 / math.sqrt(d)


def test_monodromy_boundaries_match_the_closed_form():
    lo, hi = zone_boundaries(EPS)
    # first order: nu = 2 -+ eps/2, error O(eps^2); second order, error O(eps^3)
    assert abs(lo - (2.0 - EPS / 2)) < EPS**2 / 16
    assert abs(hi - (2.0 + EPS / 2)) < EPS**2 / 16
    assert lo == pytest.approx(boundary_second_order(EPS, +1), abs=EPS**3 / 50)
    assert hi == pytest.approx(boundary_second_order(EPS, -1), abs=EPS**3 / 50)
    lam = np.linalg.eigvals(monodromy(EPS, 2.0))
    mu = math.log(max(abs(lam))) / math.pi  # per unit w_n t; the period is pi at nu = 2
    assert mu == pytest.approx(EPS / 4, rel=EPS**2 / 10)


def fitted_monodromy(states):
    """Least-squares M with s_{n+1} = M s_n from stroboscopic states (2 x N)."""
    S0, S1 = states[:, :-1], states[:, 1:]
    return S1 @ S0.T @ np.linalg.inv(S0 @ S0.T)


def mathieu_run(nu, periods):
    """A rattle run of the Mathieu pair at Omega = nu w_n, sampled 16 times a period."""
    omega_mesh = nu * W_N
    period = 2.0 * math.pi / omega_mesh
    extra = (f"    coupling: one_way\n    teeth_a: {Z_A}\n"
             f"    stiffness_harmonics: [{EPS}]\n")
    res = run_text(model(extra, omega_mesh / Z_A, X=X0, t_end=periods * period,
                         rate=16.0 / period))
    return res, period


def checked_mathieu_run(nu, periods):
    """Run at nu = Omega / w_n; check the trajectory and the Floquet multipliers against
    the oracle; return the stroboscopic state norms, the period and the oracle's M."""
    M_ref = monodromy(EPS, nu)
    res, period = mathieu_run(nu, periods)
    X, Xd = mesh_state(res)
    tau = W_N * res.time
    # the whole trajectory is the Mathieu equation's
    ref = solve_ivp(mathieu_rhs(EPS, nu), (0.0, tau[-1]), [X0, 0.0], t_eval=tau,
                    method="DOP853", rtol=1e-12, atol=1e-14 * X0).y[0]
    # achieved 1.8e-9 (zone centre) to 8.3e-8 (above the zone, 350 periods)
    np.testing.assert_allclose(X, ref, rtol=0, atol=1e-7 * np.max(np.abs(ref)))
    # the Floquet multipliers seen by the run are the monodromy oracle's
    strobe = np.arange(0, len(X), 16)
    assert res.time[strobe] == pytest.approx(period * np.arange(len(strobe)), abs=1e-12)
    states = np.vstack([X[strobe], Xd[strobe] / W_N])
    lam_run = np.linalg.eigvals(fitted_monodromy(states))
    # achieved 8e-11 to 2.3e-10
    np.testing.assert_allclose(np.sort_complex(lam_run),
                               np.sort_complex(np.linalg.eigvals(M_ref)), atol=2e-9)
    return np.linalg.norm(states, axis=0), lam_run, period, M_ref


def test_parametric_resonance_grows_at_the_zone_centre():
    norm, lam, period, _ = checked_mathieu_run(2.0, periods=60)
    growth = math.log(max(abs(lam))) / period  # 1/s
    floquet = math.log(max(abs(np.linalg.eigvals(monodromy(EPS, 2.0))))) / period
    # unstable: exponential growth at the Floquet exponent, eps w_n / 4 + O(eps^3)
    assert growth == pytest.approx(floquet, rel=3e-10)  # achieved 3.4e-11
    assert growth == pytest.approx(EPS * W_N / 4, rel=EPS**2 / 10)
    assert norm[-1] > 50.0 * norm[0]  # e^(60 pi eps / 4) = 110


@pytest.mark.parametrize("side", [-1, +1], ids=["below", "above"])
def test_bounded_just_outside_the_zone(side):
    lo, hi = zone_boundaries(EPS)
    margin = 0.05 * EPS  # 5 % of the first-order zone width beyond the edge
    nu = lo - margin if side < 0 else hi + margin
    lam_ref, V = np.linalg.eig(monodromy(EPS, nu))
    # the multipliers are exp(+-i theta) near -1: the amplitude beats with a period of
    # 2 pi / (pi - theta) mesh periods (170-180 here); run two beats
    beat = round(2.0 * math.pi / (math.pi - abs(np.angle(lam_ref[0]))))
    norm, lam, period, _ = checked_mathieu_run(nu, periods=2 * beat)
    # on the unit circle; ||M^n s0|| <= cond(V) ||s0|| for all n, and the second beat
    # rises no higher than the first
    np.testing.assert_allclose(abs(lam), 1.0, atol=2e-9)  # achieved 2.3e-10
    assert np.max(norm) <= np.linalg.cond(V) * norm[0] * (1.0 + 1e-6)
    assert np.max(norm[beat:]) == pytest.approx(np.max(norm[:beat]), rel=1e-3)


def test_energy_ledger_books_the_parametric_work():
    """Two free gears (full coupling), backlash, damping, three stiffness harmonics and a
    transmission error: the ledger closes, and the parametric work is not negligible."""
    extra = ("    c: 200\n    backlash: 2e-5\n    gap_damping: 20\n    teeth_a: 17\n"
             "    stiffness_harmonics: [0.3, 0.1, 0.05]\n    stiffness_phases: [0.3, 1, 2]\n"
             "    te_amplitude: 5e-6\n    te_phase: 0.5\n")
    res = run_text(model(extra, omega_a=60.0, X=6e-5, J_a=2e-3, t_end=0.02, k=1e8))
    s = res.signals
    total = (s["system.kinetic_energy"] + s["system.stored_energy"] + s["system.dissipated"]
             - s["system.work_in"])
    work = np.max(np.abs(s["system.work_in"]))
    # without the booking the balance would be off by the work itself
    assert work > 0.05 * np.max(s["system.stored_energy"])
    assert np.max(np.abs(total - total[0])) < 2e-7 * work  # achieved 1.5e-8
    assert s["system.dissipated"][-1] > 0.0
    assert len(res.events["mesh"]["time"]) > 0  # the gap opened and closed


def test_default_path_is_unchanged_bit_for_bit():
    """With eps = 0 and e_0 = 0 the varying kernels give exactly the constant ones' outputs:
    gear_mesh_kernel vs varying_mesh_kernel (tau, y, e) and gear_mesh_clearance vs
    varying_mesh_clearance, on the same random inputs, for every law and coupling."""
    from rattle.blocks.mesh import (
        COUPLINGS,
        LAWS,
        GearMesh,
        gear_mesh_clearance,
        gear_mesh_kernel,
        varying_mesh_clearance,
        varying_mesh_kernel,
    )
    from rattle.core.jit import materialize
    rng = np.random.default_rng(7)
    ports = np.array([2, 0])
    for law in LAWS:
        for coupling in COUPLINGS:
            values = {"base_radius_a": rng.uniform(0.02, 0.06),
                      "base_radius_b": rng.uniform(0.02, 0.06), "k": rng.uniform(1e7, 1e9),
                      "c": rng.uniform(0, 500), "backlash": 1e-4, "law": law,
                      "coupling": coupling, "gap_damping": rng.uniform(0, 50),
                      "teeth_a": int(rng.integers(13, 40)),
                      "stiffness_harmonics": [0.0, 0.0, 0.0],
                      "stiffness_phases": list(rng.uniform(0, 6, 3)), "te_amplitude": 0.0,
                      "te_phase": rng.uniform(0, 6)}
            p = GearMesh.pack(values)
            # eps = 0 and e_0 = 0: a block runs the constant kernel
            assert materialize(GearMesh.kernels_for(values)[0]) is materialize(gear_mesh_kernel)
            for _ in range(200):
                theta = rng.uniform(-1.0, 1.0, 3)
                omega = rng.uniform(-300.0, 300.0, 3)
                # X within a few backlashes of the gap: gap, both flanks and their damping
                theta[0] = (p[0] * theta[2] - rng.uniform(-3e-4, 3e-4)) / p[1]
                outs = []
                for kernel in (gear_mesh_kernel, varying_mesh_kernel):
                    tau = np.array([0.25, -0.5, 0.125])
                    y, e = np.full(3, np.nan), np.full(3, np.nan)
                    kernel(0.0, theta, omega, ports, p, np.zeros(0), np.zeros(0), np.zeros(0),
                           y, tau, e)
                    outs.append(np.concatenate([tau, y, e]))
                assert np.array_equal(outs[0], outs[1]), (law, coupling, outs)
                assert gear_mesh_clearance(theta, omega, ports, p) == \
                    varying_mesh_clearance(theta, omega, ports, p)
        assert np.any(outs[0][3:6] != 0.0)


def test_transmission_error_forced_response():
    """Gear a kinematic, stiff mesh, TE e_0 cos(Omega t + phi) with r = Omega / w_n = 0.5,
    zeta = 0.1: X and F are the closed-form steady response from the start."""
    e0, phi, r, zeta = 2e-6, 0.7, 0.5, 0.1
    omega_mesh = r * W_N
    c = 2.0 * zeta * math.sqrt(K_M * M_B)
    amp = e0 * cmath.exp(1j * phi) * (1 + 2j * zeta * r) / (1 - r * r + 2j * zeta * r)
    # law seed: linear (no_pull would clip the damping force where q changes sign)
    extra = (f"    c: {c!r}\n    law: seed\n    coupling: one_way\n    teeth_a: {Z_A}\n"
             f"    te_amplitude: {e0}\n    te_phase: {phi}\n")
    res = run_text(model(extra, omega_mesh / Z_A, X=amp.real, Xd=(1j * omega_mesh * amp).real,
                         t_end=0.05))
    rot = np.exp(1j * omega_mesh * res.time)
    X_ref = (amp * rot).real
    X, _ = mesh_state(res)
    np.testing.assert_allclose(X, X_ref, rtol=0, atol=1e-7 * abs(amp))
    # gear b: m X'' = -F, so F = m Omega^2 X in the steady state
    np.testing.assert_allclose(res.signals["mesh.force"], M_B * omega_mesh**2 * X_ref,
                               rtol=0, atol=1e-7 * M_B * omega_mesh**2 * abs(amp))
    assert abs(amp) / e0 == pytest.approx(1.3283, rel=1e-4)  # the TE is amplified


def test_too_many_harmonics_is_a_clear_error(tmp_path, capsys):
    path = tmp_path / "model.yaml"
    extra = "    teeth_a: 20\n    stiffness_harmonics: [0.1, 0.05, 0.02, 0.01]\n"
    path.write_text(model(extra, omega_a=100.0))
    code = main(["validate", str(path)])
    err = capsys.readouterr().err
    assert code == 2, err
    line = path.read_text().splitlines().index("    stiffness_harmonics: "
                                               "[0.1, 0.05, 0.02, 0.01]") + 1
    assert f"{path}:{line}:" in err, err
    assert "blocks.mesh.stiffness_harmonics" in err and "at most 3" in err, err
