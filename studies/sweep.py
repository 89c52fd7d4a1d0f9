"""Parameter sweeps and design studies: ``rattle sweep STUDY.yaml -o ARCHIVE.h5``.

A study runs one base model many times with different parameter values, in parallel
(dask.distributed, or a plain process pool), and keeps every run's rattle metrics in one
HDF5 archive that only the client process writes. The study file format is in
:mod:`rattle.studies.study`, the archive layout in :mod:`rattle.studies.archive`, the workers
and executors in :mod:`rattle.studies.execution`; this module runs a study and holds the
command line.
"""
from dataclasses import dataclass
import fnmatch
import json
import os
from pathlib import Path
import signal
import sys
import time

from ..core.errors import ModelError, RattleError
from .archive import Archive, Summary, load_summary  # noqa: F401 (re-exported)
from .study import (MAX_RUNS, RESERVED, Study, _column_value, _json_value,  # noqa: F401
                    _override_text, _suggest, grid_design, lhs_design, load_study,
                    perturbation)
from .execution import (MAX_BREAKS, Interrupted, StopSignals, WorkerLost,  # noqa: F401
                         _DaskRunner, _PoolRunner, _default_workers, _lost, have_dask,
                         metric_units, run_metrics, run_one)


@dataclass
class Outcome:
    """What :func:`run_study` did."""

    path: str  # the archive (ARCHIVE.h5 when complete, else ARCHIVE.h5.part)
    n_runs: int
    n_done: int  # rows in the archive with a final status (ok or failed)
    executed: list  # run_ids run by this call, in the order they finished (lost ones too)
    skipped: int  # runs already in the archive (resume)
    failed: int  # failed rows in the archive (the model's errors)
    interrupted: bool  # stopped by Ctrl-C / SIGTERM (or stop_after)
    elapsed: float  # s, the whole call: warm-up, workers' start, runs, archive
    runner: str = ""
    run_time: float = 0.0  # s, from the first submission to the last row written
    lost: int = 0  # lost rows in the archive (worker died): --resume runs them again
    signal: int = None  # the signal that stopped the study (SIGINT, SIGTERM), if any
    stopped: str = ""  # why the study gave up before the end (workers keep dying), if it did


def _tiny_run_overrides(study, extra=()):
    """Overrides of the warm-up run: the fixed ones, ``extra``, and a very short t_end."""
    sc = study.scenario
    t0, t1 = sc["t_start"], sc["t_end"]
    t_tiny = t0 + min(t1 - t0, 10.0 / sc["sample_rate"])
    return study.fixed + list(extra) + [f"scenario.t_end={t_tiny!r}"]


def warm_up(study, log=None):
    """Compile each topology of the study once, here in the client (a tiny run of each):
    workers then load the machine code from numba's on-disk cache.

    Returns (warm task for the workers, metric units {name: unit}, signal names)."""
    from ..core.model import load_model
    from ..core.run import simulate

    structural = [j for j, p in enumerate(study.params) if p.structural]
    combos = {}
    for pt in study.points:  # each distinct combination of the structural values, once
        combo = [(study.params[j], pt[j]) for j in structural]
        combos.setdefault(json.dumps([_json_value(v) for _, v in combo]), combo)
    combos = list(combos.values())
    warm, units, signals = None, {}, None
    for combo in combos:
        extra = [f"{p.path}={_override_text(p, v)}" for p, v in combo]
        over = _tiny_run_overrides(study, extra)
        try:
            model = load_model(study.model_file, text=study.model_text, overrides=over,
                               filename=study.model_file)
            t0 = time.perf_counter()
            res = simulate(model)
        except RattleError as exc:
            if not structural:
                raise
            if log:
                log(f"warm-up of {extra} failed ({exc}); its runs will say why")
            continue
        if log:
            log(f"compiled {model.name} ({res.stats['cache']}) in "
                f"{time.perf_counter() - t0:.1f} s")
        if warm is None:
            warm = study.task(None, over)
            units = metric_units(res)
            signals = list(res.signals)
    if warm is None:
        warm = study.task(None, _tiny_run_overrides(study))
    return dict(warm, metrics=None, series=None), units, signals


def _check_names(study, units, signals):
    """metrics: and save_series: patterns must name something."""
    if study.metrics is not None and units:
        for pat in study.metrics:
            if not any(fnmatch.fnmatchcase(k, pat) for k in units):
                raise ModelError(f"no metric matches {pat!r}{_suggest(pat, list(units))}",
                                 study.file, study.lines.get("metrics"), "metrics")
        units = {k: u for k, u in units.items()
                 if any(fnmatch.fnmatchcase(k, p) for p in study.metrics)}
    if isinstance(study.save_series, list) and signals is not None:
        for s in study.save_series:
            if s not in signals:
                raise ModelError(f"no recorded signal {s!r}{_suggest(s, signals)}",
                                 study.file, study.lines.get("save_series"), "save_series")
    clash = set(units) & ({p.path for p in study.params} | set(RESERVED))
    if clash:
        raise ModelError(f"metric {sorted(clash)[0]!r} has the name of a summary column",
                         study.file, study.lines.get("vary"), "vary")
    return units


def _row(study, run, res):
    row = {"run_id": run.run_id, "point": run.point, "member": run.member}
    for p, v in zip(study.params, run.values):
        row[p.path] = _column_value(p, v)
    if study.ensemble.path:
        row["perturbation"] = run.perturbation
    for k in ("status", "error", "wall_time", "solve_time", "steps", "worker", "worker_rss",
              "cache"):
        row[k] = res.get(k)
    row.update(res.get("metrics") or {})
    return row


def _archive_state(out, part, study, resume):
    """'new', 'resume' or 'complete' (all done already); ModelError when unsafe."""
    if resume:
        if part.exists():
            return "resume"
        if out.exists():
            a = Archive.open(out, study, "r")  # checks the fingerprint
            done = a.done()
            a.f.close()
            if len(done) >= study.n_runs:
                return "complete"
            raise ModelError(f"{out} is incomplete but has no .part file to resume", str(out))
        return "new"
    if part.exists():
        raise ModelError(f"an interrupted study is in {part}: continue it with --resume, or "
                         f"delete it to start again", str(part))
    return "new"


def run_study(study, out, workers=None, scheduler=None, use_dask=None, resume=False,
              progress=False, quiet=True, stop_after=None, log=None):
    """Run every (missing) run of ``study`` and write the archive ``out``.

    ``use_dask``: True (dask.distributed; an error if missing), False (process pool), or
    None (dask when importable). ``workers``: processes of the embedded cluster or the pool
    (default: one per core). ``scheduler``: the address of an existing dask scheduler.
    ``stop_after``: stop after that many runs, as if interrupted (for tests). Returns an
    :class:`Outcome`; raises :class:`ModelError` for bad input or an unsafe archive (an
    output that cannot be written, another process writing it). Ctrl-C or SIGTERM stops
    the study (Outcome.interrupted, Outcome.signal); a second one raises
    :class:`~rattle.studies.execution.Interrupted` (a KeyboardInterrupt) at once.
    """
    from ..core.outpath import OutputLock, check_output

    t_start = time.perf_counter()
    out = check_output(out, "-o")
    part = Path(str(out) + ".part")
    say = log or ((lambda msg: None) if quiet else
                  (lambda msg: print(f"rattle sweep: {msg}", file=sys.stderr)))
    if workers is not None and workers < 1:
        raise ModelError("--workers must be >= 1", field="--workers")
    if use_dask is None:
        use_dask = have_dask() or bool(scheduler)
        if not use_dask:
            say("dask.distributed is not installed: the study runs on a process pool")
    if use_dask and not have_dask():
        raise ModelError("dask.distributed is not installed (pip install 'dask[distributed]'"
                         "); --no-dask runs the study on a process pool", field="--scheduler"
                         if scheduler else "--no-dask")
    if scheduler and not use_dask:
        raise ModelError("--scheduler needs dask (it cannot be used with --no-dask)",
                         field="--scheduler")
    if scheduler and workers is not None:  # an option that does not apply: refused
        raise ModelError("--workers sets the processes of the embedded cluster or the pool; "
                         "with --scheduler the scheduler's own workers run the study",
                         field="--workers")
    with OutputLock(out, "-o", say=say), StopSignals() as guard:
        return _run_locked(study, out, part, guard, say, t_start, workers, scheduler,
                           use_dask, resume, progress, stop_after)


def _run_locked(study, out, part, guard, say, t_start, workers, scheduler, use_dask, resume,
                progress, stop_after):
    """run_study with the output locked and the stop signals caught."""
    from .. import __version__

    state = _archive_state(out, part, study, resume)
    if state == "complete":
        say(f"all {study.n_runs} runs of {study.name} are already in {out}")
        a = Archive.open(out, study, "r")
        failed = a.failed()
        a.f.close()
        return Outcome(str(out), study.n_runs, study.n_runs, [], study.n_runs, failed,
                       False, time.perf_counter() - t_start)
    runs = study.runs()
    warm, units, signals = warm_up(study, say)
    units = _check_names(study, units, signals)
    archive = runner = None
    executed = []
    run_time = 0.0
    interrupted = False
    stopped = ""
    complete = False
    status = "interrupted"
    done = set()
    try:
        with guard.defer():  # a signal now does not tear the archive's creation
            if state == "resume":
                archive = Archive.open(part, study)
                archive.drop_orphan_series()
            else:
                archive = Archive.create(part, study, __version__, units)
        guard.check()
        done = archive.done()
        todo = [r for r in runs if r.run_id not in done]
        limit = len(todo) if stop_after is None else min(stop_after, len(todo))
        if todo:
            n_workers = workers or _default_workers()
            with guard.defer():  # the pool polls the guard while it starts
                stop = guard.stopped
                runner = (_DaskRunner(n_workers, scheduler, warm, stop) if use_dask else
                          _PoolRunner(n_workers, warm, stop))
            guard.check()
            lost_before = archive.lost()
            again = f" ({lost_before} lost before)" if lost_before else ""
            say(f"{study.name}: {study.n_runs} runs ({study.n_points} points x "
                f"{study.ensemble.size}), {len(done)} done, {len(todo)} to run{again} on "
                f"{runner.describe} -> {out}")
            t_loop = time.perf_counter()
            with guard.defer():
                end = _loop(study, runner, archive, todo[:limit], executed, progress, guard,
                            say)
            run_time = time.perf_counter() - t_loop
            interrupted = end == "interrupted" or limit < len(todo)
            stopped = end if end not in (None, "interrupted") else ""
        complete = not interrupted and not stopped and \
            archive.n_final >= study.n_runs and archive.lost() == 0
        status = "complete" if complete else ("interrupted" if interrupted else "incomplete")
    finally:
        guard.closing = True  # from here on, signals are only noted: stop the workers
        if runner is not None:
            runner.close(abort=not complete)
        failed = lost = 0
        if archive is not None:
            failed, lost = archive.failed(), archive.lost()
            archive.close(status, complete)
    if complete:
        os.replace(part, out)
    path = out if complete else part
    elapsed = time.perf_counter() - t_start
    say(f"{len(executed)} runs in {elapsed:.1f} s; {failed} failed"
        f"{f', {lost} lost' if lost else ''} of {archive.n} in {path}")
    return Outcome(str(path), study.n_runs, archive.n_final, executed, len(done), failed,
                   interrupted, elapsed, runner.describe if runner else "", run_time, lost,
                   guard.signum if interrupted else None, stopped)


def _loop(study, runner, archive, todo, executed, progress, guard, say):
    """Submit with a bounded window, write each row as it arrives.

    Returns None when every run of ``todo`` has a row, "interrupted" after a stop signal,
    or the reason it gave up (the workers keep dying). A run whose worker died is recorded
    lost (see :mod:`rattle.studies.execution`): on a process pool, the runs in flight when a
    worker died are the suspects, rerun one at a time on a new pool so that the one that
    kills its worker again is the one recorded."""
    from collections import deque

    pending = deque(todo)
    inflight = {}  # future -> (run, task, alone)
    suspects = deque()
    window = 2 * runner.slots
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), desc=study.name, unit="run", file=sys.stderr,
                   dynamic_ncols=True, smoothing=0.05)
    counts = {"failed": 0, "lost": 0}
    breaks = 0  # worker deaths since the last finished run

    def record(run, res):
        series = res.pop("series", None)
        archive.add(_row(study, run, res), series)
        executed.append(run.run_id)
        if res["status"] != "ok":
            counts[res["status"]] = counts.get(res["status"], 0) + 1
        if bar is not None:
            bar.update(1)
            post = {k: v for k, v in counts.items() if v}
            if post:
                bar.set_postfix(post, refresh=False)

    def submit(run, alone=False):
        task = study.task(run)
        inflight[runner.submit(task)] = (run, task, alone)

    try:
        while pending or inflight or suspects:
            if guard.stop:
                return "interrupted"
            isolating = bool(suspects) or any(a for _, _, a in inflight.values())
            try:
                if isolating:  # one at a time: a worker's death then names its run
                    if not inflight:
                        run = suspects.popleft()
                        try:
                            submit(run, alone=True)
                        except BaseException:
                            suspects.appendleft(run)
                            raise
                else:
                    while pending and len(inflight) < window and not guard.stop:
                        run = pending.popleft()
                        try:
                            submit(run)
                        except BaseException:
                            pending.appendleft(run)
                            raise
            except Exception as exc:  # the pool broke at submission, or the client is gone
                if not runner.broken():
                    return f"cannot submit a run: {type(exc).__name__}: {exc}"
            lost = []
            for fut in runner.wait(list(inflight), 0.2):
                run, task, alone = inflight.pop(fut)
                try:
                    res = runner.result(fut)
                except WorkerLost as exc:
                    lost.append((run, task, alone, str(exc)))
                    continue
                record(run, res)
                breaks = 0
            if runner.broken():  # a process pool: every run in flight is gone with it
                for fut, (run, task, alone) in list(inflight.items()):
                    try:
                        record(run, runner.result(fut))  # finished just before
                    except WorkerLost as exc:
                        lost.append((run, task, alone, str(exc)))
                inflight.clear()
                breaks += 1
                why = lost[0][3] if lost else "a worker process died"
                if breaks > MAX_BREAKS:
                    for run, task, _, w in lost:
                        record(run, _lost(task, w))
                    return (f"the worker processes keep dying ({breaks} times in a row "
                            f"without a finished run; last: {why})")
                say(f"{why}: {len(lost)} run{'s' * (len(lost) != 1)} in flight; starting a "
                    f"new worker pool")
                try:
                    runner.restart()
                except RattleError as exc:
                    for run, task, _, w in lost:
                        record(run, _lost(task, w))
                    return f"{why}; a new pool could not start: {exc}"
            for run, task, alone, why in lost:
                if alone or not runner.isolates:
                    record(run, _lost(task, why))
                else:
                    suspects.append(run)
    finally:
        if bar is not None:
            bar.close()
    return None


# ---------------------------------------------------------------------------------------
# the command line
# ---------------------------------------------------------------------------------------

from .sweep_cli import add_parser  # noqa: E402,F401 (re-exported: rattle.studies.sweep's API)


def cmd_sweep(args):
    """``rattle sweep``: returns the exit code (ModelError propagates: exit 2)."""
    from ..core.outpath import check_output, default_output

    where = {}  # the archive, once known
    with StopSignals():  # SIGTERM while the study is read stops like Ctrl-C too
        try:
            return _cmd_sweep(args, check_output, default_output, where)
        except KeyboardInterrupt as exc:  # before the runs, or a second signal
            signum = getattr(exc, "signum", signal.SIGINT)
            out = where.get("out")
            part = Path(f"{out}.part") if out is not None else None
            if part is not None and part.exists():
                state = (f"the finished runs are in {part}; 'rattle sweep {args.study} -o "
                         f"{out} --resume' continues")
            elif out is not None and where.get("ran") and out.exists():
                state = f"the study had finished: {out}"
            else:
                state = "no run was started"
            print(f"rattle: {_stopped_by(signum)}; {state}", file=sys.stderr)
            return 128 + signum


def _stopped_by(signum):
    return "interrupted" if signum == signal.SIGINT else \
        f"stopped by {signal.Signals(signum).name}"


def _cmd_sweep(args, check_output, default_output, where):
    if args.output:  # before the study is read: a bad -o fails at once
        check_output(args.output, "-o")
    max_runs = MAX_RUNS if args.max_runs is None else args.max_runs
    from ..models import find

    study = load_study(find(args.study, "study", "STUDY"), max_runs=max_runs,
                       strict=getattr(args, "strict", False))
    for w in study.warnings:
        print(w.warning(), file=sys.stderr)
    out = Path(args.output) if args.output else default_output(study.name)
    check_output(out, "-o")
    where["out"] = out
    progress = not args.quiet and sys.stderr.isatty()
    resume_hint = f"'rattle sweep {args.study} -o {out} --resume'"
    res = run_study(study, out, workers=args.workers, scheduler=args.scheduler,
                    use_dask=False if args.no_dask else None, resume=args.resume,
                    progress=progress, quiet=args.quiet)
    where["ran"] = True
    if res.interrupted:
        print(f"rattle: {_stopped_by(res.signal or signal.SIGINT)}: {res.n_done} of "
              f"{res.n_runs} runs are in {res.path}; {resume_hint} continues",
              file=sys.stderr)
        return 128 + (res.signal or signal.SIGINT)
    if res.stopped:
        print(f"rattle: stopped: {res.stopped}. {res.n_done} of {res.n_runs} runs are in "
              f"{res.path}; {resume_hint} runs the rest", file=sys.stderr)
        return 1
    if res.lost:
        print(f"rattle: {res.lost} of {res.n_runs} runs were lost (their worker process "
              f"died; the reason is in /summary/error of {res.path}); {resume_hint} runs "
              f"them again", file=sys.stderr)
    if res.failed and not args.quiet:
        print(f"rattle: {res.failed} of {res.n_runs} runs failed; their errors are in "
              f"/summary/error of {res.path}", file=sys.stderr)
    return 1 if (res.failed or res.lost) else 0
