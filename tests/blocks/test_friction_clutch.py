"""Friction clutch (blocks/clutch.py): oracles of docs/physics.md section 15.

- two inertias with a constant clamp force lock at t* = (w_1 - w_2) / (T_k (1/J_1 + 1/J_2)),
  within the Stribeck bound ((mu_s - mu_k) / mu_k) (sqrt(pi) / 2) v_s / (w_1 - w_2) of t*;
  the ledger closes; once locked the twist stays within z_max;
- a load below the static capacity is held with no plastic drift (the relative angle is the
  bristle deflection T z_max / T_s); raised above it, the clutch breaks away within 1 % of
  the static capacity and then slides at the kinetic torque;
- Modelica's CoupledClutches with the bristle (models/coupled_clutches_bristle.yaml): the
  first 0.4 s (one clutch sliding) against its closed form; the whole run against an
  event-based solution of the ideal Coulomb law (stuck / sliding / free, exact breakaway),
  the error falling under refinement; the ledger gap within the bound of a changing clamp
  force; its lock times and relative speeds as far as the bristle allows;
- the same with the ideal clutch (models/coupled_clutches.yaml, ideal_clutch: the stuck
  torque solved jointly, core/stick.py): every relative speed within 1e-3 of its range of
  the event-based solution, every lock within 1 ms, in fewer steps than the bristle; the
  ledger closes; two inertias lock at the closed-form time and then turn as one; a held
  load breaks away exactly at the static capacity; a clutch to the housing holds at rest;
- the shipped launch model slips, locks and launches.
Topologies compiled: two inertias with a load table (bristle, ideal); CoupledClutches
(bristle, ideal); the launch model.
"""
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rattle.core.errors import ModelError
from rattle.core.model import load_model
from rattle.core.run import simulate
from rattle.tests.conftest import model_from, run_text

MODELS = Path(__file__).resolve().parents[2] / "models"

J1, J2 = 0.2, 0.05
MU_K, MU_S, F_N, R, N_S, Z_MAX, V_S = 0.3, 0.36, 1000.0, 0.1, 2, 1e-4, 0.1
T_S, T_K = MU_S * F_N * R * N_S, MU_K * F_N * R * N_S


def pair_text(table, w1, t_end, mu_s=MU_S):
    """Two inertias joined by the clutch, a load-torque table (4 rows) on b."""
    return f"""
rattle: 1
name: clutch_pair
blocks:
  a: {{type: inertia, J: {J1}}}
  b: {{type: inertia, J: {J2}}}
  load: {{type: torque_source, mode: time_table, table: {table}, connect: {{flange: b}}}}
  c:
    type: friction_clutch
    connect: {{a: a, b: b}}
    mu_k: {MU_K}
    mu_s: {mu_s}
    v_s: {V_S}
    R_eff: {R}
    n_surfaces: {N_S}
    normal_force: {F_N}
    z_max: {Z_MAX}
initial: {{a: {{omega: {w1}}}}}
scenario: {{t_end: {t_end}, sample_rate: 100 kHz}}
solver: {{rtol: 1e-9, ledger_error: in_norm}}
"""


def ledger_drift(s):
    bal = (s["system.kinetic_energy"] + s["system.stored_energy"] + s["system.dissipated"]
           - s["system.work_in"])
    return np.abs(bal - bal[0]).max()


def lock_time(r):
    t, w = r.time, r.signals["c.slip"]
    i = int(np.argmax(w <= 0.0))
    assert i > 0
    return t[i - 1] + (t[i] - t[i - 1]) * w[i - 1] / (w[i - 1] - w[i])


def test_lock_time_closed_form_and_ledger():
    w1 = 100.0
    zero = [[0, 0], [0.1, 0], [0.2, 0], [0.3, 0]]
    t_star = w1 / (T_K * (1 / J1 + 1 / J2))
    # mu_s = mu_k: the bristle sits on its sliding deflection until the slip ends
    plain = run_text(pair_text(zero, w1, 0.1, mu_s=MU_K))
    assert lock_time(plain) == pytest.approx(t_star, rel=1e-6)
    r = run_text(pair_text(zero, w1, 0.1))
    s, t = r.signals, r.time
    assert s["c.torque"][0] == pytest.approx(T_K, rel=1e-9)  # starts sliding at T_k
    # with stiction the approach shortens only where the slip is within a few v_s: the
    # Stribeck rise (mu_s - mu_k)/mu_k (sqrt(pi)/2) v_s / w1 and the stuck-mode damping,
    # c (1 - alpha) w with 1 - alpha <= 1 below 3 v_s, c = 2 zeta sqrt(k J_eq)
    w_dot = T_K * (1 / J1 + 1 / J2)
    c = 2 * 0.7 * math.sqrt(T_S / Z_MAX * J1 * J2 / (J1 + J2))
    bound = ((MU_S - MU_K) / MU_K * math.sqrt(math.pi) / 2 * V_S / w1
             + c * (3 * V_S) ** 2 / (2 * w_dot * T_K) / t_star)
    t_lock = lock_time(r)
    assert t_lock < t_star and t_star - t_lock < bound * t_star
    w = s["c.slip"]
    after = t > t_lock + 0.005
    assert np.all(s["c.locked"][after] == 1.0)
    assert np.abs(w[after]).max() < 1e-8 * w1  # achieved 9.6e-10
    assert np.abs(s["c.deflection"]).max() <= Z_MAX  # the twist of a stuck clutch
    # constant clamp force: the ledger closes; the heat is the kinetic energy lost
    assert ledger_drift(s) < 1e-9 * s["system.kinetic_energy"][0]
    lost = 0.5 * J1 * w1**2 - 0.5 * (J1 * w1) ** 2 / (J1 + J2)
    released = s["system.stored_energy"][0] - s["system.stored_energy"][-1]  # the bristle
    assert s["system.dissipated"][-1] == pytest.approx(lost + released, rel=1e-9)
    assert np.all(s["c.power"] >= 0.0)


def test_holds_below_capacity_without_drift_then_breaks_away():
    """Load on b ramps to 0.8 of the breakaway load, holds, then ramps past it. Stuck, the
    clutch carries T = T_L J1 / (J1 + J2); breakaway load T_L* = T_s (J1 + J2) / J1."""
    T_L = T_S * (J1 + J2) / J1
    rate = 2000.0  # N m/s
    t1 = 0.8 * T_L / rate
    t2 = t1 + 0.05
    t3 = t2 + 0.5 * T_L / rate
    table = [[0, 0], [t1, 0.8 * T_L], [t2, 0.8 * T_L], [t3, 1.3 * T_L]]
    r = run_text(pair_text(table, 0.0, t3 + 0.02))
    s, t = r.signals, r.time
    T = -s["c.torque"]  # b drives a
    z = s["c.deflection"]
    phi = r.states["a.theta"] - r.states["b.theta"]
    hold = (t > t1 + 0.02) & (t < t2)
    assert np.all(s["c.locked"][hold] == 1.0)
    assert T[hold] == pytest.approx(0.8 * T_S, rel=3e-7)  # achieved 2.7e-8
    # no drift: the relative angle is the bristle deflection, which is T z_max / T_s
    held = t < t2
    assert np.ptp((phi - z)[held]) < 1e-12
    assert np.abs(phi[hold] + 0.8 * Z_MAX).max() < 3e-7 * Z_MAX  # achieved 2.6e-8
    assert np.abs(phi[held]).max() <= 0.8 * Z_MAX * 1.01  # the stuck mode's overshoot
    # breakaway at the static capacity: creep between breakaway z_ss and z_ss only
    peak = T.max()
    assert 0.99 * T_S < peak <= T_S * (1 + 1e-6)
    start = int(np.argmax(np.abs(s["c.slip"]) > 0.1 * V_S))  # gross slip begins
    load = np.interp(t[start], *np.array(table).T)
    assert load == pytest.approx(T_L, rel=0.01)
    assert T[start] == pytest.approx(T_S, rel=0.01)
    # then it slides at the kinetic torque, b running ahead of a
    assert T[-1] == pytest.approx(T_K, rel=1e-7) and s["c.slip"][-1] < -10 * V_S  # 6.3e-9
    assert ledger_drift(s) < 1e-9 * np.abs(s["system.work_in"]).max()


# --- Modelica CoupledClutches: the ideal Coulomb law, event by event -----------------------
MU, PEAK, FMAX = 0.5, 1.1, 20.0
FREE, STUCK, SLIP = 0, 1, 2


def fn(i, t):
    if i == 0:
        return FMAX * math.cos(0.4 * math.pi * t)  # sin(2 pi 0.2 t + pi/2)
    return FMAX if t >= (0.4 if i == 1 else 0.9) else 0.0


def accel(t, modes, sgn):
    """Accelerations of J1..J4 and the torques the stuck clutches carry: bodies joined by
    stuck clutches move as one; a stuck clutch carries what balances the part to its left."""
    ext = np.zeros(4)
    ext[0] = 10.0 * math.sin(2 * math.pi * 5.0 * t)
    for i in range(3):
        if modes[i] == SLIP:
            T = MU * fn(i, t) * sgn[i]
            ext[i] -= T
            ext[i + 1] += T
    a, T_st, start = np.zeros(4), np.zeros(3), 0
    for end in range(4):
        if end == 3 or modes[end] != STUCK:
            acc = ext[start:end + 1].sum() / (end + 1 - start)  # J = 1 kg m^2 each
            a[start:end + 1] = acc
            for i in range(start, end):
                T_st[i] = ext[start:i + 1].sum() - (i + 1 - start) * acc
            start = end + 1
    return a, T_st


def settle(t, w, modes, sgn):
    """Free where fn <= 0, sliding where a clutch closes on a slip, and stuck clutches whose
    torque exceeds the peak capacity break away (the most overloaded first)."""
    for i in range(3):
        if fn(i, t) <= 1e-9:
            modes[i] = FREE
        elif modes[i] == FREE:
            modes[i], sgn[i] = SLIP, (1.0 if w[i] >= w[i + 1] else -1.0)
    while True:
        T_st = accel(t, modes, sgn)[1]
        over = [(abs(T_st[i]) / (PEAK * MU * fn(i, t)), i) for i in range(3)
                if modes[i] == STUCK and abs(T_st[i]) > PEAK * MU * fn(i, t) * (1 + 1e-12)]
        if not over:
            return
        i = max(over)[1]
        modes[i], sgn[i] = SLIP, math.copysign(1.0, T_st[i])


def coupled_clutches_reference(t_end=1.5):
    """Segments (solution, modes) of the event-based solution and the event times."""
    t, w = 0.0, np.array([10.0, 0.0, 0.0, 0.0])
    modes, sgn, segments, events = [FREE] * 3, [1.0] * 3, [], []
    settle(t, w, modes, sgn)
    while t < t_end - 1e-12:
        t_next = min(b for b in (0.4, 0.9, t_end) if b > t + 1e-12)
        m, sg, evs, kinds = list(modes), list(sgn), [], []
        for i in range(3):
            if m[i] == SLIP:  # the slip reaches zero
                f = (lambda tt, y, i=i: sg[i] * (y[i] - y[i + 1]))
            elif m[i] == STUCK:  # the carried torque reaches the capacity
                f = (lambda tt, y, i=i: PEAK * MU * fn(i, tt) - abs(accel(tt, m, sg)[1][i]))
            else:
                continue
            f.terminal, f.direction = True, -1
            evs.append(f)
            kinds.append(i)
        if m[0] != FREE:
            g = (lambda tt, y: fn(0, tt))
            g.terminal, g.direction = True, -1
            evs.append(g)
            kinds.append("fn")
        sol = solve_ivp(lambda tt, y: accel(tt, m, sg)[0], (t, t_next), w, events=evs,
                        rtol=1e-12, atol=1e-12, dense_output=True, max_step=2e-3)
        segments.append((sol, m))
        t, w = sol.t[-1], sol.y[:, -1].copy()
        events.append(t)
        for k in [k for k, te in zip(kinds, sol.t_events) if len(te)]:
            if k == "fn":
                modes[0] = FREE
            elif modes[k] == SLIP:  # locks; settle() checks that it holds
                modes[k] = STUCK
                w[k] = w[k + 1] = 0.5 * (w[k] + w[k + 1])
            else:
                modes[k], sgn[k] = SLIP, math.copysign(1.0, accel(t, modes, sgn)[1][k])
        settle(t, w, modes, sgn)
    return segments, events[:-1]


def on_segments(segments, times):
    speeds, stuck = np.empty((len(times), 4)), np.empty((len(times), 3))
    for j, tt in enumerate(times):
        sol, m = next(sg for sg in segments if sg[0].t[0] <= tt <= sg[0].t[-1])
        speeds[j] = sol.sol(tt)
        stuck[j] = [mm == STUCK for mm in m]
    return speeds, stuck


@pytest.fixture(scope="module")
def reference():
    return coupled_clutches_reference()


def run_coupled(overrides=(), model="coupled_clutches_bristle"):
    """CoupledClutches with the bristle clutch (friction_clutch), or with ``model``
    "coupled_clutches", the shipped one, the ideal clutch."""
    r = simulate(load_model(MODELS / f"{model}.yaml", overrides=list(overrides)))
    return r, np.column_stack([r.states[f"J{i}.omega"] for i in range(1, 5)])


def test_coupled_clutches_against_the_event_based_solution(reference):
    segments, events = reference
    r, W = run_coupled()
    t = r.time
    ref, stuck = on_segments(segments, t)
    # 0-0.4 s, clutch 1 alone sliding: closed form; the fn table's interpolation
    # (10 ms rows) errs by at most 4e-4 N, 8e-5 rad/s by 0.4 s
    first = t < 0.4
    tf = t[first]
    w1 = 10 + (1 - np.cos(10 * np.pi * tf)) / np.pi - 25 / np.pi * np.sin(0.4 * np.pi * tf)
    w2 = 25 / np.pi * np.sin(0.4 * np.pi * tf)
    assert np.abs(W[first, 0] - w1).max() < 1e-4
    assert np.abs(W[first, 1] - w2).max() < 1e-4
    assert np.abs(W[first, 2:]).max() == 0.0  # clutches 2 and 3 open
    # the event sequence the reference found: three locks and two breakaways, then clutch
    # 1 opens at fn = 0 (t = 1.25 s)
    assert len(events) == 9 and events[-1] == pytest.approx(1.25, abs=1e-9)
    near = np.zeros(len(t), bool)
    for e in events:
        near |= (t >= e - 0.002) & (t < e + 0.03)  # events and the stuck mode's ringing
    err = np.abs(W - ref).max(axis=1)[~near]
    assert err.max() < 6e-3  # rad/s, speeds of 2-10 rad/s
    for i in range(3):  # each clutch sticks exactly where the ideal one does
        assert np.array_equal(r.signals[f"clutch{i + 1}.locked"][~near], stuck[~near, i])
    # a clamp force that changes moves the bristle energy without work, at most
    # mu_s R_eff n z_max / 2 per newton: 20 N of total change for each clutch
    gap_bound = 3 * 20.0 * 0.55 * 1e-4 / 2
    assert ledger_drift(r.signals) < gap_bound
    # refinement: a stiffer bristle, a later creep onset and a sharper Stribeck drop
    fine = [f"clutch{i}.{k}={v}" for i in (1, 2, 3)
            for k, v in (("breakaway", 0.99), ("v_s", 1e-3))] + ["z_max=2.5e-5"]
    _, W_fine = run_coupled(fine)
    err_fine = np.abs(W_fine - ref).max(axis=1)[~near]
    assert err_fine.max() < 0.5 * err.max()


def test_coupled_clutches_lock_times_and_relative_speeds(reference):
    """Issue 24 item 5, measured (benchmarks/clutch_exactness.py): every lock of the ideal
    solution is matched by a zero crossing of the model's relative speed within 1 ms (0.6 ms
    at most, measured); the relative speeds w_rel = omega_b - omega_a stay within 5e-3 of
    the ideal one's range everywhere (4.5e-3 at most, measured, 2-3 ms after a lock: the
    bristle's stuck mode; the goal of 1e-3 needs z_max = 2.5e-6, 41 times the steps)."""
    segments, _ = reference
    r, W = run_coupled()
    t = r.time
    ref, _ = on_segments(segments, t)
    locks = [(i, sol.t[-1]) for (sol, m), (_, m2) in zip(segments, segments[1:])
             for i in range(3) if m[i] == SLIP and m2[i] == STUCK]
    assert len(locks) == 4
    for i, t_lock in locks:
        x = W[:, i + 1] - W[:, i]
        k = np.nonzero(np.sign(x[:-1]) != np.sign(x[1:]))[0]
        crossings = t[k] - x[k] * (t[k + 1] - t[k]) / (x[k + 1] - x[k])
        assert np.min(np.abs(crossings - t_lock)) < 1e-3, (i, t_lock)
    for i in range(3):
        w_rel, w_ref = W[:, i + 1] - W[:, i], ref[:, i + 1] - ref[:, i]
        assert np.abs(w_rel - w_ref).max() < 5e-3 * np.ptp(w_ref), i


def test_launch_from_standstill_slips_locks_and_launches():
    m = load_model(MODELS / "launch_from_standstill.yaml")
    r = simulate(m, t_end=1.2)
    s, t = r.signals, r.time
    rpm = s["flywheel.omega"] * 30 / math.pi
    lk = s["friction_clutch.locked"]
    slipping = (t > 0.25) & (lk == 0.0)
    assert slipping.any() and np.all(s["friction_clutch.slip"][slipping] > 0.0)
    t_lock = t[np.argmax((t > 0.25) & (lk == 1.0))]
    assert 0.8 < t_lock < 1.15
    assert np.all(lk[t > t_lock] == 1.0)  # stays locked
    # engine held near idle while the clutch slips; the car moves off
    assert rpm[t < t_lock].min() > 600 and rpm[t < t_lock].max() < 950
    assert s["car.v"][-1] > 1.0
    # the torque the clutch carries while it slips is its kinetic capacity
    k = slipping & (t < t_lock - 0.05)
    assert s["friction_clutch.torque"][k] == pytest.approx(
        s["friction_clutch.capacity"][k] * 0.30 / 0.33, rel=1e-3)


@pytest.mark.parametrize("fields, field, word", [
    ("mu_k: 0.3\n    mu_s: 0.2\n    R_eff: 0.1\n    normal_force: 10", "mu_s", "below"),
    ("mu_k: 0.3\n    normal_force: 10", "R_eff", "required"),
    ("mu_k: 0.3\n    R_eff: 0.1\n    normal_force: 10\n    breakaway: 1.0", "breakaway", "< 1"),
])
def test_bad_parameters_are_reported(fields, field, word):
    text = f"""\
rattle: 1
name: bad
blocks:
  a: {{type: inertia, J: 1}}
  b: {{type: inertia, J: 1}}
  c:
    type: friction_clutch
    connect: {{a: a, b: b}}
    {fields}
"""
    with pytest.raises(ModelError) as exc:
        model_from(text, filename="bad.yaml")
    msg = str(exc.value)
    assert "bad.yaml" in msg and f"c.{field}" in msg and word in msg


@pytest.mark.parametrize("w", [3.0, -0.05, 0.0])
def test_a_slipping_start_sits_on_the_sliding_deflection(w):
    """initial_states with a mu_table: the bristle starts at z_ss = z_max mu(w) / mu_s, so
    the kernel's dz/dt is 0 and the torque is the kinetic one, mu(w) F_n R n sign(w), with
    mu(w) = mu_kin(|w|) + (mu_s - mu_kin) exp(-(w / v_s)^2), mu_kin the table (np.interp)."""
    from rattle.blocks.clutch import FrictionClutch, friction_clutch_kernel
    table = [[0.0, 0.32], [1.0, 0.30], [10.0, 0.26]]
    text = pair_text([[0, 0], [1, 0], [2, 0], [3, 0]], 10.0, 0.1).replace(
        f"mu_k: {MU_K}", f"mu_table: {table}")
    v = model_from(text).blocks["c"].values
    omega = np.array([w, 0.0])
    z0 = FrictionClutch.initial_states(v, np.zeros(2), omega)[0]
    if w == 0.0:
        assert z0 == 0.0  # no slip: relaxed
        return
    xs, ys = np.array(table).T
    mu_kin = np.interp(abs(w), xs, ys)
    mu = mu_kin + (MU_S - mu_kin) * math.exp(-(w / V_S) ** 2)
    assert z0 == pytest.approx(math.copysign(Z_MAX * mu / MU_S, w), rel=1e-14)
    p = np.concatenate([FrictionClutch.pack(v), [J1, J2]])  # + the port inertias
    dx, y, tau, e = np.zeros(1), np.zeros(7), np.zeros(2), np.zeros(3)
    friction_clutch_kernel(0.0, np.zeros(2), omega, np.array([0, 1]), p, np.array([z0]), dx,
                           np.array([1.0]), y, tau, e)
    assert abs(dx[0]) < 1e-14 * abs(w)
    assert y[0] == pytest.approx(math.copysign(mu * F_N * R * N_S, w), rel=1e-13)


# --- the ideal clutch: the stuck torque solved jointly (core/stick.py) --------------------
def falls_through(t, x, level):
    """Times where |x| falls through ``level`` from above, linearly interpolated."""
    g = np.abs(x) - level
    k = np.nonzero((g[:-1] > 0.0) & (g[1:] <= 0.0))[0]
    return t[k] - g[k] * (t[k + 1] - t[k]) / (g[k + 1] - g[k])


def test_ideal_coupled_clutches_against_the_event_based_solution(reference):
    """Issue 24 item 5: the shipped CoupledClutches (ideal_clutch) follows the ideal Coulomb
    law: every relative speed within 1e-3 of its range (3e-5 measured: the 10 ms rows of
    clutch 1's clamp-force table), every lock within 1 ms (0.05 ms measured: where |w_rel|
    falls through 1e-3 of its range, against the ideal solution on the same samples), each
    clutch stuck where the ideal one is, in fewer steps than the bristle model (497 against
    5352); the ledger closes."""
    segments, events = reference
    r, W = run_coupled(model="coupled_clutches")
    t = r.time
    ref, stuck = on_segments(segments, t)
    for i in range(3):
        w_rel, w_ref = W[:, i + 1] - W[:, i], ref[:, i + 1] - ref[:, i]
        assert np.abs(w_rel - w_ref).max() < 1e-4 * np.ptp(w_ref), i
    locks = [(i, sol.t[-1]) for (sol, m), (_, m2) in zip(segments, segments[1:])
             for i in range(3) if m[i] == SLIP and m2[i] == STUCK]
    assert len(locks) == 4
    for i, t_lock in locks:
        w_ref = ref[:, i + 1] - ref[:, i]
        level = 1e-3 * np.ptp(w_ref)
        ideal_t = falls_through(t, w_ref, level)
        ideal_t = ideal_t[np.argmin(np.abs(ideal_t - t_lock))]
        model_t = falls_through(t, W[:, i + 1] - W[:, i], level)
        assert np.min(np.abs(model_t - ideal_t)) < 1e-4, (i, t_lock)
    near = np.zeros(len(t), bool)
    for e in events:
        near |= np.abs(t - e) < 1e-3
    for i in range(3):
        assert np.array_equal(r.signals[f"clutch{i + 1}.locked"][~near], stuck[~near, i])
    assert r.stats["steps"] < 1000
    s = r.signals
    bal = (s["system.kinetic_energy"] + s["system.stored_energy"] + s["system.dissipated"]
           - s["system.work_in"])
    assert np.abs(bal - bal[0]).max() < 1e-6 * s["system.work_in"].max()


def ideal_pair_text(table, w1, t_end, extra=""):
    """Two inertias joined by an ideal clutch (mu_s above mu_k), a load table on b."""
    return f"""
rattle: 1
name: ideal_pair
blocks:
  a: {{type: inertia, J: {J1}}}
  b: {{type: inertia, J: {J2}}}
  load: {{type: torque_source, mode: time_table, table: {table}, connect: {{flange: b}}}}
  c:
    type: ideal_clutch
    connect: {{a: a, b: b}}
    mu_k: {MU_K}
    mu_s: {MU_S}
    R_eff: {R}
    n_surfaces: {N_S}
    normal_force: {F_N}
{extra}initial: {{a: {{omega: {w1}}}}}
scenario: {{t_end: {t_end}, sample_rate: 100 kHz}}
solver: {{rtol: 1e-9, ledger_error: in_norm}}
"""


def test_ideal_pair_locks_holds_and_breaks_away_at_its_capacity():
    """a at 10 rad/s, b at rest: the kinetic torque T_k locks them at
    t* = w_0 / (T_k (1/J_a + 1/J_b)); stuck, they turn as one and the clutch carries the
    constraint torque -J_a L / (J_a + J_b) of the load L on b, exactly; the load ramp
    0 -> -120 N m over 0.02-0.1 s makes that torque reach T_s at |L| = T_s (J_a + J_b) / J_a
    = 90 N m, t = 0.08 s, where the clutch breaks away and slides at T_k."""
    r = run_text(ideal_pair_text("[[0, 0], [0.02, 0], [0.1, -120], [0.2, -120]]", 10.0,
                                 0.1))
    s, t = r.signals, r.time
    t_lock = 10.0 / (T_K * (1 / J1 + 1 / J2))
    locked = s["c.locked"] > 0.5
    first = t[np.argmax(locked)]
    assert abs(first - t_lock) < 1e-4 / (T_K * (1 / J1 + 1 / J2)) + 2e-5  # band + a sample
    hold = locked & (t > 0.01)
    L = s["load.torque"][hold]
    np.testing.assert_allclose(s["c.torque"][hold], -J1 * L / (J1 + J2), rtol=1e-9,
                               atol=1e-9)
    slip = s["c.slip"][hold][:-1]  # the last sample lies in the step of the breakaway
    assert np.ptp(slip) < 1e-12 and np.abs(slip).max() < 1e-4  # constant, in the band
    t_break = t[hold][-1]
    assert t_break == pytest.approx(0.02 + 0.08 * T_S * (J1 + J2) / J1 / 120.0, abs=2e-5)
    after = t > t_break + 1e-4
    np.testing.assert_allclose(s["c.torque"][after], T_K, rtol=1e-12)
    assert ledger_drift(s) < 1e-7


def test_ideal_clutch_to_the_housing_stops_and_holds():
    """A brake: an ideal clutch from a spinning body to the housing stops it at
    t = J w_0 / T_k and then holds it at rest against a torque below its capacity."""
    text = """
rattle: 1
name: ideal_brake
blocks:
  disc: {type: inertia, J: 0.2}
  housing: {type: ground}
  push: {type: torque_source, torque: 30, connect: {flange: disc}}
  brake: {type: ideal_clutch, connect: {a: disc, b: housing}, mu_k: 0.3, mu_s: 0.36,
          R_eff: 0.1, n_surfaces: 2, normal_force: 1000}
initial: {disc: {omega: 10}}
scenario: {t_end: 0.2, sample_rate: 10 kHz}
solver: {rtol: 1e-9}
"""
    r = run_text(text)
    s, t = r.signals, r.time
    t_stop = 0.2 * 10.0 / (T_K - 30.0)  # T_k = 60 N m against the push of 30
    assert t[np.argmax(s["brake.locked"] > 0.5)] == pytest.approx(t_stop, abs=2e-4)
    held = t > t_stop + 1e-3
    assert np.abs(s["disc.omega"][held]).max() < 1e-4
    np.testing.assert_allclose(s["brake.torque"][held], 30.0, rtol=1e-12)


@pytest.mark.parametrize("extra, message", [
    ("  gain: {type: engine, connect: {flange: a}, torque: 1, inputs: {throttle: c.locked}}\n",
     "cannot be wired"),
    ("  cpa: {type: pendulum_absorber, connect: {carrier: b}, mass: 0.1, radius: 0.05, "
     "order: 2}\n", "is held by the ideal clutch"),
])
def test_ideal_clutch_refused_layouts(extra, message):
    from rattle.core.run import prepare

    with pytest.raises(ModelError, match=message):
        prepare(model_from(ideal_pair_text("[[0, 0], [1, 0]]", 1.0, 0.1, extra)))
