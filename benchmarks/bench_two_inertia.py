"""The two-inertia rattle benchmark: rattle against scipy's solve_ivp and a hand-written
numba DOPRI5, on the smallest model that rattles.

Model: J1 = 0.01 and J2 = 0.001 kg m^2, base radii 30 mm, total backlash 0.1 mm, mesh
k = 1e8 N/m and c = 200 N s/m (seed law); drive T1 = 20 + 15 sin(2 pi 50 t) N m on J1,
drag T2 = -0.1 tanh(omega_2 / 1 rad/s) N m on J2; from rest; 1 s. Converged answer
(docs/physics.md section 11, and the tight run below): omega_1(1 s) = 1809.1032 rad/s, 117 contact
changes (entries and exits).

It measures, in one process (``--repeat`` runs each, alternating; the median and the best,
since the shared machine's speed drifts):
- rattle's compiled loop (``simulate``, no file; ``solve_time`` is the integration alone);
- a tight rattle run (rtol 1e-10): omega_1 and the contact changes of the converged answer;
- ``scipy.integrate.solve_ivp`` RK45 with a numba-compiled right-hand side, rtol 1e-6 and
  rattle's absolute tolerances (how a careful user would call it);
- a hand-written numba DOPRI5 of the same equations with rattle's error test (no events,
  no output): the floor for any framework.
The ratio to solve_ivp is given from the medians, from the bests, and as the median of the
ratios within a round (rattle's run and solve_ivp's run one after the other, so at the same
speed of the machine, which drifts by up to 1.5x from one minute to the next).
Figures of bdsim (4.4 s) and PathSim (2.7 s) on this model are from the project's earlier
measurement; they are quoted, not rerun (neither is a dependency).

Run: ``python benchmarks/bench_two_inertia.py [--repeat 7] [--parts]`` (``--parts``: where
rattle's time goes against the hand loop, in three steps)
"""
import argparse
import math
import os
import statistics
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
OMEGA1_REF = 1809.1032  # rad/s at t = 1 s
CHANGES_REF = 117
BDSIM_S, PATHSIM_S = 4.4, 2.7  # earlier measurement, same model

MODEL = """\
rattle: 1
name: two_inertia
plugins: [{plugin}]
blocks:
  J1: {{type: inertia, J: 0.01 kg m^2}}
  J2: {{type: inertia, J: 0.001 kg m^2}}
  mesh:
    type: gear_mesh
    connect: {{a: J1, b: J2}}
    base_radius_a: 30 mm
    base_radius_b: 30 mm
    k: 1e8 N/m
    c: 200 N s/m
    backlash: 0.1 mm
    law: seed
  drive: {{type: sine_torque, connect: {{flange: J1}}, T0: 20 N m, A: 15 N m, f: 50 Hz}}
  drag: {{type: tanh_drag, connect: {{flange: J2}}, T_c: 0.1 N m, omega_eps: 1 rad/s}}
scenario: {{t_end: 1 s, sample_rate: 1 kHz}}
solver: {{rtol: {rtol}}}
"""

J1, J2, R, HALF, K_M, C_M = 0.01, 0.001, 0.03, 0.05e-3, 1e8, 200.0


def _numba_parts():
    from numba import njit

    @njit(cache=True, error_model="numpy")
    def rhs(t, y, dy):
        """y = (theta1, theta2, omega1, omega2); seed law F = k f(X) + c Xdot in contact."""
        X = R * (y[0] - y[1])
        Xd = R * (y[2] - y[3])
        if X >= HALF:
            F = K_M * (X - HALF) + C_M * Xd
        elif X <= -HALF:
            F = K_M * (X + HALF) + C_M * Xd
        else:
            F = 0.0
        dy[0] = y[2]
        dy[1] = y[3]
        dy[2] = (20.0 + 15.0 * math.sin(2.0 * math.pi * 50.0 * t) - F * R) / J1
        dy[3] = (F * R - 0.1 * math.tanh(y[3])) / J2

    @njit(cache=True, error_model="numpy")
    def f_ivp(t, y):
        dy = np.empty(4)
        rhs(t, y, dy)
        return dy

    @njit(cache=True, error_model="numpy")
    def hand_call(t, y, dy, p, W, ix):
        rhs(t, y, dy)

    return rhs, f_ivp, _dopri5(hand_call, generic=False)


def _dopri5(call, generic):
    """A hand-written DOPRI5 with rattle's error test and PI control (no events, no output)
    calling ``call(t, y, dy, p, W, ix)``; returns the accepted steps. ``generic``: the state
    count is the array's (as in rattle's loop, which serves every model), else 4, a
    constant the compiler unrolls. The error norm is over the first 4 states."""
    from numba import njit

    @njit(error_model="numpy")
    def dopri5(y, t1, h, rtol, atol, rel, beta, p, W, ix):
        n = y.size if generic else 4
        k1 = np.empty(n)
        k2 = np.empty(n)
        k3 = np.empty(n)
        k4 = np.empty(n)
        k5 = np.empty(n)
        k6 = np.empty(n)
        k7 = np.empty(n)
        yt = np.empty(n)
        yn = np.empty(n)
        t = 0.0
        call(t, y, k1, p, W, ix)
        steps = 0
        errold = 1e-4
        expo = 0.2 - 0.75 * beta
        rejected = False
        while t < t1 - 1e-12:
            h = min(h, t1 - t)
            for i in range(n):
                yt[i] = y[i] + h * 0.2 * k1[i]
            call(t + 0.2 * h, yt, k2, p, W, ix)
            for i in range(n):
                yt[i] = y[i] + h * (3 / 40 * k1[i] + 9 / 40 * k2[i])
            call(t + 0.3 * h, yt, k3, p, W, ix)
            for i in range(n):
                yt[i] = y[i] + h * (44 / 45 * k1[i] - 56 / 15 * k2[i] + 32 / 9 * k3[i])
            call(t + 0.8 * h, yt, k4, p, W, ix)
            for i in range(n):
                yt[i] = y[i] + h * (19372 / 6561 * k1[i] - 25360 / 2187 * k2[i]
                                    + 64448 / 6561 * k3[i] - 212 / 729 * k4[i])
            call(t + 8 / 9 * h, yt, k5, p, W, ix)
            for i in range(n):
                yt[i] = y[i] + h * (9017 / 3168 * k1[i] - 355 / 33 * k2[i]
                                    + 46732 / 5247 * k3[i] + 49 / 176 * k4[i]
                                    - 5103 / 18656 * k5[i])
            call(t + h, yt, k6, p, W, ix)
            for i in range(n):
                yn[i] = y[i] + h * (35 / 384 * k1[i] + 500 / 1113 * k3[i] + 125 / 192 * k4[i]
                                    - 2187 / 6784 * k5[i] + 11 / 84 * k6[i])
            call(t + h, yn, k7, p, W, ix)
            err = 0.0
            for i in range(4):
                e = h * (71 / 57600 * k1[i] - 71 / 16695 * k3[i] + 71 / 1920 * k4[i]
                         - 17253 / 339200 * k5[i] + 22 / 525 * k6[i] - 1 / 40 * k7[i])
                sc = atol[i] + rtol * rel[i] * max(abs(y[i]), abs(yn[i]))
                err += (e / sc) ** 2
            err = math.sqrt(err / 4)
            if err <= 1.0:
                t += h
                for i in range(n):
                    y[i] = yn[i]
                    k1[i] = k7[i]
                steps += 1
                fac = 10.0 if err == 0.0 else min(10.0, max(0.2, 0.9 * err ** -expo
                                                             * errold ** beta))
                if rejected:
                    fac = min(fac, 1.0)
                errold = max(err, 1e-4)
                h *= fac
                rejected = False
            else:
                h *= max(0.2, 0.9 * err ** -expo)
                rejected = True
        return steps

    return dopri5


def _parts(model, lay, mod, hand_rhs, hand_loop, atol, rel, repeat, simulate):
    """Where rattle's time goes against the hand loop, in three steps: the same loop at
    the array's state count (6: rattle's two ledger states, zero here), then that loop
    calling rattle's generated rhs (directly, so that it can be inlined), then rattle's
    loop (the rhs through a pointer, contact events, samples, peaks)."""
    from numba import njit

    from rattle.core.abi import address
    from rattle.core.system import initial_work

    n = lay.n_states
    rhs_mod = mod.rhs

    @njit(error_model="numpy")
    def hand_rhs_n(t, y, dy, p, W, ix):
        hand_rhs(t, y, dy)
        for i in range(4, y.size):
            dy[i] = 0.0

    @njit(error_model="numpy")
    def generated(t, y, dy, p, W, ix):
        rhs_mod(t, address(y), address(p), address(dy), address(W), address(ix))

    p, W, ix = lay.p.copy(), initial_work(lay), lay.ix.copy()
    beta = model.solver["beta"]
    a4, r4 = atol[:4].copy(), rel[:4].copy()
    variants = {"hand loop (4 states)": (hand_loop, 4, a4, r4),
                "generic-size loop, hand rhs": (_dopri5(hand_rhs_n, True), n, atol, rel),
                "generic-size loop, rattle's rhs": (_dopri5(generated, True), n, atol, rel)}
    for f, size, a, r in variants.values():
        f(np.zeros(size), 1e-3, 1e-5, 1e-6, a, r, beta, p, W, ix)
    times = {name: [] for name in [*variants, "rattle"]}
    for _ in range(repeat):  # alternated, so that each round sees one speed of the machine
        for name, (f, size, a, r) in variants.items():
            t0 = time.perf_counter()
            f(np.zeros(size), 1.0, 1e-5, 1e-6, a, r, beta, p, W, ix)
            times[name].append(time.perf_counter() - t0)
        times["rattle"].append(simulate(model).stats["solve_time"])
    base = np.array(times["hand loop (4 states)"])
    print(f"where the time goes ({repeat} rounds; median, and median of the ratios to the hand "
          f"loop within a round):")
    for name, ts in times.items():
        print(f"  {name:34s} {statistics.median(ts) * 1e3:.2f} ms "
              f"{np.median(np.array(ts) / base):.2f}x")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--parts", action="store_true",
                    help="also: where rattle's time goes against the hand loop")
    args = ap.parse_args()
    from scipy.integrate import solve_ivp

    from rattle.core.model import load_model
    from rattle.core.run import prepare, simulate
    from rattle.core.system import tolerances

    plugin = os.path.join(HERE, "two_inertia_blocks.py")
    with tempfile.TemporaryDirectory() as tmp:
        paths = {}
        for key, rtol in (("default", "1e-6"), ("tight", "1e-10")):
            paths[key] = os.path.join(tmp, f"two_inertia_{key}.yaml")
            with open(paths[key], "w") as fh:
                fh.write(MODEL.format(plugin=plugin, rtol=rtol))
        model = load_model(paths["default"])
        tight = simulate(load_model(paths["tight"]))
        simulate(model)  # compiles or loads
        lay, mod = prepare(model)
        atol, rel = tolerances(lay, model.solver)
        rhs, f_ivp, dopri5 = _numba_parts()
        y0 = np.zeros(4)
        # rattle's state order is (theta1, theta2, omega1, omega2, ledger...): same first four
        a4, r4 = atol[:4].copy(), rel[:4].copy()
        f_ivp(0.0, y0)
        none = np.zeros(0)
        hand_args = (a4, r4, model.solver["beta"], none, none, np.zeros(0, np.int64))
        dopri5(y0.copy(), 1e-3, 1e-5, 1e-6, *hand_args)
        runs, t_hand, t_ivp, paired = [], [], [], []
        for k in range(args.repeat):
            runs.append(simulate(model))
            y = y0.copy()
            t0 = time.perf_counter()
            steps_hand = dopri5(y, 1.0, 1e-5, 1e-6, *hand_args)
            t_hand.append(time.perf_counter() - t0)
            if k % 3 == 0:
                t0 = time.perf_counter()
                sol = solve_ivp(f_ivp, (0.0, 1.0), y0, method="RK45", rtol=1e-6, atol=a4)
                t_ivp.append(time.perf_counter() - t0)
                paired.append(t_ivp[-1] / runs[-1].stats["solve_time"])
    i1 = lay.ndof + lay.body_dof[lay.body_index["J1"]]
    st = runs[-1].stats
    solves = [r.stats["solve_time"] for r in runs]
    t_rattle, b_rattle = statistics.median(solves), min(solves)
    print(f"tight (rtol 1e-10): omega_1(1 s) = {tight.final_state[i1]:.7f} rad/s "
          f"(converged {OMEGA1_REF}), {tight.stats['contact_changes']} contact changes "
          f"(converged {CHANGES_REF}), {tight.stats['steps']} steps")
    w1 = runs[-1].final_state[i1]
    print(f"rattle (rtol 1e-6): {st['steps']} steps, {st['rejected']} rejected, "
          f"{st['rhs_evaluations']} rhs, {st['contact_changes']} contact changes, "
          f"omega_1 = {w1:.7f} rad/s (rel. error {abs(w1 / OMEGA1_REF - 1):.1e}); solve "
          f"median / best {t_rattle * 1e3:.2f} / {b_rattle * 1e3:.2f} ms")
    h_med, h_best = statistics.median(t_hand), min(t_hand)
    print(f"hand-written numba DOPRI5 (no events, no output): {steps_hand} steps, omega_1 = "
          f"{y[2]:.7f} rad/s, median / best {h_med * 1e3:.2f} / {h_best * 1e3:.2f} ms")
    i_med, i_best = statistics.median(t_ivp), min(t_ivp)
    print(f"solve_ivp RK45 (numba rhs, rtol 1e-6, rattle's atol): {sol.t.size - 1} steps, "
          f"omega_1 = {sol.y[2, -1]:.7f} rad/s, median / best {i_med:.3f} / {i_best:.3f} s")
    print(f"rattle vs solve_ivp: {i_med / t_rattle:.0f}x (medians), {i_best / b_rattle:.0f}x "
          f"(bests), {statistics.median(paired):.0f}x (median of the ratios within a round); "
          f"rattle / hand-written loop: {t_rattle / h_med:.2f}x / "
          f"{b_rattle / h_best:.2f}x; vs bdsim {BDSIM_S / t_rattle:.0f}x, PathSim "
          f"{PATHSIM_S / t_rattle:.0f}x (their earlier figures)")
    if args.parts:
        _parts(model, lay, mod, rhs, dopri5, atol, rel, args.repeat, simulate)


if __name__ == "__main__":
    main()
