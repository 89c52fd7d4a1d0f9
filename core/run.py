"""Run a model: build the graph and layout, load the compiled system, integrate chunk by
chunk, write the HDF5 file (if asked) and return the results in memory."""
from dataclasses import dataclass, field
import math
import os
import sys
import time

import numpy as np

from . import loops
from .codegen import compile_system, system_module
from .errors import SolverError
from .graph import build_graph
from .solvers import loop as L
from .system import build_layout, initial_state, initial_work, max_step, tolerances


@dataclass
class RunResult:
    """What a run produced, in memory (the HDF5 file holds the same)."""

    model: object
    layout: object
    time: np.ndarray
    signals: dict  # name -> array
    units: dict
    states: dict
    events: dict  # pair -> dict(time, flank, velocity, impacts_drive, ...)
    stats: dict
    peaks: dict  # signal name -> (max, min) over solver steps, for every block output
    path: str = None
    final_state: np.ndarray = None

    def __getitem__(self, name):
        if name in self.signals:
            return self.signals[name]
        return self.states[name]


def _recorded(lay, record):
    if record == "all":
        return [s for n, s in lay.signals.items()
                if not (n.endswith(".theta") or n.endswith(".x")) or n.startswith("system.")]
    out = []
    for name in record:
        if name not in lay.signals:
            import difflib

            from .errors import ModelError

            close = difflib.get_close_matches(name, list(lay.signals), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ModelError(f"unknown signal {name!r}{hint}", lay.model.file, None, "record")
        out.append(lay.signals[name])
    return out


def prepare(model):
    """Graph, layout and system module of a model (see :func:`compile_model`)."""
    sg = build_graph(model)
    lay = build_layout(sg)
    return lay, system_module(lay)


def compile_model(module, method):
    """Compile (or load from the caches) a system module and the loop of ``method``.

    A loop never compiled on this machine compiles in a second process meanwhile.
    Returns (loop module, seconds, everything loaded from the caches).
    """
    t0 = time.perf_counter()
    background = loops.start_background(method)
    _, system_cached = compile_system(module)
    if background is not None:
        background.wait()
    loop, _, loop_cached = loops.load(method)
    return loop, time.perf_counter() - t0, system_cached and loop_cached


def simulate(model, out=None, progress=False, t_end=None, version=None, log=None):
    """Integrate ``model`` from t_start to t_end; write ``out`` (HDF5) if given.

    The file is first written as ``OUT.part`` and renamed when the run completes, so an
    earlier result of the same name survives a failed run.
    """
    from .. import __version__

    version = version or __version__
    t_wall0 = time.perf_counter()
    sc = model.scenario
    sv = model.solver
    if t_end is not None:
        sc = dict(sc, t_end=t_end)
    lay, mod = prepare(model)
    recorded = _recorded(lay, model.record)
    n = lay.n_states
    y = initial_state(lay)
    p = lay.p.copy()
    W = initial_work(lay)
    loop, compile_s, cached = compile_model(mod, sv["method"])
    K = np.zeros((loop.NK, n))
    atol, rel = tolerances(lay, sv)
    hmax, contact = max_step(lay, sv)
    t0, t1 = sc["t_start"], sc["t_end"]
    if not t1 > t0:
        from .errors import ModelError

        raise ModelError(f"t_end ({t1:g} s) must be after t_start ({t0:g} s)", model.file,
                         None, "scenario.t_end")
    dt = 1.0 / sc["sample_rate"]
    warnings = []
    if sv["method"] == "rk4":
        # a fixed step is the user's choice: honour it, but say when it skips contacts
        h0 = sv["step"]
        if h0 > hmax:
            warnings.append(f"fixed step {h0:g} s exceeds the contact step cap {hmax:g} s "
                            f"(max_step_fraction of the shortest contact); contacts may be "
                            f"missed or unstable")
        hmax = h0
    else:
        h0 = sv["first_step"] or min(hmax, 1e-5 * max(1.0, t1 - t0), dt)
    hmax = min(hmax, t1 - t0)
    ctx = np.zeros(L.NCTX)
    ctx[L.CTX_T] = t0
    ctx[L.CTX_H] = h0
    ctx[L.CTX_TEND] = t1
    ctx[L.CTX_TSAMPLE0] = t0
    ctx[L.CTX_DT] = dt
    ctx[L.CTX_HMAX] = hmax
    ctx[L.CTX_HMIN] = 1e-14 * max(1.0, abs(t1))
    ctx[L.CTX_RTOL] = sv["rtol"]
    ctx[L.CTX_ERROLD] = 1e-4
    ctx[L.CTX_NCTRL] = max(int(np.sum(np.isfinite(atol))), 1)
    istat = np.zeros(L.NSTAT, dtype=np.int64)
    cfg = np.zeros(L.NCFG)
    cfg[L.CFG_SAFETY] = 0.9
    cfg[L.CFG_FACMIN] = 0.2
    cfg[L.CFG_FACMAX] = 5.0
    cfg[L.CFG_CHATTER] = sv["chatter"]
    cfg[L.CFG_XTOL] = sv["event_xtol"]
    cfg[L.CFG_BETA] = 0.0
    cfg[L.CFG_PEAKS] = 1.0
    ncl = len(lay.clearances)
    per_step = int(min(hmax, h0) / dt) + 2 if math.isfinite(hmax) else 2
    nbuf = max(sv["chunk"], 4 * per_step)
    total = int(math.floor((t1 - t0) / dt + 1e-9)) + 1
    nbuf = min(nbuf, total + 2)
    # a step may never span more samples than the buffer holds
    ctx[L.CTX_HMAX] = min(ctx[L.CTX_HMAX], max(nbuf - 3, 1) * dt)
    out_t = np.zeros(nbuf)
    out_y = np.zeros((nbuf, n))
    rec_idx = np.array([s.w_index for s in recorded], dtype=np.int64)
    out_sig = np.zeros((nbuf, len(recorded)))
    nev = max(sv["max_events"], 2 * ncl + 2)
    ev_t = np.zeros(nev)
    ev_pair = np.zeros(nev, dtype=np.int64)
    ev_flank = np.zeros(nev, dtype=np.int64)
    ev_v = np.zeros(nev)
    cl = np.zeros((max(ncl, 1), 6))
    cls = np.zeros((max(ncl, 1), 4))
    peak_max = np.full(lay.nY, -np.inf)
    peak_min = np.full(lay.nY, np.inf)
    ix = lay.ix
    wk = np.zeros((L.NWK, n))
    wc = np.zeros((L.NWC, max(ncl, 1)))
    D = np.zeros((loop.ND, n))
    adv_args = (mod.rhs, mod.clearances, ctx, istat, cfg, y, K, p, W, ix, atol, rel, wk, wc,
                D, out_t, out_y, out_sig, rec_idx, ev_t, ev_pair, ev_flank, ev_v, cl, cls,
                peak_max, peak_min)
    loop.start(mod.rhs, t0, y, p, W, ix, K)
    istat[L.ST_RHS] += 1
    if ncl:
        loop.init_clearances(mod.clearances, t0, y, p, W, ix, cl, cfg, wc)

    writer = None
    part = None
    if out is not None:
        from .results import ResultWriter

        part = str(out) + ".part"
        writer = ResultWriter(part, model, lay, recorded, version, nbuf)
    chunks_t, chunks_y, chunks_s = [], [], []
    events = [[] for _ in range(ncl)]
    bar = None
    for w in warnings:
        print(f"rattle: warning: {w}", file=sys.stderr)
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=t1 - t0, unit="s", unit_scale=False, desc=model.name,
                   bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.3f}/{total:.3f} s "
                   "[{elapsed}<{remaining}]", file=sys.stderr, leave=False)
    t_solve0 = time.perf_counter()
    status = None
    failure = None
    try:
        while True:
            t_before = ctx[L.CTX_T]
            status = loop.advance(*adv_args)
            m = istat[L.ST_NSAMP]
            if status == L.STATUS_BUFFER and m == 0 and ctx[L.CTX_T] == t_before:
                raise RuntimeError("internal error: the solver made no progress")
            k = istat[L.ST_NEV]
            ct, cy, cs = out_t[:m].copy(), out_y[:m].copy(), out_sig[:m].copy()
            chunks_t.append(ct)
            chunks_y.append(cy)
            chunks_s.append(cs)
            if writer:
                writer.append(ct, cy, cs)
                writer.append_events(ev_t[:k], ev_pair[:k], ev_flank[:k], ev_v[:k])
            for j in range(k):
                events[ev_pair[j]].append((ev_t[j], ev_flank[j], ev_v[j]))
            istat[L.ST_NSAMP] = 0
            istat[L.ST_NEV] = 0
            if bar is not None:
                bar.update(ctx[L.CTX_T] - t0 - bar.n)
            if status == L.STATUS_DONE:
                break
            if status < 0:
                i = int(istat[L.ST_FAIL_STATE])
                why = ("step size fell below the minimum" if status == L.STATUS_STEP_TOO_SMALL
                       else "a state became non-finite (NaN or inf)")
                failure = SolverError(
                    f"solver failed at t = {ctx[L.CTX_T]:.9g} s: {why}; worst state: "
                    f"{lay.state_names[i]} = {y[i]:.6g} {lay.state_units[i]}",
                    time=ctx[L.CTX_T], state=lay.state_names[i])
                break
    except KeyboardInterrupt:
        failure = KeyboardInterrupt()
    finally:
        if bar is not None:
            bar.close()
    t_solve = time.perf_counter() - t_solve0
    # a contact still open at the end counts up to the final time
    for c in range(ncl):
        if cl[c, 0] > 0.0:
            cls[c, 2] += ctx[L.CTX_T] - cl[c, 3]
        elif cl[c, 0] < 0.0:
            cls[c, 3] += ctx[L.CTX_T] - cl[c, 3]
    wall = time.perf_counter() - t_wall0
    stats = {
        "method": sv["method"], "rtol": sv["rtol"], "max_step": hmax,
        "shortest_contact": contact if math.isfinite(contact) else None,
        "steps": int(istat[L.ST_STEPS]), "rejected": int(istat[L.ST_REJECTED]),
        "rhs_evaluations": int(istat[L.ST_RHS]), "events": int(istat[L.ST_EVENTS]),
        "event_locator_evaluations": int(istat[L.ST_LOCATE]),
        "solve_time": t_solve, "compile_time": compile_s, "cache": "hit" if cached else "miss",
        "wall_time": wall, "t_final": float(ctx[L.CTX_T]), "states": n,
        "dofs": lay.ndof, "chatter": sv["chatter"], "warnings": "; ".join(warnings),
    }
    peaks = {}
    for kb in lay.kernels:
        for j, o in enumerate(kb.spec.cls.outputs):
            mx, mn = peak_max[kb.y_off + j], peak_min[kb.y_off + j]
            peaks[f"{kb.name}.{o.name}"] = (float(mx), float(mn)) if mx >= mn else (None, None)
    tt = np.concatenate(chunks_t) if chunks_t else np.zeros(0)
    yy = np.concatenate(chunks_y) if chunks_y else np.zeros((0, n))
    ss = np.concatenate(chunks_s) if chunks_s else np.zeros((0, len(recorded)))
    ev = {}
    for c, i in enumerate(lay.clearances):
        arr = np.array(events[c]).reshape(-1, 3)
        ev[lay.kernels[i].name] = {
            "time": arr[:, 0], "flank": arr[:, 1].astype(np.int8), "velocity": arr[:, 2],
            "impacts_drive": int(cls[c, 0]), "impacts_coast": int(cls[c, 1]),
            "time_contact_drive": float(cls[c, 2]), "time_contact_coast": float(cls[c, 3]),
        }
    if writer:
        complete = failure is None
        msg = "complete" if complete else f"failed: {failure}"
        from .analysis import pair_masses

        masses = pair_masses(lay)
        writer.finish(msg, stats, [peaks.get(s.name, (None, None)) for s in recorded],
                      [cls[c] for c in range(ncl)], complete,
                      [masses[lay.kernels[i].name] for i in lay.clearances])
        if complete:
            os.replace(part, out)
    if isinstance(failure, KeyboardInterrupt):
        raise failure
    if failure is not None:
        failure.partial = part
        raise failure
    return RunResult(
        model=model, layout=lay, time=tt,
        signals={s.name: ss[:, j] for j, s in enumerate(recorded)},
        units={**{s.name: s.unit for s in recorded},
               **dict(zip(lay.state_names, lay.state_units))},
        states={nm: yy[:, j] for j, nm in enumerate(lay.state_names)},
        events=ev, stats=stats, peaks=peaks, path=str(out) if out else None, final_state=y.copy())
