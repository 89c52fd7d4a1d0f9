"""Run a model: build the graph and layout, load the compiled system and loop, integrate
chunk by chunk, hand each chunk to the HDF5 writer thread (if a file is asked for), and
return the results.

Timing: ``solve_time`` is the time spent in the compiled loop alone; ``write_time`` the
writer thread's time (it overlaps the solve); ``compile_time`` compiling or loading the
machine code; ``wall_time`` the whole call.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
import logging
import math
import os
from pathlib import Path
import sys
import threading
import time
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from . import abi, loops, plausible
from .codegen import compile_system, compiled_here, plugin_kernel_failure, system_module
from .errors import ModelError, SolverError
from .graph import build_graph
from .jit import entry_point
from .kernelcheck import check_layout
from .model import MAX_SAMPLES, check_samples
from .solvers import loop as L
from .system import (build_layout, contact_durations, initial_state, initial_work, max_step,
                     recorded_signals, tolerances)

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from .model import Model
    from .system import Layout

log = logging.getLogger("rattle")


@dataclass
class RunResult:
    """What a run produced. ``time``, ``signals`` and ``states`` are in memory, or, for a
    run with ``keep=False``, read from its file when first asked for (:class:`FileSeries`)."""

    model: Model
    layout: Layout
    time: NDArray[np.float64]
    signals: Mapping[str, NDArray[np.float64]]  # name -> array
    units: dict[str, str]
    states: Mapping[str, NDArray[np.float64]]
    events: dict[str, dict[str, Any]]  # pair -> dict(time, flank, velocity, impacts_drive, ...)
    stats: dict[str, Any]
    # signal name -> (max, min) over solver steps, for every block output
    peaks: dict[str, tuple[float, float] | tuple[None, None]]
    path: str | None = None
    final_state: NDArray[np.float64] | None = None
    #: what no driveline produces, found after the run (core/plausible.py); [] if nothing
    flags: list[str] | None = None

    def __getitem__(self, name: str) -> NDArray[np.float64]:
        if name in self.signals:
            return self.signals[name]
        return self.states[name]


class FileSeries(Mapping):
    """A read-only mapping name -> array that reads each dataset from a result file on first
    access (and keeps it)."""

    def __init__(self, path: str, group: str, names: Iterable[str]) -> None:
        self._path, self._group, self._names = path, group, list(names)
        self._read: dict[str, NDArray[np.float64]] = {}

    def __getitem__(self, name: str) -> NDArray[np.float64]:
        if name in self._read:
            return self._read[name]
        if name not in self._names:
            raise KeyError(name)
        import h5py

        from .results import _split

        head, tail = _split(name)
        with h5py.File(self._path, "r") as f:
            value = f[f"{self._group}/{head}/{tail}"][()]
        self._read[name] = value
        return value

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


def prepare(model):
    """Graph, layout and system module of a model (see :func:`compile_model`); a plugin
    kernel new to this machine is first checked for writes and reads outside its arrays
    (:mod:`rattle.core.kernelcheck`)."""
    sg = build_graph(model)
    lay = build_layout(sg)
    module = system_module(lay)
    t0 = time.perf_counter()
    check_layout(lay)
    lay.check_time = time.perf_counter() - t0  # mostly compiling the kernels: compile_time
    return lay, module


def compile_model(module, method, dofs):
    """Compile (or load from the caches) a system module and the loop of ``method``.

    A loop never compiled on this machine compiles in a second process meanwhile.
    Returns (loop module, seconds, everything loaded from the caches).
    """
    t0 = time.perf_counter()
    if compiled_here(module) and method in loops.loaded():
        return loops.load(method)[0], time.perf_counter() - t0, True  # a later run
    from . import cocompile, compiletime

    background = loops.start_background(method)
    system_new = not cocompile.done_marker(module).exists()
    # what is new, for the notice: nothing to read on the common path, a cache hit
    kernels = len(cocompile.uncompiled(module)) if system_new else 0
    lines = Path(module.__file__).read_text().count("\n") if system_new else 0
    estimate = compiletime.base_estimate(kernels, lines, system_new, background is not None)
    # a cache hit takes well under a second; say what the wait is when it is a compile
    notice = threading.Timer(1.0, log.info, (compiletime.describe(
        kernels, dofs, system_new, background is not None, estimate * compiletime.factor()),))
    notice.daemon = True
    notice.start()
    try:
        # the loop's compile takes a core: the system's then gets a helper only on a third
        _, system_cached = compile_system(module, busy=0 if background is None else 1)
    finally:
        notice.cancel()
    if background is not None:
        try:
            background.wait(timeout=600)
        except Exception:  # stuck or interrupted: compile here instead
            background.kill()
    loop, _, loop_cached = loops.load(method)
    seconds = time.perf_counter() - t0
    if system_new or background is not None:
        compiletime.learn(estimate, seconds)
    log.debug(f"system {'loaded from the cache' if system_cached else 'compiled'}, loop "
              f"{method} {'loaded' if loop_cached else 'compiled'}: {seconds:.2f} s "
              f"(estimated {estimate * compiletime.factor():.1f} s)")
    return loop, seconds, system_cached and loop_cached


#: steps the compiled loop takes before it returns to Python to have its progress checked
STEP_BUDGET = 200_000

#: bytes of one chunk of samples (time, signals, states) at most: a model of many
#: recorded series gets shorter chunks, so that the loop's buffers, the copies handed to the
#: writer and the writer's queue stay a few of these whatever the model's size (4096
#: samples of the reference model's 172 series are 5.6 MB)
CHUNK_BYTES = 32 << 20

#: samples per chunk at least (HDF5 stores and compresses a chunk of each dataset per call:
#: shorter ones cost more per sample than they save in memory)
MIN_CHUNK = 256

#: bytes of chunks waiting in the writer's queue at most (and never more than 4 chunks)
QUEUE_BYTES = 64 << 20


def _acting_on(lay, state_name):
    """' (body c; acted on by m, s)': the blocks connected to the body of a DOF state."""
    body = state_name.rsplit(".", 1)[0]
    acting = [n for n, spec in lay.model.blocks.items() if body in spec.connect.values()]
    if body not in lay.model.blocks or not acting:
        return ""
    return f" (body {body!r}, acted on by {', '.join(acting)})"


class Integration:
    """The arrays of one run of the compiled loop (see solvers/loop.py for their layout)."""

    def __init__(self, lay, mod, loop, sv, t0, t1, dt, recorded):
        n = lay.n_states
        self.lay, self.mod, self.loop = lay, mod, loop
        self.warnings = []
        self.y = initial_state(lay)
        self.p = lay.p.copy()
        self.W = initial_work(lay)
        self.K = np.zeros((2 * loop.NK, n))  # the step's stages, then a sub-step's
        atol, rel = tolerances(lay, sv)
        h0, hmax = self._first_step(lay, sv, t0, t1, dt)
        per_step = int(min(hmax, h0) / dt) + 2 if math.isfinite(hmax) else 2
        total = int(math.floor((t1 - t0) / dt + 1e-9)) + 1
        self.n_samples = total
        width = 8 * (1 + n + len(recorded))  # bytes of one sample
        chunk = min(sv["chunk"], max(MIN_CHUNK, CHUNK_BYTES // width))
        nbuf = min(max(chunk, 4 * per_step), total + 2)
        self.hmax = hmax
        self.ctx = self._context(sv, t0, t1, dt, h0, min(hmax, max(nbuf - 3, 1) * dt), atol)
        self.cfg = self._config(sv)
        self.max_steps = sv["max_steps"]
        self.t_stored = t0  # time of the last sample handed to the writer
        self.t0, self.t1 = t0, t1
        self._progress = (t0, 0)  # (t, steps) at the last check
        self.istat = np.zeros(L.NSTAT, dtype=np.int64)
        rec_idx = self._buffers(lay, sv, nbuf, recorded)
        D = np.zeros((loop.ND, n))
        rhs = abi.Compiled(mod.rhs, abi.RHS_SIG)
        clearances = abi.Compiled(mod.clearances, abi.CLEARANCES_SIG)
        self.args = (rhs, clearances, self.ctx, self.istat, self.cfg, self.y, self.K, self.p,
                     self.W, lay.ix, atol, rel, self.wk, self.wc, D, self.out_t, self.out_y,
                     self.out_sig, rec_idx, self.ev, self.ev_pair, self.cl, self.cls,
                     self.peak_max, self.peak_min)
        # the loop is called every chunk with these same arrays: its overload is chosen once,
        # for this tuple (the entry point does not check the types of what it is given)
        self._entry = (self.args, entry_point(loop.advance, self.args))
        self._start(rhs, clearances, t0)

    def _first_step(self, lay, sv, t0, t1, dt):
        """(first step, step cap) in s; sets ``contact`` (the shortest contact's duration)
        and warns of a fixed rk4 step that skips contacts."""
        hmax, contact = max_step(lay, sv)
        self.contact = contact
        if sv["method"] == "rk4":
            # a fixed step is the user's choice: honour it, but say when it skips contacts
            h0 = sv["step"]
            if (t1 - t0) / h0 > sv["max_steps"]:
                raise ModelError(f"a fixed step of {h0:g} s takes {(t1 - t0) / h0:.3g} steps "
                                 f"for {t1 - t0:g} s, more than solver.max_steps = "
                                 f"{sv['max_steps']:.3g}", lay.model.file, None, "solver.step")
            limit = min(hmax, 0.2 * contact)
            if h0 > limit:
                self.warnings.append(
                    f"fixed step {h0:g} s exceeds {limit:g} s (0.2 of the shortest contact, "
                    f"{contact:g} s, or the step cap); contacts may be missed or unstable")
            hmax = h0
        else:
            h0 = sv["first_step"] or min(hmax, 1e-5 * max(1.0, t1 - t0), dt)
        return h0, min(hmax, t1 - t0)

    @staticmethod
    def _context(sv, t0, t1, dt, h0, hmax, atol):
        """The loop's context (solvers/loop.py CTX_*); ``hmax``: a step never spans more
        samples than the buffer holds."""
        ctx = np.zeros(L.NCTX)
        ctx[L.CTX_T] = t0
        ctx[L.CTX_H] = h0
        ctx[L.CTX_TEND] = t1
        ctx[L.CTX_TSAMPLE0] = t0
        ctx[L.CTX_DT] = dt
        ctx[L.CTX_HMAX] = hmax
        ctx[L.CTX_HMIN] = 1e-14 * max(1.0, abs(t1))
        ctx[L.CTX_RTOL] = sv["rtol"]
        ctx[L.CTX_LOG_ERROLD] = L.LOG_ERR_MIN  # log err_old of the PI controller
        ctx[L.CTX_NCTRL] = max(int(np.sum(np.isfinite(atol))), 1)
        ctx[L.CTX_STEP_BUDGET] = STEP_BUDGET  # absolute: the step count of the first yield
        return ctx

    @staticmethod
    def _config(sv):
        """The loop's settings (solvers/loop.py CFG_*)."""
        cfg = np.zeros(L.NCFG)
        cfg[L.CFG_SAFETY] = 0.9
        cfg[L.CFG_FACMIN] = 0.2
        cfg[L.CFG_FACMAX] = 10.0
        cfg[L.CFG_XTOL] = sv["event_xtol"]
        cfg[L.CFG_BETA] = sv["beta"]
        cfg[L.CFG_PEAKS] = 1.0 if sv["peaks"] == "on" else 0.0
        return cfg

    def _buffers(self, lay, sv, nbuf, recorded):
        """Sets the sample, record, clearance, peak and work buffers (``out_t``, ``out_y``,
        ``out_sig``, ``ev``, ``ev_pair``, ``cl``, ``cls``, ``peak_max``, ``peak_min``,
        ``wk``, ``wc``); returns the W index of each recorded signal."""
        n, ncl = lay.n_states, len(lay.clearances)
        # the sample and record buffers are only read up to the rows the loop wrote
        # (istat[ST_NSAMP], istat[ST_NEV]): left unset, they cost no memset per run (the
        # record buffer alone is 3 MB)
        self.out_t = np.empty(nbuf)
        self.out_y = np.empty((nbuf, n))
        self.out_sig = np.empty((nbuf, len(recorded)))
        nev = max(sv["max_events"], 3 * ncl + 2)
        self.ev = np.empty((nev, L.NEVC))  # contact records (loop.EV_*)
        self.ev_pair = np.empty(nev, dtype=np.int64)
        self.cl = np.zeros((max(ncl, 1), L.NCLC))
        self.cls = np.zeros((max(ncl, 1), 2))  # time in contact, drive and coast flank
        self.peak_max = np.full(lay.nY, -np.inf)
        self.peak_min = np.full(lay.nY, np.inf)
        self.wk = np.zeros((L.NWK, n))
        self.wc = np.zeros((L.NWC, max(ncl, 1)))
        return np.array([s.w_index for s in recorded], dtype=np.int64)

    def _start(self, rhs, clearances, t0):
        """f(t0, y0) into the first stage, the clearances' regions at t0; a kernel that
        raised fails the run. Keeps the ledger and the speeds at the start (plausibility)."""
        lay, loop = self.lay, self.loop
        loop.start(rhs, t0, self.y, self.p, self.W, lay.ix, self.K)
        self.istat[L.ST_RHS] += 1
        if lay.clearances:
            loop.init_clearances(clearances, t0, self.y, self.p, self.W, lay.ix, self.cl,
                                 self.cfg, self.wc)
        if self.W[-1] != 0.0:
            self.istat[L.ST_FAIL_STATE] = int(self.W[-1]) - 1
            raise self.failure(L.STATUS_KERNEL_ERROR)
        # for the plausibility of the result: the ledger at the start, the fastest speeds
        self.energy_start = self.W[lay.w_sys:lay.w_sys + 4].copy()
        self.peak_speed = np.abs(self.y[lay.ndof:2 * lay.ndof])

    def advance(self):
        """Integrate until the buffers fill or the run ends; returns the loop's status."""
        args, entry = self._entry
        if args is not self.args:  # replaced by a caller: type the new arguments
            self._entry = (self.args, entry_point(self.loop.advance, self.args))
            args, entry = self._entry
        return entry(*args)

    def check_progress(self, yielded):
        """A SolverError if the run has taken more than ``solver.max_steps`` steps, or (at
        a yield, every STEP_BUDGET steps) would need more at the pace of the steps since
        the last yield (a collapsed step size); else None."""
        t = float(self.ctx[L.CTX_T])
        steps = int(self.istat[L.ST_STEPS] + self.istat[L.ST_REJECTED])
        if yielded:
            self.ctx[L.CTX_STEP_BUDGET] = steps + STEP_BUDGET  # the next yield
        if not yielded and steps <= self.max_steps:
            return None
        t_last, steps_last = self._progress
        self._progress = (t, steps)
        h_mean = (t - t_last) / max(steps - steps_last, 1)
        needed = max(steps, steps + ((self.t1 - t) / h_mean if h_mean > 0 else math.inf))
        counts = self.wk[L.WK_WORST]
        i = int(np.argmax(counts)) if counts.any() else -1  # since the last check
        counts[:] = 0.0
        if needed <= self.max_steps:
            return None
        lay = self.lay
        if i < 0:  # a fixed step: no error estimate names a state
            return SolverError(
                f"the run took {steps} steps by t = {t:.9g} s and needs {needed:.3g}, more "
                f"than solver.max_steps = {self.max_steps:.3g}: a larger step, or raise "
                f"solver.max_steps", time=t, state="")
        name = lay.state_names[i]
        durations = contact_durations(lay)
        hint = ""
        if durations:
            pair = min(durations, key=durations.get)
            hint = (f"; the shortest contact is {pair}'s, pi sqrt(m_eq / k) = "
                    f"{durations[pair]:.3g} s")
        why = (f"the step size collapsed near t = {t:.9g} s: the last {steps - steps_last} "
               f"steps were {h_mean:.3g} s on average, so the run would need {needed:.3g} "
               f"steps in all" if steps <= self.max_steps else
               f"the run took {steps} steps by t = {t:.9g} s ({h_mean:.3g} s on average)")
        return SolverError(
            f"{why} (more than solver.max_steps = {self.max_steps:.3g}). The state that limits the "
            f"step most often is {name}{_acting_on(lay, name)}{hint}. Look for a stiffness too "
            f"high for its inertia, or raise solver.max_steps", time=t, state=name)

    def take_chunk(self):
        """Copies of the samples and events of the last chunk; empties the buffers."""
        m = int(self.istat[L.ST_NSAMP])
        k = int(self.istat[L.ST_NEV])
        samples = (self.out_t[:m].copy(), self.out_y[:m].copy(), self.out_sig[:m].copy())
        nd = self.lay.ndof
        if m and nd:
            np.fmax(self.peak_speed, np.max(np.abs(samples[1][:, nd:2 * nd]), axis=0),
                    out=self.peak_speed)
        events = (self.ev[:k].copy(), self.ev_pair[:k].copy())
        self.istat[L.ST_NSAMP] = 0
        self.istat[L.ST_NEV] = 0
        return samples, events

    def failure(self, status):
        i = int(self.istat[L.ST_FAIL_STATE])
        t = self.ctx[L.CTX_T]
        if status == L.STATUS_KERNEL_ERROR:
            kb = self.lay.kernels[i]
            return SolverError(
                f"block {kb.name!r} ({kb.spec.cls.name}) raised an exception in its compiled "
                f"kernel near t = {t:.9g} s (numba printed it above, as 'Exception ignored'; "
                f"kernels decorated with rattle.core.jit.jit give inf/nan instead of raising "
                f"on a division by zero)",
                time=t, state=kb.name)
        why = ("step size fell below the minimum" if status == L.STATUS_STEP_TOO_SMALL
               else "a state became non-finite (NaN or inf)")
        lay = self.lay
        return SolverError(f"solver failed at t = {t:.9g} s: {why}; worst state: "
                           f"{lay.state_names[i]} = {self.y[i]:.6g} {lay.state_units[i]}"
                           f"{_acting_on(lay, lay.state_names[i])}",
                           time=t, state=lay.state_names[i])

    def plausibility_flags(self, rtol):
        """What no driveline produces in this finished run (core/plausible.py): the fastest
        speed of every DOF over the samples and the final state, and the energy ledger
        from the first state to the last (the system's energies by one more evaluation
        of the right-hand side, at the final state)."""
        lay = self.lay
        self.loop.start(self.args[0], self.ctx[L.CTX_T], self.y, self.p, self.W, lay.ix,
                        self.K)
        end = self.W[lay.w_sys:lay.w_sys + 4]
        peak = np.maximum(self.peak_speed, np.abs(self.y[lay.ndof:2 * lay.ndof]))
        return plausible.result_flags(lay, peak, self.energy_start, end, rtol)

    def close_contacts(self):
        """A contact still open at the end counts up to the final time."""
        t = self.ctx[L.CTX_T]
        for c in range(len(self.lay.clearances)):
            if self.cl[c, L.CL_REGION] > 0.0:
                self.cls[c, 0] += t - self.cl[c, L.CL_T_REGION]
            elif self.cl[c, L.CL_REGION] < 0.0:
                self.cls[c, 1] += t - self.cl[c, L.CL_T_REGION]

    def open_contacts(self):
        """The records (rows of loop.EV_* columns) of the contacts still closed where the
        run stopped, however it stopped (exit time and Xdot NaN), and their elements."""
        rows, pairs = [], []
        for c in range(len(self.lay.clearances)):
            region = self.cl[c, L.CL_REGION]
            if region == 0.0:
                continue
            row = np.full(L.NEVC, np.nan)
            row[L.EV_T_IN] = self.cl[c, L.CL_T_IN]
            row[L.EV_V_IN] = self.cl[c, L.CL_V_IN]
            row[L.EV_F_PEAK] = self.loop._peak_force(c, self.cl)
            row[L.EV_FLANK] = region
            rows.append(row)
            pairs.append(c)
        return np.array(rows).reshape(-1, L.NEVC), np.array(pairs, dtype=np.int64)

    def peaks(self):
        out = {}
        for kb in self.lay.kernels:
            for j, o in enumerate(kb.spec.cls.outputs):
                mx, mn = self.peak_max[kb.y_off + j], self.peak_min[kb.y_off + j]
                out[f"{kb.name}.{o.name}"] = (float(mx), float(mn)) if mx >= mn else (None, None)
        return out


def _progress_bar(model, t0, t1):
    from tqdm import tqdm

    return tqdm(total=t1 - t0, unit="s", unit_scale=False, desc=model.name,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.3f}/{total:.3f} s "
                "[{elapsed}<{remaining}]", file=sys.stderr, leave=False)


def _integrate(run, model, t0, t1, progress, keep_signals, keep_states, chunks, events,
               writer, part):
    """The chunk loop: integrate, hand each chunk to the writer, keep what is asked.
    Returns (seconds in the compiled loop, failure or None)."""
    bar = _progress_bar(model, t0, t1) if progress else None
    t_solve = 0.0

    handed = []  # [number, chunk, kept]: the chunk being handed over, until the writer has it
    taken = [0]  # chunks taken from the loop's buffers so far

    def store():
        """Hand the chunk in the buffers (or one a Ctrl-C cut short) to the writer and the
        kept lists, each exactly once (the writer ignores a chunk number it has); the
        writer's error, or None."""
        if not handed:
            handed.append([taken[0], run.take_chunk(), False])
            taken[0] += 1
        seq, (samples, evs), kept = handed[0]
        if not kept:
            new = [[] for _ in events]
            for row, pair in zip(*evs):
                new[pair].append(row)
            if keep_signals:
                chunks.append(samples if keep_states else (samples[0], None, samples[2]))
            for pair, rows in enumerate(new):
                events[pair].extend(rows)
            handed[0][2] = True
        if writer:
            writer.submit(samples, evs, seq=seq)
        handed.clear()
        if len(samples[0]):
            run.t_stored = float(samples[0][-1])
        return writer.error if writer else None

    try:
        while True:
            t_before = run.ctx[L.CTX_T]
            ts = time.perf_counter()
            status = run.advance()
            t_solve += time.perf_counter() - ts
            if (status == L.STATUS_BUFFER and run.istat[L.ST_NSAMP] == 0
                    and run.ctx[L.CTX_T] == t_before):
                raise RuntimeError("internal error: the solver made no progress")
            failure = run.check_progress(status == L.STATUS_YIELD)
            error = store()
            if error is not None:
                return t_solve, _write_failure(part, error, run)
            if bar is not None:
                bar.update(run.ctx[L.CTX_T] - t0 - bar.n)
            if failure is not None:
                return t_solve, failure
            if status == L.STATUS_DONE:
                return t_solve, None
            if status < 0:
                return t_solve, run.failure(status)
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM as the command line raises it
        # the chunk computed before the interrupt is kept: the file reaches what the
        # counters of impacts and contact times count
        try:
            store()
        except KeyboardInterrupt:  # a second Ctrl-C: stop at once
            pass
        return t_solve, exc.with_traceback(None)
    finally:
        if bar is not None:
            bar.close()


def _write_failure(part, error, run):
    from .results import DiskFull

    t = run.ctx[L.CTX_T]
    if isinstance(error, DiskFull):
        return SolverError(f"the disk is full, or the file-size limit is reached: {error}",
                           time=t, state="")
    return SolverError(f"writing {part} failed at t = {t:.6g} s: {type(error).__name__}: "
                       f"{error}", time=t, state="")


def _stats(run, sv, lay, t_solve, write_s, compile_s, cached, t_wall0):
    return {
        "method": sv["method"], "rtol": sv["rtol"], "max_step": run.hmax,
        "shortest_contact": run.contact if math.isfinite(run.contact) else None,
        "steps": int(run.istat[L.ST_STEPS]), "rejected": int(run.istat[L.ST_REJECTED]),
        "rhs_evaluations": int(run.istat[L.ST_RHS]), "events": int(run.istat[L.ST_EVENTS]),
        "event_locator_evaluations": int(run.istat[L.ST_LOCATE]),
        "contact_changes": int(run.istat[L.ST_CROSSINGS]),
        "solve_time": t_solve, "write_time": write_s, "compile_time": compile_s,
        "cache": "hit" if cached else "miss", "wall_time": time.perf_counter() - t_wall0,
        "t_final": float(run.ctx[L.CTX_T]), "states": lay.n_states, "dofs": lay.ndof,
        "impact_energy": sv["impact_energy"], "beta": sv["beta"], "speed_error": sv["speed_error"],
        "ledger_error": sv["ledger_error"], "max_step_fraction": sv["max_step_fraction"],
        "peaks": sv["peaks"], "warnings": "; ".join(run.warnings),
    }


def _finalize(finalize, part, lay):
    """Run the caller's finishing step on the closed .part; on failure, warn and go on."""
    try:
        finalize(part, lay)
    except (OSError, ValueError, KeyError) as exc:
        log.warning(f"warning: the finishing step of {part} failed ({exc}); the run's "
                    f"data are complete")


def _store_open_contacts(run, events, writer):
    """The records of the contacts closed at the end, kept and handed to the writer."""
    rows, pairs = run.open_contacts()
    for row, c in zip(rows, pairs):
        events[c].append(row)
    if writer is not None and len(pairs) and writer.error is None:
        lay = run.lay
        empty = (np.zeros(0), np.zeros((0, lay.n_states)), np.zeros((0, run.out_sig.shape[1])))
        writer.submit(empty, (rows, pairs))


def _counts(records):
    """The scalar entries of one element's contact records (its counts and constants)."""
    return {k: v for k, v in records.items() if np.ndim(v) == 0}


def _contact_records(lay, events, cls, e_min):
    """{pair: its contact records (impacts.COLUMNS) and counts} from the loop's rows."""
    from . import impacts
    from .system import pair_masses

    masses = pair_masses(lay)
    out = {}
    for c, i in enumerate(lay.clearances):
        name = lay.kernels[i].name
        arr = np.array(events[c]).reshape(-1, L.NEVC)
        rec = {col: arr[:, j] for j, col in enumerate(impacts.COLUMNS)}  # = loop.EV_*
        rec["flank"] = rec["flank"].astype(np.int8)
        rec.update(impacts.counts(rec, masses[name], e_min))
        rec.update({"time_contact_drive": float(cls[c, 0]),
                    "time_contact_coast": float(cls[c, 1]), "m_eq": masses[name],
                    "impact_energy_threshold": e_min})
        out[name] = rec
    return out


def _series(chunks, out, lay, recorded, keep_signals, keep_states):
    """(time, signals, states) of a finished run: joined from the kept chunks, or read
    lazily from the file (FileSeries) for what was not kept."""
    def joined(k, width):
        return np.concatenate([c[k] for c in chunks]) if chunks else np.zeros((0, width))

    if keep_signals:
        tt = np.concatenate([c[0] for c in chunks]) if chunks else np.zeros(0)
        ss = joined(2, len(recorded))
        signals = {s.name: ss[:, j] for j, s in enumerate(recorded)}
    else:
        import h5py

        with h5py.File(out, "r") as f:
            tt = f["time"][()]
        signals = FileSeries(str(out), "signals", [s.name for s in recorded])
    if keep_states:
        yy = joined(1, lay.n_states)
        states = {nm: yy[:, j] for j, nm in enumerate(lay.state_names)}
    else:
        states = FileSeries(str(out), "states", lay.state_names) if out is not None else {}
    return tt, signals, states


def _scenario(model, t_end, max_samples):
    """The effective scenario (``--t-end`` applied), checked: t_end after t_start, no more
    samples than ``max_samples``; an error names the --t-end or the model's scenario."""
    sc = dict(model.scenario)
    if t_end is not None:
        sc["t_end"] = t_end
    t0, t1 = sc["t_start"], sc["t_end"]
    where = (("--t-end", None, None) if t_end is not None else
             (model.file, model.lines.get("scenario"), "scenario.t_end"))
    if not t1 > t0:
        raise ModelError(f"t_end ({t1:g} s) must be after t_start ({t0:g} s)", *where)
    too_many = check_samples(sc, max_samples)
    if too_many:
        raise ModelError(too_many, *where)
    return sc


def _compile(lay, mod, method):
    """(loop, compile time, cache hit) of the system; a plugin kernel that numba cannot
    compile is reported as the plugin's error (block, file, numba's first lines)."""
    try:
        loop, compile_s, cached = compile_model(mod, method, lay.ndof)
    except Exception as exc:
        culprit = plugin_kernel_failure(lay, exc)
        if culprit is None:
            raise
        raise culprit from None
    return loop, compile_s + lay.check_time, cached


def _open_writer(part, model, lay, recorded, version, compression, sc, run):
    """The result writer of ``part``, its thread started with a queue of at most
    QUEUE_BYTES of chunks (and 4)."""
    from .results import DiskFull, ResultWriter

    try:
        writer = ResultWriter(part, model, lay, recorded, version, run.out_t.size,
                              compression, scenario=sc, n_samples=run.n_samples)
    except OSError as exc:  # DiskFull before the header, or the file refused
        raise (_write_failure(part, exc, run) if isinstance(exc, DiskFull) else
               SolverError(f"cannot create {part}: {exc}")) from None
    chunk_bytes = run.out_t.size * 8 * (1 + lay.n_states + len(recorded))
    writer.start(depth=max(1, min(4, QUEUE_BYTES // chunk_bytes)))
    return writer


def _close_file(writer, part, out, failure, run, stats, peaks, recorded, ev, finalize):
    """Finish ``part`` (its last samples, the run's attributes, complete or not) and, if
    the run completed, the caller's finishing step and the rename to ``out``; returns the
    run's failure (a file that cannot take its last attributes is one)."""
    lay = run.lay
    complete = failure is None
    status = ("complete" if complete else
              f"interrupted at t = {run.t_stored:.6g} s"
              if isinstance(failure, KeyboardInterrupt) else f"failed: {failure}")
    try:
        if writer.broken:
            raise writer.error  # HDF5 failed: touch the file no more
        writer.finish(status, stats, [peaks.get(s.name, (None, None)) for s in recorded],
                      [_counts(ev[lay.kernels[i].name]) for i in lay.clearances], complete)
    except Exception as exc:  # the file cannot take its last attributes (disk)
        return failure or _write_failure(part, exc, run)
    if complete:
        if finalize is not None:
            _finalize(finalize, part, lay)
        os.replace(part, out)
    return failure


def simulate(model: Model, out: str | os.PathLike[str] | None = None, progress: bool = False,
             t_end: float | None = None, version: str | None = None,
             keep: bool | Literal["signals"] = True,
             compression: Literal["gzip", "lzf", "none"] | None = None,
             record: Iterable[str] | None = None, max_samples: float | None = MAX_SAMPLES,
             finalize: Callable[[str, Layout], object] | None = None) -> RunResult:
    """Integrate ``model`` from t_start to t_end; write ``out`` (HDF5) if given.

    The file is first written as ``OUT.part`` and renamed when the run completes, so an
    earlier result of the same name survives a failed run. ``keep=False`` (with ``out``)
    keeps no copy of the samples in memory: the result's signals and states are read from
    the file when asked for, and the memory stays flat however long the run.
    ``keep="signals"`` keeps the recorded signals but not the state vector (a sweep's
    worker: its metrics need a few signals of a long run).
    ``compression``: ``gzip`` (level 1, the default), ``lzf`` or ``none``. ``record``
    replaces the model's list of recorded signals (names; unknown ones are ignored).
    ``max_samples``: refuse a run that would write more samples (None: no limit).
    ``finalize(part, layout)`` is called on the finished, closed ``OUT.part`` before it is
    renamed (``rattle run`` adds its windowed metrics there): what it writes is never in a
    file named OUT unless it completed; if it raises, a warning says so and the run's file
    is renamed as it was.
    """
    from .. import __version__

    version = version or __version__
    # without a file, everything stays in memory whatever ``keep`` says
    keep_signals = keep is not False or out is None
    keep_states = keep is True or (keep is False and out is None)
    t_wall0 = time.perf_counter()
    sc = _scenario(model, t_end, max_samples)
    sv = model.solver
    t0, t1 = sc["t_start"], sc["t_end"]
    lay, mod = prepare(model)
    recorded = (recorded_signals(lay, model.record) if record is None
                else [lay.signals[n] for n in record if n in lay.signals])
    loop, compile_s, cached = _compile(lay, mod, sv["method"])
    run = Integration(lay, mod, loop, sv, t0, t1, 1.0 / sc["sample_rate"], recorded)

    writer = part = None
    chunks: list[Any] = []
    events: list[list[Any]] = [[] for _ in lay.clearances]
    failure = None
    t_solve = write_s = 0.0
    try:
        if out is not None:
            part = str(out) + ".part"
            writer = _open_writer(part, model, lay, recorded, version, compression, sc, run)
        for w in run.warnings:
            log.warning(f"warning: {w}")
        t_solve, failure = _integrate(run, model, t0, t1, progress, keep_signals,
                                      keep_states, chunks, events, writer, part)
        run.close_contacts()
        _store_open_contacts(run, events, writer)
        ev = _contact_records(lay, events, run.cls, sv["impact_energy"])
        if writer:
            error = writer.drain()
            write_s = writer.write_time
            if error is not None and failure is None:
                failure = _write_failure(part, error, run)
        stats = _stats(run, sv, lay, t_solve, write_s, compile_s, cached, t_wall0)
        flags = run.plausibility_flags(sv["rtol"]) if failure is None else None
        stats["plausibility"] = ("not checked: the run did not finish" if flags is None
                                 else "; ".join(flags) or "ok")
        peaks = run.peaks()
        if writer:
            failure = _close_file(writer, part, out, failure, run, stats, peaks, recorded,
                                  ev, finalize)
    finally:
        if writer is not None:
            writer.close()
    if isinstance(failure, KeyboardInterrupt):
        failure.partial = part  # type: ignore[attr-defined]
        raise failure
    if failure is not None:
        failure.partial = part
        # after a failed HDF5 write the process should end (results._BROKEN)
        failure.fatal = writer is not None and writer.broken
        raise failure
    units = {**{s.name: s.unit for s in recorded}, **dict(zip(lay.state_names, lay.state_units))}
    tt, signals, states = _series(chunks, out, lay, recorded, keep_signals, keep_states)
    return RunResult(model=model, layout=lay, time=tt, signals=signals, units=units,
                     states=states, events=ev, stats=stats, peaks=peaks,
                     path=str(out) if out else None, final_state=run.y.copy(), flags=flags)
