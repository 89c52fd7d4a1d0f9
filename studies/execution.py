"""The worker side of ``rattle sweep``: one run with its metrics, and the executors
(dask.distributed or a process pool) behind one small interface.

Execution: the client compiles the model's topology once (a tiny run fills numba's on-disk
cache); each worker process then loads the machine code from that cache once, and every
run after that only loads the model and integrates. Workers return small dicts (metrics,
status, times, error text, optional series); they never touch the archive.

A run ends in one of three states: ``ok``; ``failed``, the model's own error (bad input of
that run, a solver failure: running it again gives the same error, so ``--resume`` keeps
it); ``lost``, the infrastructure's (the worker process died under it: killed, out of
memory, a crashed plugin; a lost connection to a dask worker or scheduler: dask's
KilledWorker or CommError). A lost run is not a model failure: ``--resume`` runs it again.

When a process-pool worker dies, the pool is broken and every run in flight on it comes back
lost: the study starts a new pool and runs those suspects one at a time, so that a run that
kills its worker again is the one recorded lost and the others finish normally. After
:data:`MAX_BREAKS` deaths in a row without one finished run in between, the study stops
(the archive keeps what finished; ``--resume`` continues). dask restarts its own workers
and retries a task whose worker died (``distributed.scheduler.allowed-failures``); the run
is recorded lost when dask gives up on it (KilledWorker).

Stopping: Ctrl-C (SIGINT) and ``kill`` (SIGTERM) stop a study the same way (see
:class:`StopSignals`): no new run is submitted, the rows written so far stay in the flushed
``.part`` archive, every worker process is terminated at once (the process pool's workers;
the embedded dask cluster's workers and nannies) and ``rattle sweep`` exits with 128 + the
signal's number: 130 after Ctrl-C, 143 after SIGTERM. ``--resume`` continues.

Exit codes of ``rattle sweep``: 0 all runs ok, 1 some runs failed or were lost (``--resume``
retries the lost ones), 2 bad input, 130 interrupted (Ctrl-C), 143 terminated (SIGTERM).
"""
from contextlib import contextmanager
import fnmatch
import math
import os
from pathlib import Path
import signal
import time
import traceback

from ..core.errors import Interrupted, ModelError, ModelErrors, RattleError  # noqa: F401
# (Interrupted: a study stopped by a signal, re-exported here as before)
from ..post.metric_units import ANGULAR_METRIC_UNITS, METRIC_UNITS  # noqa: F401 (studies' API)

#: a study stops after this many worker deaths in a row without a finished run in between
MAX_BREAKS = 4

def _rss():
    """Resident memory of this process (B): VmRSS, else the peak from getrusage."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    import resource

    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024


def run_metrics(result, patterns=None):
    """The metrics of one run: flat_metrics per pair plus the final DOF speeds."""
    from ..post.metrics import flat_metrics

    out = flat_metrics(result)
    lay = result.layout
    for d in lay.dofs:
        j = lay.ndof + d.index
        out[f"final.{lay.state_names[j]}"] = float(result.final_state[j])
    if patterns is not None:
        out = {k: v for k, v in out.items()
               if any(fnmatch.fnmatchcase(k, p) for p in patterns)}
    return out


def metric_units(result):
    """SI unit of each metric name that :func:`run_metrics` gives for this result."""
    lay = result.layout
    angular = {lay.kernels[i].name for i in lay.clearances
               if lay.kernels[i].spec.cls.clearance_unit == "rad"}
    units = {}
    for name in run_metrics(result):
        pair, _, metric = name.rpartition(".")
        if name.startswith("final.") and name[6:] in lay.state_names:
            # (a block may itself be called "final", e.g. the final-drive mesh)
            units[name] = lay.state_units[lay.state_names.index(name[6:])]
        else:
            table = ANGULAR_METRIC_UNITS if pair in angular else METRIC_UNITS
            units[name] = table.get(metric, "")
    return units


def _needed_signals(model, task):
    """The recorded signals a run needs: each clearance pair's force and contact state (the
    rattle metrics), plus the saved series (all recorded signals for ``save_series: true``)."""
    which = task.get("series")
    if which is True:
        return None  # the model's own record list
    names = [f"{name}.{o}" for name, spec in model.blocks.items()
             if spec.cls.clearance_kernel is not None for o in ("force", "contact")]
    return names + [n for n in (which or ()) if n not in names]


def _series(result, which):
    """The time series a run sends back when save_series is on."""
    names = list(result.signals) if which is True else list(which)
    return {
        "time": result.time,
        "signals": {n: result.signals[n] for n in names if n in result.signals},
        "units": {n: result.units.get(n, "") for n in names},
        "events": {p: {k: ev[k] for k in ("time", "flank", "velocity", "exit_time",
                                           "exit_velocity", "peak_force")}
                   for p, ev in result.events.items()},
        "event_units": _event_units(result.layout),
    }


def _event_units(layout):
    """{pair: {record column: unit}}: Xdot in m/s (rad/s for an angular clearance), the
    peak force in the unit of the block's first output (N, N m)."""
    out = {}
    for i in layout.clearances:
        kb = layout.kernels[i]
        cls = kb.spec.cls
        xdot = f"{cls.clearance_unit}/s"
        force = cls.outputs[0].unit if cls.outputs else ""
        out[kb.name] = {"time": "s", "flank": "1", "velocity": xdot, "exit_time": "s",
                        "exit_velocity": xdot, "peak_force": force}
    return out


def run_one(task):
    """Run one study task in a worker; returns a small dict, never raises for a bad run."""
    from ..core.model import load_model
    from ..core.run import simulate

    t0 = time.perf_counter()
    out = {"run_id": task.get("run_id"), "status": "ok", "error": "", "metrics": {},
           "solve_time": math.nan, "steps": -1}
    try:
        model = load_model(task["model_file"], text=task["model_text"],
                           overrides=task["overrides"], filename=task["model_file"])
        # keep only what the metrics and the asked series need, not a full copy of a
        # long run (the state vector and every output at the sample rate)
        res = simulate(model, keep="signals", record=_needed_signals(model, task))
        out["metrics"] = run_metrics(res, task.get("metrics"))
        out["solve_time"] = float(res.stats["solve_time"])
        out["steps"] = int(res.stats["steps"])
        out["cache"] = res.stats["cache"]
        if task.get("series"):
            out["series"] = _series(res, task["series"])
    except RattleError as exc:
        out["status"], out["error"] = "failed", _error_text(exc)
    except Exception as exc:  # a bug or a numerical blow-up: record it, go on
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" ({Path(tb[-1].filename).name}:{tb[-1].lineno})" if tb else ""
        out["status"], out["error"] = "failed", f"{type(exc).__name__}: {exc}{where}"
    out["wall_time"] = time.perf_counter() - t0
    out["worker"] = os.getpid()
    out["worker_rss"] = _rss()
    return out


def _error_text(exc):
    """A run's error for the summary; a bad varied value reads as PATH: message."""
    items = exc.errors if isinstance(exc, ModelErrors) else [exc]
    if all(isinstance(e, ModelError) and e.file == "--set" for e in items):
        return "; ".join(f"{(e.field or '').removeprefix('blocks.')}: "
                         f"{e.message.split(' (from --set ')[0]}" for e in items)
    return str(exc)


def _warm_worker(task):
    """Load the compiled system in a worker (a tiny run) before the study's runs."""
    try:
        return run_one(task)["status"]
    except Exception as exc:  # never let a warm-up break a worker
        return f"failed: {exc}"


def _init_pool_worker(task):
    """Process-pool initializer: Ctrl-C is the client's business; then warm up."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _warm_worker(task)


# ---------------------------------------------------------------------------------------
# executors: dask.distributed or a process pool, behind one small interface
# ---------------------------------------------------------------------------------------

def _default_workers():
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def have_dask():
    """True when dask.distributed can be imported."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


class WorkerLost(Exception):
    """A run came back without a result because its worker process or the connection to it
    was lost (not the model's fault): the run is recorded ``lost``."""


def _describe_exc(exc):
    text = f"{type(exc).__name__}: {exc}".strip().rstrip(":")
    return text if len(text) < 300 else text[:297] + "..."


def _exit_text(code):
    if code is None:
        return "still running"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exited with code {code}"


class _PoolRunner:
    """A concurrent.futures process pool (spawned processes, Ctrl-C ignored in them).

    A worker that dies breaks the whole pool (BrokenProcessPool for every run in flight):
    :meth:`restart` starts a new one; ``isolates`` tells the loop to rerun the suspects one
    at a time."""

    isolates = True

    def __init__(self, workers, warm_task, should_stop=None):
        self.slots = workers
        self.warm_task = warm_task
        self.should_stop = should_stop or (lambda: 0)  # the signal that stops it, or 0
        self.pool = None
        self.procs = []
        self.restarts = 0
        self._start()
        self.describe = f"process pool, {workers} worker{'s' * (workers != 1)}"

    def _start(self):
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, wait

        self.pool = ProcessPoolExecutor(max_workers=self.slots,
                                        mp_context=mp.get_context("spawn"),
                                        initializer=_init_pool_worker,
                                        initargs=(self.warm_task,))
        try:
            # start (and warm) every worker now: the pool would otherwise spawn them one by
            # one at the first submissions, inside the study's timing
            futs = [self.pool.submit(os.getpid) for _ in range(self.slots)]
            self.procs = list(self.pool._processes.values())
            pending = set(futs)
            while pending:  # in short waits: a stop signal does not wait for the warm-up
                pending = wait(pending, timeout=0.1).not_done
                signum = self.should_stop()
                if signum:
                    raise Interrupted(signum)
            for fut in futs:
                fut.result()
        except Exception as exc:  # BrokenProcessPool: a worker died while starting
            self.close(abort=True)
            signum = self.should_stop()
            if signum:  # a signal to the process group killed the workers as they started
                raise Interrupted(signum) from None
            raise RattleError(f"the process pool could not start: a worker process died "
                              f"({self._deaths(wait=1.0) or _describe_exc(exc)})") from None
        except BaseException:  # a stop signal while starting: no orphaned workers
            self.close(abort=True)
            raise

    def _deaths(self, wait=0.0):
        """Which worker processes of the pool died, and how. ``wait``: give the pool that
        long to reap them (a broken pool terminates the survivors: SIGTERM, not named
        unless nothing else died)."""
        t_end = time.monotonic() + wait
        for p in self.procs:
            try:
                p.join(max(0.0, t_end - time.monotonic()))
            except Exception:
                pass
        codes = [(p.pid, p.exitcode) for p in self.procs if p.exitcode not in (None, 0)]
        first = [c for c in codes if c[1] != -signal.SIGTERM] or codes
        return ", ".join(f"pid {pid} {_exit_text(code)}" for pid, code in first)

    def submit(self, task):
        return self.pool.submit(run_one, task)

    def wait(self, futures, timeout):
        from concurrent.futures import FIRST_COMPLETED, wait

        return wait(futures, timeout=timeout, return_when=FIRST_COMPLETED).done

    def result(self, fut):
        """The run's result dict; :class:`WorkerLost` when its worker process died."""
        try:
            return fut.result()
        except Exception as exc:  # run_one never raises: the worker process died
            why = self._deaths(wait=1.0) or _describe_exc(exc)
            raise WorkerLost(f"the worker process died ({why})") from None

    def broken(self):
        """True when a worker died: the pool runs nothing more."""
        return bool(getattr(self.pool, "_broken", False))

    def restart(self):
        """A new pool for the remaining runs (RattleError if it cannot start)."""
        self.close(abort=True)
        self.restarts += 1
        self._start()

    def close(self, abort=False):
        """Shut the pool down; ``abort``: cancel what is queued and terminate every worker
        process now (SIGTERM, then SIGKILL after 2 s), without waiting for their runs."""
        if self.pool is None:
            return
        procs = list((getattr(self.pool, "_processes", None) or {}).values())
        procs = list({id(p): p for p in procs + self.procs}.values())
        if abort:
            for p in procs:  # first: a worker deep in a long solve never reads a queue
                _terminate(p)
        try:
            self.pool.shutdown(wait=not abort, cancel_futures=True)
        except Exception:
            pass
        for p in procs:
            try:
                p.join(2)
                if p.exitcode is None:
                    p.kill()
                    p.join(2)
            except Exception:
                pass
        self.pool = None


def _terminate(proc):
    try:
        if proc.exitcode is None:
            proc.terminate()
    except Exception:
        pass


# The embedded cluster's settings: no sampling profiler (it interrupts each worker's solve
# every 10 ms to take its stack) and slower housekeeping ticks. Idle, a default cluster of
# 2 workers keeps about 10 % of a core busy; with these, under 2 %. Its logs are silenced
# below CRITICAL: a run's failure comes back as its result and a worker's death as
# KilledWorker, both recorded in the archive; what is left is shutdown noise (a heartbeat
# racing the scheduler's close).
LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
}


class _DaskRunner:
    """dask.distributed: an embedded LocalCluster, or an existing scheduler.

    dask restarts a dead worker and retries its task itself; a run comes back lost
    (KilledWorker, CommError, a cancelled future) only when dask gives up on it."""

    isolates = False

    def __init__(self, workers, scheduler, warm_task, should_stop=None):
        import logging

        import dask
        from distributed import Client, LocalCluster

        self.cluster = None
        self.client = None
        self.config = None
        self.restarts = 0
        if scheduler:
            try:
                self.client = Client(scheduler, timeout="15s")
            except Exception as exc:  # OSError, TimeoutError: no scheduler there
                raise RattleError(f"cannot reach the dask scheduler {scheduler}: "
                                  f"{exc}") from None
            where = f"dask scheduler {scheduler}"
        else:
            where = "dask LocalCluster"
        try:
            if not scheduler:
                self.config = dask.config.set(LOCAL_CLUSTER_CONFIG)  # workers inherit it
                with _sigint_held():  # the workers never see Ctrl-C; the client does
                    self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                                processes=True, dashboard_address=None,
                                                silence_logs=logging.CRITICAL)
                    self.client = Client(self.cluster)
            self.client.run(_warm_worker, warm_task)
            self.slots = max(1, sum(self.client.nthreads().values()))
        except BaseException as exc:
            self.close(abort=True)
            signum = should_stop() if should_stop is not None else 0
            if signum:  # a signal to the process group killed the workers as they started
                raise Interrupted(signum) from None
            if isinstance(exc, Exception) and not isinstance(exc, RattleError):
                raise RattleError(f"the dask cluster could not start: "
                                  f"{_describe_exc(exc)}") from None
            raise
        self.describe = f"{where}, {self.slots} worker thread{'s' * (self.slots != 1)}"

    def submit(self, task):
        return self.client.submit(run_one, task, pure=False)

    def wait(self, futures, timeout):
        from distributed import wait

        try:  # event driven: the client's loop wakes us, no polling
            wait(futures, timeout=timeout, return_when="FIRST_COMPLETED")
        except TimeoutError:
            pass
        except Exception:  # a lost connection: each future then says what it is
            pass
        return {f for f in futures if f.done()}

    @staticmethod
    def result(fut):
        """The run's result dict; :class:`WorkerLost` for KilledWorker, CommError, ..."""
        import asyncio

        try:
            return fut.result()
        except (Exception, asyncio.CancelledError) as exc:
            raise WorkerLost(f"dask lost the run: {_describe_exc(exc)}") from None

    def broken(self):
        """True when the client has lost its scheduler for good."""
        return self.client is None or self.client.status in ("closed", "closing", "failed")

    def restart(self):
        raise RattleError("the dask client lost its scheduler")

    def _worker_pids(self):
        pids = []
        for nanny in list(getattr(self.cluster, "workers", {}).values()):
            proc = getattr(getattr(nanny, "process", None), "process", None)
            pid = getattr(proc, "pid", None)
            if pid:
                pids.append(pid)
        return pids

    def close(self, abort=False):
        """Close the client and the embedded cluster; ``abort``: kill the worker processes
        first (a worker deep in a long solve would make a polite close wait for it)."""
        pids = self._worker_pids() if abort and self.cluster is not None else []
        if pids:
            _silence_dask_logs()
            for nanny in list(self.cluster.workers.values()):
                try:  # a nanny closing gracefully does not restart its dead worker
                    nanny.close_gracefully()
                except Exception:
                    pass
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
        if self.client is not None:
            try:
                self.client.close(timeout=2 if abort else 10)
            except Exception:
                pass
        if self.cluster is not None:
            try:
                self.cluster.close(timeout=2 if abort else 10)
            except Exception:
                pass
        if self.config is not None:
            self.config.__exit__(None, None, None)
            self.config = None


def _silence_dask_logs():
    """Quiet distributed's console logging for good: after its workers were killed, the
    embedded scheduler reports closed connections and lost workers (at INFO and WARNING,
    some with a traceback) until the process ends. A filter on its console handlers, not
    their level: the cluster's own silence_logs resets the levels when it closes."""
    import logging

    for name in ("distributed", "bokeh"):
        for handler in logging.getLogger(name).handlers:
            if isinstance(handler, logging.StreamHandler) and \
                    _critical_only not in handler.filters:
                handler.addFilter(_critical_only)


def _critical_only(record):
    return record.levelno >= 50  # logging.CRITICAL


def _lost(task, why):
    """The row of a run whose worker was lost (not the model's failure)."""
    return {"run_id": task["run_id"], "status": "lost", "metrics": {},
            "error": f"lost: {why}; --resume runs it again", "solve_time": math.nan,
            "steps": -1, "wall_time": math.nan, "worker": -1, "worker_rss": -1}


@contextmanager
def _sigint_held():
    """While the embedded cluster starts: SIGINT blocked in this thread, so that the threads
    dask starts now (its event loop, the threads that spawn each worker process) and the
    worker processes they spawn inherit it blocked: Ctrl-C to the process group reaches the
    client alone, which stops the workers itself. A SIGINT that comes meanwhile stays
    pending and reaches the study's handler (:class:`StopSignals`) when the block ends.
    (Ignoring SIGINT instead, SIG_IGN, which the workers inherit as well, lost that
    signal: a Ctrl-C in the second the cluster started ran the whole study.) Where the
    mask cannot be set (another thread, no pthread_sigmask), SIG_IGN as before.

    multiprocessing's resource tracker, started on first use, unblocks SIGINT in the thread
    that starts it (bpo-33613): so it is started first."""
    try:
        from multiprocessing import resource_tracker

        resource_tracker.ensure_running()
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    except (AttributeError, ValueError, OSError):
        old = None
    if old is not None:
        try:
            yield
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)  # a pending SIGINT arrives now
        return
    try:
        ignored = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread
        ignored = None
    try:
        yield
    finally:
        if ignored is not None:
            signal.signal(signal.SIGINT, ignored)


class StopSignals:
    """Ctrl-C (SIGINT) and SIGTERM stop a study the same way.

    Inside :meth:`defer` (writing the archive, starting the workers, the runs' loop) the
    first signal only sets ``stop``: the code finishes what it writes and stops at its next
    check. Outside it, and for a second signal, :class:`Interrupted` is raised at once.
    Once ``closing`` is set (the workers are being stopped, the archive closed), signals are
    only noted. ``signum`` is the first signal received. Outside the main thread it does
    nothing (signals are not ours to catch there)."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.stop = False
        self.signum = None
        self.closing = False
        self._deferred = 0
        self.old = {}

    def _handler(self, signum, frame):
        if self.signum is None:
            self.signum = signum
        if self.closing:
            return
        if self._deferred and not self.stop:
            self.stop = True
            return
        self.stop = True
        raise Interrupted(self.signum)

    def __enter__(self):
        for sig in self.SIGNALS:
            try:
                self.old[sig] = signal.signal(sig, self._handler)
            except ValueError:  # not the main thread
                break
        return self

    def __exit__(self, *exc):
        for sig, old in self.old.items():
            signal.signal(sig, old if old is not None else signal.SIG_DFL)
        self.old = {}
        return False

    @contextmanager
    def defer(self):
        """A signal inside only sets ``stop`` (a second one raises)."""
        self._deferred += 1
        try:
            yield self
        finally:
            self._deferred -= 1

    def stopped(self):
        """The signal that asked to stop (SIGINT, SIGTERM), or 0."""
        return (self.signum or signal.SIGINT) if self.stop else 0

    def check(self):
        """Raise :class:`Interrupted` if a signal came (at a point where that is safe)."""
        if self.stop and not self.closing:
            raise Interrupted(self.signum or signal.SIGINT)
