"""What calling a group of blocks from the index table costs against written-out call sites.

The generated rhs calls a group of blocks laid out at equal strides in a loop with literal
offsets, and a group of more than ``callsites.MAX_SITES`` runs from table rows read at run
time (``rattle/core/callsites.py``); the bodies' positions and the equations of motion
likewise past ``codegen.MAX_BODY_SITES`` statements. This builds each model twice, as
rattle writes it and with every group, the bodies and the motion forced onto the table,
checks that both give the same derivatives, outputs and clearances at perturbed states,
and times both rhs (ns per call, in one numba loop each, alternated ``--repeat`` times:
median and best), with the compile time of each rhs.

    python benchmarks/bench_callsites.py [--models reference chain:64] [--repeat 7]

``chain:N`` is the generated driveline of ``tests/system/scale_model.py`` (2 N + 2 DOF).
"""
import argparse
import math
import os
import statistics
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "tests", "system"))


def build(model, tabled):
    """(layout, module, rhs compile seconds) with the tables forced or not."""
    from rattle.core import callsites, codegen
    from rattle.core.abi import CLEARANCES_SIG, RHS_SIG
    from rattle.core.jit import compile_cached
    from rattle.core.run import prepare

    saved = callsites.MAX_SITES, codegen.MAX_BODY_SITES
    if tabled:
        callsites.MAX_SITES = codegen.MAX_BODY_SITES = -1
    try:
        lay, mod = prepare(model)
    finally:
        callsites.MAX_SITES, codegen.MAX_BODY_SITES = saved
    t0 = time.perf_counter()
    compile_cached(mod.rhs, RHS_SIG.args)
    seconds = time.perf_counter() - t0
    compile_cached(mod.clearances, CLEARANCES_SIG.args)
    return lay, mod, seconds


def evaluate(lay, mod, y, t=0.01):
    from rattle.core.abi import array_functions
    from rattle.core.system import initial_work

    rhs, clear = array_functions(mod)
    W = initial_work(lay)
    ds = np.zeros(lay.n_states)
    rhs(t, y, lay.p.copy(), ds, W, lay.ix)
    n = max(len(lay.clearances), 1)
    X, V, H = np.zeros(n), np.zeros(n), np.zeros(n)
    clear(t, y, lay.p.copy(), W.copy(), lay.ix, X, V, H)
    return ds, W[:-1], np.concatenate([X, V, H])


def load(spec):
    import rattle
    from rattle.models import builtin

    if spec.startswith("chain:"):
        from scale_model import scale_model

        path = os.path.join("/tmp", f"bench_callsites_{spec[6:]}.yaml")
        with open(path, "w") as f:
            f.write(scale_model(int(spec[6:])))
        return rattle.load_model(path)
    return rattle.load_model(builtin(spec))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--models", nargs="+", default=["reference", "chain:64"])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    from monolithic_reference import _framework_loop
    from rattle.core.system import initial_state

    for spec in args.models:
        model = load(spec)
        built = {k: build(model, k == "tabled") for k in ("written", "tabled")}
        lay = built["written"][0]
        rng = np.random.default_rng(1)
        y0 = initial_state(lay)
        worst = 0.0
        for _ in range(20):
            y = y0 + 1e-3 * rng.standard_normal(y0.size) * np.maximum(1.0, np.abs(y0))
            a = evaluate(*built["written"][:2], y)
            b = evaluate(*built["tabled"][:2], y)
            for u, v in zip(a, b):
                scale = np.maximum(np.abs(u), 1e-300)
                worst = max(worst, float(np.max(np.abs(u - v) / np.maximum(scale, 1e-9))))
        times = {k: [] for k in built}
        loops = {k: _framework_loop(m.rhs) for k, (_, m, _) in built.items()}
        nrep = max(2000, int(2e7 / max(lay.n_states, 1) / 50))
        for _ in range(args.repeat):
            for k, (l, m, _) in built.items():
                s, p, W = initial_state(l), l.p.copy(), np.zeros(l.nW)
                ds = np.zeros(l.n_states)
                loops[k](10, 0.0, s, p, ds, W, l.ix, l.ndof)
                t0 = time.perf_counter()
                loops[k](nrep, 0.0, s, p, ds, W, l.ix, l.ndof)
                times[k].append((time.perf_counter() - t0) / nrep * 1e9)
        med = {k: statistics.median(v) for k, v in times.items()}
        print(f"{spec}: {lay.ndof} DOF, {len(lay.kernels)} blocks; largest relative "
              f"difference written/tabled {worst:.1e}")
        for k in built:
            print(f"  {k:8s} rhs {med[k]:8.0f} ns median, {min(times[k]):8.0f} best; "
                  f"rhs compile {built[k][2]:.2f} s")
        print(f"  tabled / written: {med['tabled'] / med['written']:.3f} (medians), "
              f"{min(times['tabled']) / min(times['written']):.3f} (bests)")
        assert math.isfinite(worst)


if __name__ == "__main__":
    main()
