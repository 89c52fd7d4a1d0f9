"""rattle campbell: natural frequencies vs engine speed against a closed form, and the
crossings of the order lines (exact for a speed-independent mode: linear interpolation of a
line)."""
import math
import textwrap

import numpy as np
import pytest

from conftest import model_from
from rattle.post.campbell import Crossing, campbell, crossings, order_frequency

J1, J2, K, C = 0.3, 0.02, 1.5e4, 2.0  # kg m^2, N m/rad, N m s/rad
CHAIN = f"""
rattle: 1
name: chain2
blocks:
  b1: {{type: inertia, J: {J1!r}}}
  b2: {{type: inertia, J: {J2!r}}}
  s1: {{type: spring_damper, k: {K!r}, c: {C!r}, connect: {{a: b1, b: b2}}}}
initial:
  steady: {{body: b1, omega: 1000 rpm}}
scenario: {{t_end: 0.1}}
"""
F_N = math.sqrt(K * (1 / J1 + 1 / J2)) / (2 * math.pi)  # Hz, the twist mode
J_EFF = J1 * J2 / (J1 + J2)
ZETA = C / (2 * math.sqrt(K * J_EFF))
RPM = 30 / math.pi


def test_two_inertia_chain_frequency_is_the_closed_form_at_every_speed():
    omega = np.linspace(800, 6000, 14) / RPM  # no grid speed on a crossing
    res = campbell(model_from(CHAIN), omega, orders=[2, 4, 6, 8])
    assert res.body == "b1"
    assert res.f_n.shape == (14, 1)
    # 2e-16 (f_n, f_d) and 4e-16 (zeta) reached
    np.testing.assert_allclose(res.f_n[:, 0], F_N, rtol=1e-14)
    np.testing.assert_allclose(res.zeta[:, 0], ZETA, rtol=1e-14)
    np.testing.assert_allclose(res.f_d[:, 0], F_N * math.sqrt(1 - ZETA ** 2), rtol=1e-14)
    # each order line f = o n / 60 meets the constant f_n at n = 60 f_n / o, inside the range
    assert [c.order for c in res.crossings] == [8, 6, 4, 2]  # sorted by speed
    for c in res.crossings:
        assert c.mode == 0
        assert c.rpm == pytest.approx(60 * F_N / c.order, rel=1e-14)  # 2e-16 reached
        assert c.frequency == pytest.approx(F_N, rel=1e-14)


def test_crossings_of_synthetic_curves():
    """A rising mode f = a + b n meets the order line o n / 60 at n = a / (o / 60 - b);
    a crossing on a grid speed is counted once; NaN (a missing mode) breaks no interval
    into a false crossing."""
    rpm = np.linspace(0.0, 6000.0, 13)  # 500 rpm steps
    omega = rpm / RPM
    a, b = 40.0, 0.01  # Hz, Hz/rpm
    f = np.stack([a + b * rpm, np.full_like(rpm, 50.0)], axis=1)
    f[:2, 1] = np.nan  # mode 2 missing at the two lowest speeds
    got = crossings(omega, f, [2.0])
    assert [(c.order, c.mode) for c in got] == [(2.0, 1), (2.0, 0)]
    assert got[0].rpm == pytest.approx(1500.0, rel=1e-12)  # on a grid speed, once
    assert got[1].rpm == pytest.approx(a / (2 / 60 - b), rel=1e-12)
    assert got[1].frequency == pytest.approx(float(order_frequency(2.0, got[1].omega)))
    assert isinstance(got[0], Crossing)
    # no crossing: every line stays below the mode
    assert crossings(omega, np.full((13, 1), 1e4), [2.0, 4.0]) == []


def test_cli_campbell_table_hdf5_and_plot(tmp_path, capsys):
    h5py = pytest.importorskip("h5py")
    pytest.importorskip("matplotlib")
    from rattle.cli import main

    path = tmp_path / "chain2.yaml"
    path.write_text(textwrap.dedent(CHAIN))
    out, png = tmp_path / "c.h5", tmp_path / "c.png"
    assert main(["campbell", str(path), "--speed", "800rpm..6000rpm", "--points", "5",
                 "--orders", "2,4", "-o", str(out), "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "crossings" in text and "speed rpm" in text
    assert f"{60 * F_N / 2:10.1f}" in text and f"{60 * F_N / 4:10.1f}" in text
    with h5py.File(out, "r") as f:
        g = f["campbell"]
        for name, unit in (("speed", "rad/s"), ("speed_rpm", "rpm"), ("f_n", "Hz"),
                           ("zeta", "1"), ("order", "1"), ("crossings/crossing_speed_rpm", "rpm"),
                           ("crossings/frequency", "Hz")):
            assert g[name].attrs["units"] == unit, name
        assert g["f_n"].shape == (5, 1)
        np.testing.assert_allclose(g["f_n"][:, 0], F_N, rtol=1e-14)
        np.testing.assert_allclose(g["crossings/crossing_speed_rpm"][()],
                                   [60 * F_N / 4, 60 * F_N / 2], rtol=1e-14)
        np.testing.assert_array_equal(g["crossings/line_order"][()], [4.0, 2.0])
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


@pytest.mark.parametrize("argv, field", [
    (["--speed", "6000rpm..800rpm"], "--speed"),
    (["--speed", "800rpm"], "--speed"),
    (["--speed", "800rpm..6000rpm", "--orders", "two"], "--orders"),
    (["--speed", "800rpm..6000rpm", "--orders", "2,-4"], "--orders"),
    (["--speed", "800rpm..6000rpm", "--orders", "0"], "--orders"),
    (["--speed", "800rpm..6000rpm", "--orders", "nan"], "--orders"),
    (["--speed", "800rpm..6000rpm", "--points", "1"], "--points"),
    (["--speed", "800rpm..6000rpm", "--points", "2.5"], "--points"),
    (["--speed=-1..100"], "--speed"),
])
def test_cli_campbell_bad_input(tmp_path, capsys, argv, field):
    from rattle.cli import main

    path = tmp_path / "chain2.yaml"
    path.write_text(textwrap.dedent(CHAIN))
    assert main(["campbell", str(path), *argv]) == 2
    err = capsys.readouterr().err
    assert field in err and "Traceback" not in err


def test_campbell_needs_a_steady_motion(tmp_path, capsys):
    from rattle.cli import main

    path = tmp_path / "free.yaml"
    path.write_text(textwrap.dedent(CHAIN).replace(
        "initial:\n  steady: {body: b1, omega: 1000 rpm}\n", ""))
    assert main(["campbell", str(path), "--speed", "800rpm..6000rpm"]) == 2
    assert "initial.steady" in capsys.readouterr().err


def test_campbell_is_rattle_modes_at_each_speed_of_a_speed_dependent_model():
    """The docs' claim: f_n at each speed is that of ``rattle modes --at``. b2 runs on a
    smoothed Coulomb drag T_c tanh(omega / omega_s), whose slope (a damping) falls with
    speed, so that f_n = |lambda| of the non-proportionally damped chain moves with speed;
    the grid starts at rest (0 rpm is allowed)."""
    from rattle.post.modes import analyse

    text = CHAIN.replace("initial:", "  drag: {type: housing_drag, connect: {flange: b2}, "
                                     "T_c: 20.0, c: 0.0, omega_s: 5.0}\ninitial:")
    omega = np.array([0.0, 4.0, 30.0])  # rad/s
    res = campbell(model_from(text), omega, orders=[2])
    assert res.f_n.shape == (3, 1)
    for s, w in enumerate(omega):
        ref = analyse(model_from(text), at=float(w))
        np.testing.assert_allclose(res.f_n[s], ref.f_n, rtol=1e-14)
        np.testing.assert_allclose(res.zeta[s], ref.zeta, rtol=1e-14)
    # the oracle is not trivial: the frequency moves with speed, and differs from the chain's
    assert abs(res.f_n[0, 0] / res.f_n[2, 0] - 1) > 1e-3
    assert abs(res.f_n[0, 0] / F_N - 1) > 1e-3
