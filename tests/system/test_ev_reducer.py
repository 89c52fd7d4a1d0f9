"""The electric single-speed reducer at tip-in / tip-out (models/ev_reducer_tip_in_out.yaml):
what has a closed form. The kinematic start (every body at the speed of steady rolling,
through the differential's mean-speed relation), the reducer ratio and the differential's
mean in cruise, the machine at its peak torque during the tip-in (the driver asks past it,
below the base speed), the ripple's orders in the spectrum of the machine's torque, the
clunk (the loaded meshes on the drive flank until the tip-out, then on the coast flank)
and the energy ledger; rattle modes places the differential's spider mesh like the meshes."""
from pathlib import Path

import numpy as np
import pytest

from rattle.core.model import load_model
from rattle.core.run import simulate

MODEL = Path(__file__).resolve().parents[2] / "models" / "ev_reducer_tip_in_out.yaml"
I_TOTAL = (58.0 / 20.0) * (73.0 / 22.0)  # 9.62
R_TYRE = 0.30
W0 = 2550.0 * 2 * np.pi / 60  # the machine's initial speed (initial.steady)
T_MAX, P_MAX, POLES = 250.0, 1.0e5, 4
TIP_OUT = 0.70  # the command starts falling


@pytest.fixture(scope="module")
def run():
    return simulate(load_model(str(MODEL)), t_end=1.1)


def test_kinematic_start(run):
    s = run.signals
    w_wheel = W0 / I_TOTAL
    assert s["rotor.omega"][0] == pytest.approx(W0, rel=1e-12)
    assert s["crown.omega"][0] == pytest.approx(w_wheel, rel=1e-12)
    for side in ("l", "r"):  # through the differential's mean-speed relation and the tyres
        assert s[f"side_{side}.omega"][0] == pytest.approx(w_wheel, rel=1e-12)
        assert s[f"wheel_{side}.omega"][0] == pytest.approx(w_wheel, rel=1e-12)
    assert s["car.v"][0] == pytest.approx(w_wheel * R_TYRE, rel=1e-12)


def test_reducer_ratio_and_differential_mean(run):
    """Over the whole run the rotor turns i times the crown's angle and the crown the mean
    of the side gears' angles, each up to the elastic deflections and half the backlash in
    between (the shaft's twist, the meshes' X / R, the spider's X): a few 1e-4 of
    the angles turned."""
    s = run.signals
    th = {b: run[f"{b}.theta"] for b in ("rotor", "crown", "side_l", "side_r")}
    d = {b: v[-1] - v[0] for b, v in th.items()}
    i1 = 58.0 / 20.0
    bound = (np.max(np.abs(s["motor_shaft.twist"])) + np.max(np.abs(s["stage1.X"])) / 0.020
             + i1 * np.max(np.abs(s["stage2.X"])) / 0.022)
    assert d["rotor"] > 250.0
    assert abs(d["rotor"] - I_TOTAL * d["crown"]) <= 2 * bound
    assert 2 * bound < 1e-3 * d["rotor"]  # 0.07 rad in 352 rad
    spider = np.max(np.abs(s["diff.X"]))
    assert abs(d["crown"] - 0.5 * (d["side_l"] + d["side_r"])) <= 2 * spider
    assert 2 * spider < 1e-3 * d["crown"]  # 0.013 rad in 37 rad


def test_tip_in_at_peak_torque(run):
    """Asked 300 N m below the base speed (400 rad/s): the machine gives T_max."""
    s, t = run.signals, run.time
    w = (t >= 0.30) & (t < TIP_OUT)  # 25 time constants after the command passed T_max
    assert np.all(s["rotor.omega"][w] < P_MAX / T_MAX)
    assert np.allclose(s["motor.demand"][w], T_MAX, rtol=1e-12)
    assert np.allclose(s["motor.air_gap_torque"][w], T_MAX, rtol=1e-9)


def test_ripple_orders_in_the_cruise_spectrum(run):
    """The two highest peaks of the machine's torque spectrum in cruise are the ripple's,
    at p k omega / 2 pi for the electrical orders k = 6 and 12 (one bin: 1/0.15 s)."""
    s, t = run.signals, run.time
    w = (t >= 0.05) & (t < 0.2)
    T = s["motor.torque"][w]
    omega = np.mean(s["rotor.omega"][w])
    spec = np.abs(np.fft.rfft((T - T.mean()) * np.hanning(len(T))))
    f = np.fft.rfftfreq(len(T), t[1] - t[0])
    local = np.nonzero((spec[1:-1] > spec[:-2]) & (spec[1:-1] >= spec[2:]))[0] + 1
    peaks = np.sort(f[local[np.argsort(spec[local])[-2:]]])
    want = np.array([POLES * k * omega / (2 * np.pi) for k in (6, 12)])
    assert np.all(np.abs(peaks - want) <= f[1] - f[0])


def test_clunk_at_tip_out(run):
    """Every mesh and the differential: all contacts after the start's settling (40 ms)
    and before the tip-out on the drive flank; after it the first entry is on the coast
    flank, and the run ends on the coast flank (regeneration)."""
    for pair in ("stage1", "stage2", "diff"):
        ev = run.events[pair]
        t_in, flank = np.asarray(ev["time"]), np.asarray(ev["flank"])
        before = (t_in > 0.04) & (t_in < TIP_OUT)
        assert np.all(flank[before] == 1), pair
        after = t_in >= TIP_OUT
        assert flank[after][0] == -1, pair
        assert run.signals[f"{pair}.contact"][-1] == -1.0, pair


def test_energy_ledger(run):
    s = run.signals
    bal = s["system.kinetic_energy"] + s["system.stored_energy"] + s["system.dissipated"] \
        - s["system.work_in"]
    scale = np.max(np.abs(s["system.work_in"]))
    assert np.max(np.abs(bal - bal[0])) < 1e-4 * scale
    assert run.flags == []


def test_modes_place_the_differential():
    from rattle.post.modes import analyse

    res = analyse(load_model(str(MODEL)))
    assert res.placement.in_loop == []
    assert [g.name for g in res.placement.idle_gears] == []  # the crown is no idle gear
    for pair in ("stage1", "stage2", "diff"):
        assert res.contacts[pair] == "closed (drive flank)"
    assert "diff" in res.strain_blocks


def test_cornering_equal_half_shaft_torques():
    """The left tyre's radius 0.29 m against 0.30 m (the outer wheel of a curve turns
    faster): the open differential lets the wheels turn 3.4 % (cruise) to 4.4 % (tip-in:
    more slip on the smaller tyre) apart while the half shafts carry equal torques, to
    the side gears' inertia torque J_s (alpha_r - alpha_l): 5e-7 and 1.2e-6 of them."""
    res = simulate(load_model(str(MODEL), overrides=["tire_l.r=0.29"]), t_end=0.6)
    s, t = res.signals, res.time
    for t0, t1 in ((0.05, 0.2), (0.35, 0.6)):
        w = (t >= t0) & (t < t1)
        T_l, T_r = np.mean(s["halfshaft_l.torque"][w]), np.mean(s["halfshaft_r.torque"][w])
        assert T_l == pytest.approx(T_r, rel=1e-5)
        assert np.mean(s["wheel_l.omega"][w]) / np.mean(s["wheel_r.omega"][w]) > 1.03
