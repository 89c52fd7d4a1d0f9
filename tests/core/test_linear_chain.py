"""Linear chains: natural frequencies against eig(K, J) and energy conservation."""
import numpy as np
import pytest

from conftest import run_text

CHAIN3 = """
rattle: 1
name: chain3
blocks:
  b1: {type: inertia, J: 0.20}
  b2: {type: inertia, J: 0.05}
  b3: {type: inertia, J: 0.11}
  s12: {type: spring_damper, k: 2.0e3, c: 0.0, connect: {a: b1, b: b2}}
  s23: {type: spring_damper, k: 5.0e3, c: 0.0, connect: {a: b2, b: b3}}
scenario: {t_end: 1.0, sample_rate: 20000}
solver: {rtol: 1e-10}
"""


def chain_matrices(J, k):
    n = len(J)
    K = np.zeros((n, n))
    for i, ki in enumerate(k):
        K[i, i] += ki
        K[i + 1, i + 1] += ki
        K[i, i + 1] -= ki
        K[i + 1, i] -= ki
    return np.diag(J), K


def modes(J, k):
    M, K = chain_matrices(J, k)
    Minv_sqrt = np.diag(1 / np.sqrt(np.diag(M)))
    w2, v = np.linalg.eigh(Minv_sqrt @ K @ Minv_sqrt)
    return np.sqrt(np.clip(w2, 0, None)), Minv_sqrt @ v


def crossing_period(t, x):
    """Mean period from the zero crossings (linear interpolation between samples)."""
    s = np.sign(x)
    idx = np.nonzero(s[:-1] * s[1:] < 0)[0]
    tc = t[idx] - x[idx] * (t[idx + 1] - t[idx]) / (x[idx + 1] - x[idx])
    return 2 * (tc[-1] - tc[0]) / (len(tc) - 1)


@pytest.mark.parametrize("mode", [1, 2])
def test_three_inertia_natural_frequencies(mode):
    J, k = [0.20, 0.05, 0.11], [2.0e3, 5.0e3]
    w, v = modes(J, k)
    shape = v[:, mode] / np.max(np.abs(v[:, mode])) * 1e-3
    init = "\n".join(f"  b{i + 1}: {{theta: {float(shape[i])!r}}}" for i in range(3))
    res = run_text(CHAIN3 + "initial:\n" + init + "\n")
    T = crossing_period(res.time, res.signals["s12.twist"])
    assert T == pytest.approx(2 * np.pi / w[mode], rel=1e-6)


def test_two_inertia_frequency_and_energy():
    text = """
    rattle: 1
    name: chain2
    blocks:
      a: {type: inertia, J: 0.3}
      b: {type: inertia, J: 0.02}
      s: {type: spring_damper, k: 1.5e4, connect: {a: a, b: b}}
    initial: {a: {omega: 10.0}, b: {omega: 12.0, theta: 0.002}}
    scenario: {t_end: 1.2, sample_rate: 50000}
    solver: {rtol: 1e-10}
    """
    res = run_text(text)
    J1, J2, k = 0.3, 0.02, 1.5e4
    w = np.sqrt(k * (J1 + J2) / (J1 * J2))
    periods = res.time[-1] * w / (2 * np.pi)
    assert periods > 100
    T = crossing_period(res.time, res.signals["s.twist"])
    assert T == pytest.approx(2 * np.pi / w, rel=1e-6)
    E = res.signals["system.kinetic_energy"] + res.signals["system.stored_energy"]
    assert np.max(np.abs(E - E[0])) / E[0] < 1e-6
    # momentum of the free chain is conserved too
    p = J1 * res.signals["a.omega"] + J2 * res.signals["b.omega"]
    assert np.max(np.abs(p - p[0])) < 1e-9 * abs(p[0])


def test_damped_driven_energy_balance():
    text = """
    rattle: 1
    name: damped
    blocks:
      a: {type: inertia, J: 0.3}
      b: {type: inertia, J: 0.02}
      s: {type: spring_damper, k: 1.5e4, c: 0.8, connect: {a: a, b: b}}
      brake: {type: spring_damper, k: 50.0, c: 0.3, connect: {a: b, b: housing}}
      housing: {type: ground}
      drive:
        type: torque_source
        mode: time_table
        connect: {flange: a}
        table: [[0, 0], [0.05, 40], [0.1, -10], [0.2, 25], [0.5, 0]]
    scenario: {t_end: 0.5, sample_rate: 10000}
    solver: {rtol: 1e-9}
    """
    res = run_text(text)
    s = res.signals
    balance = (s["system.kinetic_energy"] + s["system.stored_energy"] + s["system.dissipated"]
               - s["system.work_in"])
    scale = np.max(np.abs(s["system.work_in"]))
    assert scale > 1.0
    assert np.max(np.abs(balance - balance[0])) < 1e-7 * scale
    assert s["system.dissipated"][-1] > 0.05 * scale  # the dampers really dissipate
