"""C as the yardstick (issue 23, item 1): rattle against the reference car written by hand in C.

``c_reference/reference.c`` is the reference model (``models/reference.yaml``) by hand in C,
with rattle's loop in C: DOPRI5 (FSAL), the same error norm and PI controller, the dense
output, samples every ``1 / sample_rate``, and the contacts of the six gear meshes located
on the dense output and recorded (see the file's head for what it leaves out: rattle's
bookkeeping). It takes the flat parameter arrays of ``monolithic_reference.build``.

This script compiles it with the system's ``cc`` (into the cache directory, once per source
and flags), loads it with ctypes and

1. checks the C rhs against rattle's generated rhs at the initial state and at perturbed
   states (fails unless they agree to 1e-12 of each state group's scale);
2. checks the C solve against rattle's compiled loop on the reference launch: steps,
   rejected steps, rhs evaluations, contact records, samples;
3. times, alternating run by run (``--repeat``; median and best): the rhs alone (a loop of
   calls in C, rattle's and the numba monolithic rhs in a numba loop), at the initial
   state and at the launch's end state; the whole solve, rattle by default and lean
   against C doing the same sampling and event work; prints rattle / C per rhs, per step,
   in steps and in the whole solve.

Run: ``python benchmarks/bench_c_reference.py [--t-end 0.3] [--repeat 5] [--nrep 200000]``
"""
import argparse
import ctypes
import hashlib
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
SRC = os.path.join(HERE, "c_reference", "reference.c")
HDR = os.path.join(HERE, "c_reference", "reference.h")

BASE = ["-march=native", "-fPIC", "-shared"]
#: the builds: name -> cc flags. "O2" is the yardstick (no fused multiply-add: numba emits
#: none, so the C and rattle round alike); the others show what the compiler adds.
BUILDS = {
    "O2": ["-O2", *BASE, "-ffp-contract=off"],
    "O2+fma": ["-O2", *BASE],  # gcc's default for GNU C: contract a*b+c into an fma
    "O3": ["-O3", *BASE, "-ffp-contract=off"],
}

P = ctypes.POINTER
c_double_p = P(ctypes.c_double)
c_int64_p = P(ctypes.c_int64)


class CModel(ctypes.Structure):
    _fields_ = [("c", c_double_p), ("idx", c_int64_p), ("invm", c_double_p),
                ("pe", c_double_p), ("pc", c_double_p), ("pch", c_double_p),
                ("wf", c_double_p), ("wr", c_double_p)]


class CRun(ctypes.Structure):
    _fields_ = [(k, ctypes.c_double) for k in ("t0", "t_end", "h0", "hmax", "hmin", "rtol",
                                               "dt", "safety", "facmin", "facmax", "beta",
                                               "xtol")]
    _fields_ += [(k, ctypes.c_int64) for k in ("n_ctrl", "events", "sample_rhs", "nbuf",
                                               "nevbuf")]
    _fields_ += [("t", ctypes.c_double), ("h", ctypes.c_double)]
    _fields_ += [(k, ctypes.c_int64) for k in ("status", "steps", "rejected", "nfev", "nsamp",
                                               "nev", "crossings", "locate")]


def dptr(a):
    assert a.dtype == np.float64 and a.flags.c_contiguous
    return a.ctypes.data_as(c_double_p)


def iptr(a):
    assert a.dtype == np.int64 and a.flags.c_contiguous
    return a.ctypes.data_as(c_int64_p)


def cc_version():
    return subprocess.run(["cc", "--version"], capture_output=True, text=True,
                          check=True).stdout.splitlines()[0]


def build(name):
    """Compile reference.c with BUILDS[name] (cached by source, flags and compiler);
    returns (ctypes library, command line)."""
    flags = BUILDS[name]
    src = open(SRC, "rb").read() + open(HDR, "rb").read()
    key = hashlib.sha256(src + " ".join(flags).encode() + cc_version().encode()).hexdigest()
    root = os.environ.get("RATTLE_CACHE_DIR") or tempfile.gettempdir()
    out_dir = os.path.join(root, "c_reference")
    os.makedirs(out_dir, exist_ok=True)
    so = os.path.join(out_dir, f"reference_{key[:16]}.so")
    cmd = ["cc", *flags, "-o", so, SRC, "-lm"]
    if not os.path.exists(so):
        tmp = f"{so}.{os.getpid()}.tmp"
        subprocess.run(["cc", *flags, "-o", tmp, SRC, "-lm"], check=True)
        os.replace(tmp, so)
    lib = ctypes.CDLL(so)
    lib.rc_rhs.argtypes = [ctypes.c_double, c_double_p, c_double_p, P(CModel)]
    lib.rc_rhs.restype = None
    lib.rc_rhs_loop.argtypes = [ctypes.c_int64, ctypes.c_double, c_double_p, c_double_p,
                                P(CModel)]
    lib.rc_rhs_loop.restype = ctypes.c_double
    lib.rc_solve.argtypes = [P(CRun), P(CModel), c_double_p, c_double_p, c_double_p,
                             c_double_p, c_double_p, c_double_p, c_double_p, c_int64_p,
                             c_double_p]
    lib.rc_solve.restype = ctypes.c_int64
    lib.rc_layout.argtypes = [c_int64_p, ctypes.c_int64]
    lib.rc_layout.restype = ctypes.c_int64
    return lib, " ".join(cmd)


class CReference:
    """The C model of one layout: its arrays, the rhs, the rhs loop and the solve."""

    def __init__(self, lib, arr, mr):
        self.lib = lib
        self.arr = {k: np.ascontiguousarray(arr[k]) for k in mr.ARGS}
        self.n = arr["n"]
        a = self.arr
        self.model = CModel(dptr(a["c"]), iptr(a["idx"]), dptr(a["invm"]), dptr(a["pe"]),
                            dptr(a["pc"]), dptr(a["pch"]), dptr(a["wf"]), dptr(a["wr"]))
        self.check_layout(mr)
        self.ev = np.empty((1 << 18, 6))
        self.ev_pair = np.empty(1 << 18, dtype=np.int64)

    def check_layout(self, mr):
        """The C's slot numbers must be monolithic_reference's."""
        want = [mr.N_IDX, mr.B_CAR, mr.I_ND, mr.I_LED, mr.N_C, mr.S_IN0, mr.S_HALF, mr.M_1,
                mr.M_FD, mr.SY_1, mr.SY_5, mr.C_THROTTLE, mr.C_OIL, mr.C_VEH, mr.BR_G1,
                mr.BR_P5, mr.C_SH_G2, mr.T_FRONT, mr.T_REAR]
        got = np.zeros(len(want), dtype=np.int64)
        k = self.lib.rc_layout(iptr(got), len(want))
        if k != len(want) or list(got) != want:
            raise SystemExit(f"c_reference: slots {list(got)} differ from "
                             f"monolithic_reference's {want}")

    def rhs(self, t, y, dy):
        self.lib.rc_rhs(t, dptr(y), dptr(dy), ctypes.byref(self.model))

    def rhs_ns(self, y, nrep):
        """ns per call of a C loop of nrep calls at y (one warm-up call of the loop first)."""
        dy = np.zeros(self.n)
        self.lib.rc_rhs_loop(10, 0.0, dptr(y), dptr(dy), ctypes.byref(self.model))
        t0 = time.perf_counter()
        self.lib.rc_rhs_loop(nrep, 0.0, dptr(y), dptr(dy), ctypes.byref(self.model))
        return (time.perf_counter() - t0) / nrep * 1e9

    def solve(self, y0, setup, t_end, dt, events=True, sample_rhs=True):
        """One run of rc_solve; returns (seconds, CRun, samples t, samples y, records)."""
        r = CRun()
        for k, v in setup.items():
            if not k.startswith("_"):
                setattr(r, k, v)
        r.t_end = t_end
        r.dt = dt
        r.events = int(events)
        r.sample_rhs = int(sample_rhs)
        nbuf = int(math.floor(t_end / dt + 1e-9)) + 3
        r.nbuf = nbuf
        r.nevbuf = self.ev.shape[0]
        y = y0.copy()
        out_t = np.empty(nbuf)
        out_y = np.empty((nbuf, self.n))
        out_dy = np.empty((nbuf, self.n)) if sample_rhs else np.empty((1, self.n))
        cls = np.zeros((6, 2))
        t0 = time.perf_counter()
        status = self.lib.rc_solve(ctypes.byref(r), ctypes.byref(self.model), dptr(y),
                                   dptr(setup["_atol"]), dptr(setup["_rel"]), dptr(out_t),
                                   dptr(out_y), dptr(out_dy), dptr(self.ev),
                                   iptr(self.ev_pair), dptr(cls))
        seconds = time.perf_counter() - t0
        if status != 1:
            raise SystemExit(f"c_reference: rc_solve stopped with status {status} at "
                             f"t = {r.t}")
        m = r.nsamp
        k = min(r.nev, self.ev.shape[0])
        return (seconds, r, out_t[:m].copy(), out_y[:m].copy(),
                (self.ev[:k].copy(), self.ev_pair[:k].copy()), y)


def compare_rhs(lay, mod, cref, states, t, mr):
    """Worst over states of max |C - rattle| / max |rattle| per state group (ledger states
    excluded), and the share of derivatives that are bit-identical."""
    from rattle.core.abi import array_functions
    from rattle.core.system import initial_work

    p = lay.p.copy()
    W = initial_work(lay)
    ds = np.zeros(lay.n_states)
    dc = np.zeros(lay.n_states)
    f = array_functions(mod)[0]
    per = {}
    same = total = 0
    phys = slice(0, lay.ledger)
    for y in states:
        f(t, y, p, ds, W, lay.ix)
        cref.rhs(t, np.ascontiguousarray(y), dc)
        same += int(np.sum(ds[phys] == dc[phys]))
        total += lay.ledger
        for name, sl in mr.groups(lay):
            scale = np.max(np.abs(ds[sl]))
            diff = np.max(np.abs(ds[sl] - dc[sl]))
            per[name] = max(per.get(name, 0.0), diff / scale if scale > 0 else diff)
    return max(per.values()), per, same / total


def median_best(xs):
    return statistics.median(xs), min(xs)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--t-end", type=float, default=0.3)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--nrep", type=int, default=200_000, help="rhs calls per rhs timing")
    ap.add_argument("--builds", default="O2,O2+fma,O3",
                    help="comma-separated builds to time (O2 is always built: the yardstick)")
    args = ap.parse_args()
    import monolithic_reference as mr

    from rattle.core import run as R
    from rattle.core.ixtable import IX
    from rattle.core.model import load_model
    from rattle.core.system import initial_state, initial_work, recorded_signals, tolerances
    from rattle.core.solvers import loop as L
    from rattle.models import builtin

    names = ["O2"] + [b for b in args.builds.split(",") if b and b != "O2"]
    libs = {}
    print(f"compiler: {cc_version()}")
    for name in names:
        libs[name], cmd = build(name)
        print(f"  {name:<7} {cmd}")

    variants = {
        "default": [],
        "peaks off": ["solver.peaks=off"],
        "peaks off, 1 kHz": ["solver.peaks=off", "scenario.sample_rate=1000"],
        "peaks off, 1 kHz, no events": ["solver.peaks=off", "scenario.sample_rate=1000"],
    }
    models = {k: load_model(builtin("reference"), overrides=v) for k, v in variants.items()}
    model = models["default"]
    sv = model.solver
    lay, mod = R.prepare(model)
    loop, _, _ = R.compile_model(mod, sv["method"], lay.ndof)
    arr = mr.build(lay)
    for kb in lay.kernels:  # the C mesh has no gap damping (build does not carry it)
        if kb.spec.cls.name == "gear_mesh" and lay.p[kb.p_off + 7] != 0.0:
            raise SystemExit(f"c_reference: {kb.name} has gap damping, the C has none")
    crefs = {name: CReference(lib, arr, mr) for name, lib in libs.items()}
    cref = crefs["O2"]
    y0 = initial_state(lay)
    nd = lay.ndof
    t_end = args.t_end
    dt = 1.0 / model.scenario["sample_rate"]

    # ---- 1. derivatives
    rng = np.random.default_rng(1)
    print("\n1. derivatives, C against rattle's generated rhs: max |diff| / max |ds| per "
          "state group (worst group), share of bit-identical derivatives")
    checks = [("initial state", [y0], 0.0),
              ("20 states, angles +-1e-4 rad", mr.perturbed(lay, y0, rng, 20, 1e-4), 0.01),
              ("20 states, angles +-3e-3 (contact)", mr.perturbed(lay, y0, rng, 20, 3e-3),
               0.02)]
    worst_all = 0.0
    for label, states, t in checks:
        worst, per, same = compare_rhs(lay, mod, cref, states, t, mr)
        worst_all = max(worst_all, worst)
        print(f"  {label:<36} {worst:.2e}   bit-identical {same:6.1%}")
    if not worst_all <= 1e-12:
        for name, v in per.items():
            print(f"      {name:<12} {v:.2e}")
        raise SystemExit(f"c_reference: the C rhs differs from rattle's by {worst_all:.2e}")

    # ---- 2. the solve
    def framework(name, keep=False):
        m = models[name]
        lay_v, mod_v = R.prepare(m)
        recorded = recorded_signals(lay_v, m.record)
        run = R.Integration(lay_v, mod_v, loop, m.solver, 0.0, t_end,
                            1.0 / m.scenario["sample_rate"], recorded)
        if "no events" in name:
            run.args[9][IX["ncl"]] = 0  # this run's copy of the index table only
        solve = 0.0
        chunks = []
        while True:
            ts = time.perf_counter()
            status = run.advance()
            solve += time.perf_counter() - ts
            if status == L.STATUS_YIELD:
                run.check_progress(True)  # moves the step budget on
            chunk = run.take_chunk()
            if keep:
                chunks.append(chunk)
            if status not in (L.STATUS_BUFFER, L.STATUS_EVENTS_FULL, L.STATUS_YIELD):
                break
        if status != L.STATUS_DONE:
            raise SystemExit(f"rattle stopped with status {status}")
        return solve, run, chunks

    # the loop's settings as rattle's Integration computes them (h0, hmax, hmin, n_ctrl)
    probe = R.Integration(lay, mod, loop, sv, 0.0, t_end, dt,
                          recorded_signals(lay, model.record))
    ctx, cfg = probe.ctx, probe.cfg
    atol, rel = tolerances(lay, sv)
    setup = dict(t0=0.0, h0=float(ctx[L.CTX_H]), hmax=float(ctx[L.CTX_HMAX]),
                 hmin=float(ctx[L.CTX_HMIN]), rtol=float(ctx[L.CTX_RTOL]),
                 safety=float(cfg[L.CFG_SAFETY]), facmin=float(cfg[L.CFG_FACMIN]),
                 facmax=float(cfg[L.CFG_FACMAX]), beta=float(cfg[L.CFG_BETA]),
                 xtol=float(cfg[L.CFG_XTOL]), n_ctrl=int(ctx[L.CTX_NCTRL]),
                 _atol=np.ascontiguousarray(atol), _rel=np.ascontiguousarray(rel))

    _, run, chunks = framework("default", keep=True)
    st = run.istat
    r_t = np.concatenate([c[0][0] for c in chunks])
    r_y = np.concatenate([c[0][1] for c in chunks])
    r_ev = np.concatenate([c[1][0] for c in chunks])
    r_pair = np.concatenate([c[1][1] for c in chunks])
    _, cr, c_t, c_y, (c_ev, c_pair), c_yend = cref.solve(y0, setup, t_end, dt)
    print(f"\n2. the reference launch, {t_end} s, rtol {sv['rtol']:g}, {model.scenario['sample_rate']:g}"
          f" Hz samples, h0 {setup['h0']:.3g} s, hmax {setup['hmax']:.3g} s:")
    print(f"  {'':<24} {'rattle':>10} {'C':>10}")
    rows = [("steps", st[L.ST_STEPS], cr.steps), ("rejected", st[L.ST_REJECTED], cr.rejected),
            ("rhs evaluations", st[L.ST_RHS], cr.nfev),
            ("contact records", st[L.ST_EVENTS], cr.nev),
            ("contact changes", st[L.ST_CROSSINGS], cr.crossings),
            ("locator evaluations", st[L.ST_LOCATE], cr.locate),
            ("samples", len(r_t), cr.nsamp)]
    for label, a, b in rows:
        print(f"  {label:<24} {int(a):>10} {int(b):>10}")
    phys = slice(0, lay.ledger)
    if len(r_t) == len(c_t):
        print(f"  sample times: max |diff| {np.max(np.abs(r_t - c_t)):.2e} s")
        for name, sl in mr.groups(lay):
            if sl.start >= lay.ledger:
                continue
            scale = np.max(np.abs(r_y[:, sl]))
            d = np.max(np.abs(r_y[:, sl] - c_y[:, sl]))
            print(f"  samples {name:<14} max |diff| {d:.2e} (of max |y| {scale:.3g})")
        print(f"  samples bit-identical: {np.mean(r_y[:, phys] == c_y[:, phys]):.1%}")
    if len(r_ev) == len(c_ev) and np.array_equal(r_pair, c_pair):
        cols = ("t_in", "v_in", "t_out", "v_out", "F_peak", "flank")
        diffs = [np.nanmax(np.abs(r_ev[:, j] - c_ev[:, j])) if len(r_ev) else 0.0
                 for j in range(6)]
        print("  contact records, max |diff|: "
              + ", ".join(f"{c} {d:.1e}" for c, d in zip(cols, diffs)))
    else:
        print(f"  contact records differ: {len(r_ev)} rattle, {len(c_ev)} C")
    y_end = run.y.copy()
    print(f"  final state, max |diff| of the physical states: "
          f"{np.max(np.abs(y_end[phys] - c_yend[phys])):.2e}")

    # ---- 3. timing, alternated
    print(f"\n3. timing, {args.repeat} runs each, alternated (median / best)")
    p = lay.p.copy()
    W = initial_work(lay)
    fw_loop = mr._framework_loop(mod.rhs)
    mono_loop = mr._mono_loop()
    margs = mr.rhs_args(arr)
    rhs_states = {"initial state": y0, f"state at {t_end:g} s": y_end}
    cand = ["rattle", "numba monolithic", *(f"C {b}" for b in crefs)]

    def rhs_ns(c, y):
        if c == "rattle":
            return mr.rhs_time_ns(fw_loop, (0.0, y.copy(), p, np.zeros(lay.n_states), W,
                                            lay.ix, nd), nrep=args.nrep, repeat=1)
        if c == "numba monolithic":
            return mr.rhs_time_ns(mono_loop, (0.0, y.copy(), np.zeros(lay.n_states), *margs),
                                  nrep=args.nrep, repeat=1)
        return crefs[c[2:]].rhs_ns(np.ascontiguousarray(y), args.nrep)

    rt = {(s, c): [] for s in rhs_states for c in cand}
    for c in cand:
        for y in rhs_states.values():
            rhs_ns(c, y)  # compile and warm
    for _ in range(args.repeat):
        for s, y in rhs_states.items():
            for c in cand:
                rt[(s, c)].append(rhs_ns(c, y))
    print(f"  rhs alone ({args.nrep} calls in a loop), ns per call:")
    for s in rhs_states:
        base_m, base_b = median_best(rt[(s, "C O2")])
        print(f"    {s}:")
        for c in cand:
            md, b = median_best(rt[(s, c)])
            print(f"      {c:<18} {md:7.1f} / {b:7.1f} ns   / C O2: {md / base_m:5.2f} / "
                  f"{b / base_b:5.2f}")

    # the solves: rattle variants and the C doing the same sampling and event work
    cvar = {  # name -> (build, dt, events, f at samples)
        "C O2, events, f at samples": ("O2", dt, True, True),
        "C O2, events, states only": ("O2", dt, True, False),
        "C O2, 1 kHz, events, f at samples": ("O2", 1e-3, True, True),
        "C O2, 1 kHz, no events, f at samples": ("O2", 1e-3, False, True),
        "C O2, bare (no events, no samples)": ("O2", t_end, False, False),
    }
    for b in crefs:
        if b != "O2":
            cvar[f"C {b}, events, f at samples"] = (b, dt, True, True)
    pairs = [("default", "C O2, events, f at samples"),
             ("peaks off", "C O2, events, f at samples"),
             ("peaks off", "C O2, events, states only"),
             ("peaks off, 1 kHz", "C O2, 1 kHz, events, f at samples"),
             ("peaks off, 1 kHz, no events", "C O2, 1 kHz, no events, f at samples"),
             ("numba monolithic dopri5", "C O2, bare (no events, no samples)")]
    hmax_m = setup["hmax"]

    def mono_solve():
        y = y0.copy()
        t0 = time.perf_counter()
        steps, rej, nfev = mr.dopri5(y, 0.0, t_end, setup["h0"], hmax_m, sv["rtol"], atol,
                                     rel, 0.9, 0.2, 10.0, sv["beta"], *margs)
        return time.perf_counter() - t0, steps, nfev

    def one(name):
        if name in variants:
            s, run, _ = framework(name)
            return s, int(run.istat[L.ST_STEPS]), int(run.istat[L.ST_RHS])
        if name == "numba monolithic dopri5":
            return mono_solve()
        b, d, ev, srhs = cvar[name]
        s, r, *_ = crefs[b].solve(y0, setup, t_end, d, events=ev, sample_rhs=srhs)
        return s, r.steps, r.nfev

    order = [*variants, "numba monolithic dopri5", *cvar]
    for name in order:
        one(name)  # warm
    times = {k: [] for k in order}
    counts = {}
    for _ in range(args.repeat):
        for name in order:
            s, steps, nfev = one(name)
            times[name].append(s)
            counts[name] = (steps, nfev)
    print(f"  whole solve, {t_end} s launch (rattle: solve_time of its compiled loop):")
    print(f"    {'':<40} {'median':>8} {'best':>8}   steps      rhs   ns/step  ns/rhs")
    for name in order:
        md, b = median_best(times[name])
        steps, nfev = counts[name]
        print(f"    {name:<40} {md * 1e3:6.1f}ms {b * 1e3:6.1f}ms {steps:7d} {nfev:8d} "
              f"{md / steps * 1e9:8.0f} {md / nfev * 1e9:7.0f}")
    print("  rattle / C (median / best):")
    rhs_m = {s: median_best(rt[(s, "rattle")]) for s in rhs_states}
    rhs_c = {s: median_best(rt[(s, "C O2")]) for s in rhs_states}
    s0 = "initial state"
    print(f"    per rhs, alone, {s0}: {rhs_m[s0][0] / rhs_c[s0][0]:.2f} / "
          f"{rhs_m[s0][1] / rhs_c[s0][1]:.2f}; at the end state: "
          f"{rhs_m[list(rhs_states)[1]][0] / rhs_c[list(rhs_states)[1]][0]:.2f} / "
          f"{rhs_m[list(rhs_states)[1]][1] / rhs_c[list(rhs_states)[1]][1]:.2f}")
    mono_m = {s: median_best(rt[(s, "numba monolithic")]) for s in rhs_states}
    print(f"    (numba monolithic / C per rhs, {s0}: {mono_m[s0][0] / rhs_c[s0][0]:.2f} / "
          f"{mono_m[s0][1] / rhs_c[s0][1]:.2f})")
    for a, b in pairs:
        ma, ba = median_best(times[a])
        mb, bb = median_best(times[b])
        sa, na = counts[a]
        sb, nb = counts[b]
        paired = statistics.median(x / y for x, y in zip(times[a], times[b]))
        print(f"    {a:<28} / {b:<38} solve {ma / mb:5.2f} / {ba / bb:5.2f} (within a round "
              f"{paired:5.2f})   per step {ma / sa / (mb / sb):5.2f}   steps {sa / sb:5.3f}   "
              f"rhs {na / nb:5.3f}")


if __name__ == "__main__":
    main()
