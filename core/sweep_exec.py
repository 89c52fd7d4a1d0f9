"""The worker side of ``rattle sweep``: one run with its metrics, and the executors
(dask.distributed or a process pool) behind one small interface.

Execution: the client compiles the model's topology once (a tiny run fills numba's on-disk
cache); each worker process then loads the machine code from that cache once, and every
run after that only loads the model and integrates. Workers return small dicts (metrics,
status, times, error text, optional series); they never touch the archive. Exit codes of
``rattle sweep``: 0 all runs ok, 1 some runs failed (the archive is complete all the same),
2 bad input, 130 interrupted (``--resume`` continues).
"""
import fnmatch
import math
import os
from pathlib import Path
import signal
import time
import traceback

from .errors import ModelError, ModelErrors, RattleError

METRIC_UNITS = {
    "impacts": "1", "impacts_drive": "1", "impacts_coast": "1", "impact_rate": "1/s",
    "v_impact_mean": "m/s", "v_impact_max": "m/s", "v_impact_rms": "m/s",
    "impact_energy": "J", "rattle_power": "W", "force_peak": "N", "force_rms": "N",
    "force_std": "N", "impulse_per_impact": "N*s", "separation_fraction": "1",
}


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
    from .analysis import flat_metrics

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
    units = {}
    for name in run_metrics(result):
        if name.startswith("final.") and name[6:] in lay.state_names:
            # (a block may itself be called "final", e.g. the final-drive mesh)
            units[name] = lay.state_units[lay.state_names.index(name[6:])]
        else:
            units[name] = METRIC_UNITS.get(name.rpartition(".")[2], "")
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
        "events": {p: {k: ev[k] for k in ("time", "flank", "velocity")}
                   for p, ev in result.events.items()},
    }


def run_one(task):
    """Run one study task in a worker; returns a small dict, never raises for a bad run."""
    from .model import load_model
    from .run import simulate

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


class _PoolRunner:
    """A concurrent.futures process pool (spawned processes, Ctrl-C ignored in them)."""

    def __init__(self, workers, warm_task):
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        self.slots = workers
        self.pool = ProcessPoolExecutor(max_workers=workers,
                                        mp_context=mp.get_context("spawn"),
                                        initializer=_init_pool_worker, initargs=(warm_task,))
        # start (and warm) every worker now: the pool would otherwise spawn them one by one
        # at the first submissions, inside the study's timing
        for fut in [self.pool.submit(os.getpid) for _ in range(workers)]:
            fut.result()
        self.describe = f"process pool, {workers} worker{'s' * (workers != 1)}"

    def submit(self, task):
        return self.pool.submit(run_one, task)

    def wait(self, futures, timeout):
        from concurrent.futures import FIRST_COMPLETED, wait

        return wait(futures, timeout=timeout, return_when=FIRST_COMPLETED).done

    @staticmethod
    def result(fut, task):
        try:
            return fut.result()
        except Exception as exc:  # the worker process died (BrokenProcessPool)
            return _lost(task, exc)

    def close(self, abort=False):
        procs = list(getattr(self.pool, "_processes", {}).values()) if abort else []
        self.pool.shutdown(wait=not abort, cancel_futures=True)
        for p in procs:
            try:
                p.terminate()
                p.join(5)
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
    """dask.distributed: an embedded LocalCluster, or an existing scheduler."""

    def __init__(self, workers, scheduler, warm_task):
        import logging

        import dask
        from distributed import Client, LocalCluster

        self.cluster = None
        self.config = None
        if scheduler:
            try:
                self.client = Client(scheduler, timeout="15s")
            except Exception as exc:  # OSError, TimeoutError: no scheduler there
                raise RattleError(f"cannot reach the dask scheduler {scheduler}: "
                                  f"{exc}") from None
            where = f"dask scheduler {scheduler}"
        else:
            # workers spawned while SIGINT is ignored inherit that: Ctrl-C reaches the client
            old = _ignore_sigint()
            self.config = dask.config.set(LOCAL_CLUSTER_CONFIG)  # workers inherit it
            try:
                self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                            processes=True, dashboard_address=None,
                                            silence_logs=logging.CRITICAL)
                self.client = Client(self.cluster)
            finally:
                _restore_sigint(old)
            where = "dask LocalCluster"
        self.client.run(_warm_worker, warm_task)
        self.slots = max(1, sum(self.client.nthreads().values()))
        self.describe = f"{where}, {self.slots} worker thread{'s' * (self.slots != 1)}"

    def submit(self, task):
        return self.client.submit(run_one, task, pure=False)

    def wait(self, futures, timeout):
        from distributed import wait

        try:  # event driven: the client's loop wakes us, no polling
            wait(futures, timeout=timeout, return_when="FIRST_COMPLETED")
        except TimeoutError:
            pass
        return {f for f in futures if f.done()}

    @staticmethod
    def result(fut, task):
        try:
            return fut.result()
        except Exception as exc:  # KilledWorker and the like
            return _lost(task, exc)

    def close(self, abort=False):
        try:
            self.client.close(timeout=10)
        except Exception:
            pass
        if self.cluster is not None:
            try:
                self.cluster.close(timeout=10)
            except Exception:
                pass
        if self.config is not None:
            self.config.__exit__(None, None, None)


def _lost(task, exc):
    return {"run_id": task["run_id"], "status": "failed", "metrics": {},
            "error": f"the worker died running it: {type(exc).__name__}: {exc}",
            "solve_time": math.nan, "steps": -1, "wall_time": math.nan, "worker": -1,
            "worker_rss": -1}


def _ignore_sigint():
    try:
        return signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread
        return None


def _restore_sigint(old):
    if old is not None:
        signal.signal(signal.SIGINT, old)


class _StopOnSigint:
    """The first Ctrl-C sets ``stop`` (the loop finishes its row and stops submitting);
    a second one raises KeyboardInterrupt at once."""

    def __init__(self):
        self.stop = False
        self.old = None

    def _handler(self, signum, frame):
        if self.stop:
            raise KeyboardInterrupt
        self.stop = True

    def __enter__(self):
        try:
            self.old = signal.signal(signal.SIGINT, self._handler)
        except ValueError:  # not the main thread: Ctrl-C is not ours to catch
            self.old = None
        return self

    def __exit__(self, *exc):
        _restore_sigint(self.old)
        return False
