"""Time each block kernel of a model in isolation (ns per call), at the initial state.

Run: ``python benchmarks/profile_kernels.py [MODEL] [REPEATS]`` (default: the reference
model, 5 repeats). Each kernel is the one the block runs for its parameter values
(``kernels_for``: a gear mesh with a stiffness variation runs ``varying_mesh_kernel``); its
time is the best of REPEATS loops of 200000 calls, so that other work on the machine inflates
it less. A kernel far slower than its peers usually has a numba performance trap (see
README: ``error_model="numpy"``; branchy stores).
"""
import sys
import time

import numpy as np
from numba import njit

from rattle.core.abi import array_functions
from rattle.core.jit import materialize
from rattle.core.model import load_model
from rattle.core.run import prepare
from rattle.core.system import initial_state, initial_work
from rattle.models import builtin


def make_loop(kernel):
    @njit(error_model="numpy", _nrt=False)  # as the generated rhs: no reference counts
    def loop(n, t, s, ds, p, W, ports, p0, p1, x0, x1, u0, u1, y0, y1, e0, th0, nb):
        theta = W[th0:th0 + nb]
        omega = W[th0 + nb:th0 + 2 * nb]
        tau = W[th0 + 2 * nb:th0 + 3 * nb]
        for i in range(n):
            kernel(t + i * 1e-9, theta, omega, ports, p[p0:p1], s[x0:x1], ds[x0:x1], W[u0:u1],
                   W[y0:y1], tau, W[e0:e0 + 3])
    return loop


def main():
    path = sys.argv[1] if len(sys.argv) > 1 else builtin("reference")
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    lay, mod = prepare(load_model(path))
    s = initial_state(lay)
    p = lay.p.copy()
    W = initial_work(lay)
    ds = np.zeros_like(s)
    array_functions(mod)[0](0.0, s, p, ds, W, lay.ix)
    nb = len(lay.bodies)
    rows = []
    loops = {}
    for kb in lay.kernels:
        k = materialize(kb.spec.cls.kernels_for(kb.spec.values)[0])
        if k not in loops:
            loops[k] = make_loop(k)
        args = (0.0, s, p, ds, p, W.copy(), np.array(kb.ports, dtype=np.int64), kb.p_off,
                kb.p_off + kb.p_len, kb.x_off, kb.x_off + kb.x_len, lay.w_U + kb.u_off,
                lay.w_U + kb.u_off + kb.u_len, lay.w_Y + kb.y_off, lay.w_Y + kb.y_off + kb.y_len,
                lay.w_E + kb.e_off, 0, nb)
        args = (args[0], args[1], args[2], args[3], args[5], *args[6:])
        loops[k](10, *args)
        n = 200000
        best = float("inf")
        for _ in range(repeats):
            t0 = time.perf_counter()
            loops[k](n, *args)
            best = min(best, time.perf_counter() - t0)
        rows.append((kb.name, kb.spec.cls.name, best / n * 1e9))
    for name, typ, ns in sorted(rows, key=lambda r: -r[2]):
        print(f"{name:<14} {typ:<16} {ns:8.1f} ns")
    print(f"sum {sum(r[2] for r in rows):.0f} ns per rhs (kernels only)")


if __name__ == "__main__":
    main()
