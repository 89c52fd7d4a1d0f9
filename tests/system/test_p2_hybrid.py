"""The P2 hybrid's engine start through the clutch K0 (models/p2_hybrid_engine_start.yaml):
what has a closed form. Without the compression pulses (compression=0) the engine is a
body J_e dragged by K0's kinetic torque, T_K times the clamp ramp, against its Coulomb
friction T_f: it stands exactly until the ramp's torque passes T_f, then
J_e omega_e = T_K (t - t1)^2 / (2 t_r) on the ramp and H + (T_K - T_f)(t - t0 - t_r) after
it, so it locks at t_lock = t0 + t_r + (J_e omega_in - H) / (T_K - T_f), omega_in the input
shaft's speed that the machine holds. The full model: the car's speed dip bounded by the
impulses the machine's feedforward misses, the machine's torque peak, the loaded meshes'
flank sequence (drive flank until the lock, then the start jerk) and the energy ledger."""
from pathlib import Path

import numpy as np
import pytest

from rattle.core.model import load_model
from rattle.core.run import simulate

MODEL = Path(__file__).resolve().parents[2] / "models" / "p2_hybrid_engine_start.yaml"
T0, T_R = 0.05, 0.05  # K0's clamp ramp (k0_clamp)
T_W, T_WR = 0.385, 0.005  # the controller withdraws the compensation (command)


def _values(model):
    k0 = model.blocks["K0"].values
    fr = model.blocks["crank_friction"].values
    T_K = k0["mu_k"] * k0["normal_force"] * k0["R_eff"] * k0["n_surfaces"]
    T_f = fr["mu_k"] * fr["normal_force"] * fr["R_eff"] * fr["n_surfaces"]
    J_e = model.blocks["flywheel"].values["J"]
    return T_K, T_f, J_e


def _lock_index(run):
    locked = run.signals["K0.locked"] > 0.5
    i = int(np.argmax(locked))
    assert locked[i] and np.all(locked[i:])  # it locks once and stays locked
    return i


@pytest.fixture(scope="module")
def simple():
    return simulate(load_model(str(MODEL), overrides=["compression=0"]), t_end=0.4)


@pytest.fixture(scope="module")
def run():
    return simulate(load_model(str(MODEL)), t_end=0.55)


def test_lock_time_closed_form(simple):
    model = load_model(str(MODEL))
    T_K, T_f, J_e = _values(model)
    assert (T_K, T_f) == pytest.approx((120.0, 25.0), rel=1e-9)
    s, t = simple.signals, simple.time
    t1 = T0 + T_R * T_f / T_K  # breakaway: the ramp's torque reaches the friction
    H = T_K * T_R * (1.0 - T_f / T_K) ** 2 / 2.0  # the engine's momentum at the ramp's end
    w_e = np.where(t < t1, 0.0,
                   np.where(t < T0 + T_R, T_K * (t - t1) ** 2 / (2.0 * T_R),
                            H + (T_K - T_f) * (t - T0 - T_R))) / J_e
    i = _lock_index(simple)
    slip = t < t[i] - 2e-4
    # the engine stands exactly until the breakaway (the ideal friction holds it) and
    # then follows the closed form to the solver's tolerance
    assert np.all(s["flywheel.omega"][t < t1 - 2e-4] == 0.0)
    assert np.max(np.abs(s["flywheel.omega"][slip] - w_e[slip])) < 1e-5 * w_e[slip].max()
    # the lock: the closed form at the input speed the run had at the lock, to one sample
    w_in = s["rotor.omega"][i]
    t_lock = T0 + T_R + (J_e * w_in - H) / (T_K - T_f)
    assert abs(t[i] - t_lock) <= 1.5 * (t[1] - t[0])
    # and at the initial speed: 0.37136 s (the input shaft is back within 0.03 % of it at
    # the lock; in between the surge mode, rung by the machine's lag behind the clamp
    # ramp, swings it by up to 0.5 %)
    w0 = s["rotor.omega"][0]
    assert abs(w_in - w0) < 3e-4 * w0
    assert t_lock == pytest.approx(T0 + T_R + (J_e * w0 - H) / (T_K - T_f), abs=2e-4)
    assert t[i] == pytest.approx(0.3714, abs=2e-4)
    assert np.max(np.abs(s["rotor.omega"][: i + 1] - w0)) < 6e-3 * w0


def test_lock_with_compression_and_speed_dip(run):
    """With the compression pulses the engine locks at 0.3839 s, before the controller
    withdraws the compensation (0.385 s). The car's speed moves by the impulses the
    machine's feedforward misses: its 2 ms lag behind the clamp ramp (at most T_K tau) and
    the surplus T_K - T_f from the lock until the withdrawal has passed (its ramp and the
    lag), each referred to the car through the gear ratio; bounded by twice that."""
    s, t = run.signals, run.time
    model = load_model(str(MODEL))
    T_K, T_f, _ = _values(model)
    i = _lock_index(run)
    assert t[i] == pytest.approx(0.3839, abs=2e-4)
    assert t[i] < T_W
    tau = model.blocks["motor"].values["tau"]
    ratio = (37.59 / 28.19) * (95.85 / 23.96)
    r, m = 0.30, 1500.0 + (2.4 + 2.2) / 0.30 ** 2  # the car and its wheels
    v0 = s["car.v"][0]
    dip = T_K * tau * ratio / r / m
    rise = (T_K - T_f) * (T_W - t[i] + T_WR / 2 + tau) * ratio / r / m
    assert 0.0 < v0 - s["car.v"].min() < 2.0 * dip  # 3.1 mm/s against 2.8
    assert 0.0 < s["car.v"].max() - v0 < 2.0 * rise  # 7.5 mm/s against 6.1
    # the machine's torque peak: the road load plus K0's kinetic torque, in its envelope
    T_road = s["motor.torque"][0]
    assert s["motor.torque"].max() == pytest.approx(T_road + T_K, rel=1e-6)
    assert np.all(s["motor.demand"] < s["motor.limit"])


def test_flank_sequence(run):
    """The loaded 3rd gear and final drive start on their drive flanks (static preload)
    and stay there through the whole slip phase; after the lock the motored engine's
    compression pulses reach the gearbox, whose mean load is the road load alone: both
    cross to the coast flank and back (the start jerk), the final drive first."""
    t = run.time
    i = _lock_index(run)
    first_coast = {}
    for pair in ("mesh3", "final"):
        ev = run.events[pair]
        t_in, flank = np.asarray(ev["time"]), np.asarray(ev["flank"])
        assert np.all(t_in[t_in > 0.0] > t[i]), pair  # no entry before the lock
        assert np.all(run.signals[f"{pair}.contact"][:i] == 1.0), pair
        assert flank[t_in > t[i]][0] == -1, pair
        assert np.any(flank[t_in > t[i]] == 1), pair  # and back on the drive flank
        first_coast[pair] = t_in[t_in > t[i]][0]
    assert first_coast["final"] < first_coast["mesh3"]
    # the idle 2nd-gear wheel rattles in the slip phase and after the lock
    t2 = np.asarray(run.events["mesh2"]["time"])
    assert np.any((t2 > 0.05) & (t2 < t[i])) and np.any(t2 > t[i])


def test_energy_ledger(run):
    """The ledger closes; K0's friction heat is the kinetic torque times the slip until
    the lock, and the engine's kinetic energy at the lock is what K0 delivered less the
    friction's heat and the compression's net work."""
    s, t = run.signals, run.time
    bal = s["system.kinetic_energy"] + s["system.stored_energy"] + s["system.dissipated"] \
        - s["system.work_in"]
    scale = np.max(np.abs(s["system.work_in"]))
    assert np.max(np.abs(bal - bal[0])) < 1e-8 * scale
    assert run.flags == []
    i = _lock_index(run)
    T_K, _, J_e = _values(load_model(str(MODEL)))
    w = slice(0, i + 1)
    heat_k0 = np.trapezoid(s["K0.power"][w], t[w])
    assert heat_k0 == pytest.approx(np.trapezoid(s["K0.torque"][w] * s["K0.slip"][w], t[w]),
                                    rel=1e-9)
    into_engine = np.trapezoid(s["K0.torque"][w] * s["flywheel.omega"][w], t[w])
    friction = np.trapezoid(s["crank_friction.power"][w], t[w])
    compression = np.trapezoid(s["compression_torque.torque"][w] * s["flywheel.omega"][w], t[w])
    ke = 0.5 * J_e * s["flywheel.omega"][i] ** 2
    assert ke == pytest.approx(into_engine - friction + compression, rel=1e-4)
