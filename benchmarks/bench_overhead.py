"""What the framework costs over a hand-written model, on the reference launch.

In one process, alternating run by run, ``--repeat`` times; the median and the best (the
machine is shared and its speed drifts: the best run estimates the uncontended time, the
ratios of the bests are the steadiest figure):
- the monolithic hand-written rhs and DOPRI5 of ``monolithic_reference.py`` (no events,
  no output, no energy ledger), with rattle's error test and step control;
- rattle's compiled loop (``solve_time``: the integration alone), by default and with what a
  user can switch off: the true peaks of every output (``solver.peaks: off``), a lower
  output rate, and, to measure them, the contact events (the clearance count in the index
  table set to 0 for this measurement only; a user cannot switch them off).
Both integrate the same equations from the same state with the same settings.

Run: ``python benchmarks/bench_overhead.py [--t-end 0.3] [--repeat 5]``
"""
import argparse
import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--t-end", type=float, default=0.3)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    import monolithic_reference as mr

    from rattle.core import run as R
    from rattle.core.system import recorded_signals
    from rattle.core.ixtable import IX
    from rattle.core.model import load_model
    from rattle.core.system import initial_state, initial_work, max_step, tolerances
    from rattle.models import builtin

    variants = {
        "default (peaks on, 10 kHz output, events)": [],
        "peaks off": ["solver.peaks=off"],
        "peaks off, 1 kHz output": ["solver.peaks=off", "scenario.sample_rate=1000"],
        "peaks off, 1 kHz output, no events (measurement only)": [
            "solver.peaks=off", "scenario.sample_rate=1000"],
    }
    models = {k: load_model(builtin("reference"), overrides=v) for k, v in variants.items()}
    model = models["default (peaks on, 10 kHz output, events)"]
    lay, mod = R.prepare(model)
    loop, _, _ = R.compile_model(mod, model.solver["method"], lay.ndof)
    arr = mr.build(lay)
    margs = mr.rhs_args(arr)
    sv = model.solver
    atol, rel = tolerances(lay, sv)
    hmax = min(max_step(lay, sv)[0], args.t_end)
    y0 = initial_state(lay)
    h0 = min(hmax, 1e-5 * max(1.0, args.t_end), 1.0 / model.scenario["sample_rate"])

    def mono():
        y = y0.copy()
        t0 = time.perf_counter()
        steps, rej, nfev = mr.dopri5(y, 0.0, args.t_end, h0, hmax, sv["rtol"], atol, rel, 0.9,
                                     0.2, 10.0, sv["beta"], *margs)
        return time.perf_counter() - t0, steps, nfev

    def framework(name):
        m = models[name]
        lay_v, mod_v = R.prepare(m)
        recorded = recorded_signals(lay_v, m.record)
        run = R.Integration(lay_v, mod_v, loop, m.solver, 0.0, args.t_end,
                            1.0 / m.scenario["sample_rate"], recorded)
        if "no events" in name:
            run.args[9][IX["ncl"]] = 0  # this run's copy of the index table only
        solve = 0.0
        while True:
            ts = time.perf_counter()
            status = run.advance()
            solve += time.perf_counter() - ts
            run.take_chunk()
            if status not in (0, 2):
                break
        return solve, int(run.istat[0]), int(run.istat[2])

    mono()
    for name in variants:
        framework(name)  # each run builds its own layout (and index table)
    times = {name: [] for name in ["monolithic", *variants]}
    counts = {}
    for _ in range(args.repeat):
        t, steps, nfev = mono()
        times["monolithic"].append(t)
        counts["monolithic"] = (steps, nfev)
        for name in variants:
            t, steps, nfev = framework(name)
            times[name].append(t)
            counts[name] = (steps, nfev)
    base = statistics.median(times["monolithic"])
    best = min(times["monolithic"])
    print(f"reference launch, {args.t_end} s, rtol {sv['rtol']:g}, {args.repeat} runs each "
          f"(median / best; ratio to the monolithic's median / best):")
    for name, ts in times.items():
        t, b = statistics.median(ts), min(ts)
        steps, nfev = counts[name]
        print(f"  {name:<56} {t * 1e3:7.1f} / {b * 1e3:7.1f} ms  {steps:7d} steps "
              f"{nfev:8d} rhs  {t / base:5.2f}x / {b / best:5.2f}x")

    p = lay.p.copy()
    W = initial_work(lay)
    t_m = mr.rhs_time_ns(mr._mono_loop(), (0.0, y0.copy(), np.zeros(lay.n_states), *margs))
    t_f = mr.rhs_time_ns(mr._framework_loop(mod.rhs), (0.0, y0.copy(), p,
                                                        np.zeros(lay.n_states), W, lay.ix,
                                                        lay.ndof))
    print(f"rhs alone: monolithic {t_m:.0f} ns, rattle {t_f:.0f} ns, ratio {t_f / t_m:.2f}")


if __name__ == "__main__":
    main()
