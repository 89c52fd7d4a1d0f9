"""Parameter sweeps and design studies: ``rattle sweep STUDY.yaml -o ARCHIVE.h5``.

A study runs one base model many times with different parameter values, in parallel
(dask.distributed, or a plain process pool), and keeps every run's rattle metrics in one
HDF5 archive that only the client process writes. The study file format is in
:mod:`rattle.core.study`, the archive layout in :mod:`rattle.core.archive`, the workers
and executors in :mod:`rattle.core.sweep_exec`; this module runs a study and holds the
command line.
"""
from dataclasses import dataclass
import fnmatch
import json
import os
from pathlib import Path
import sys
import time

from .errors import ModelError, RattleError
from .archive import Archive, Summary, load_summary  # noqa: F401 (re-exported)
from .study import (RESERVED, Study, _column_value, _json_value, _override_text,  # noqa: F401
                    _suggest, grid_design, lhs_design, load_study, perturbation)
from .sweep_exec import (_DaskRunner, _PoolRunner, _StopOnSigint, _default_workers,  # noqa: F401
                         have_dask, metric_units, run_metrics, run_one)


@dataclass
class Outcome:
    """What :func:`run_study` did."""

    path: str  # the archive (ARCHIVE.h5 when complete, else ARCHIVE.h5.part)
    n_runs: int
    n_done: int  # rows in the archive
    executed: list  # run_ids run by this call, in the order they finished
    skipped: int  # runs already in the archive (resume)
    failed: int  # failed rows in the archive
    interrupted: bool
    elapsed: float  # s, the whole call: warm-up, workers' start, runs, archive
    runner: str = ""
    run_time: float = 0.0  # s, from the first submission to the last row written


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
    from .model import load_model
    from .run import simulate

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
              progress=False, quiet=True, max_runs=None, log=None):
    """Run every (missing) run of ``study`` and write the archive ``out``.

    ``use_dask``: True (dask.distributed; an error if missing), False (process pool), or
    None (dask when importable). ``workers``: processes of the embedded cluster or the pool
    (default: one per core). ``scheduler``: the address of an existing dask scheduler.
    ``max_runs``: stop after that many runs, as if interrupted (for tests). Returns an
    :class:`Outcome`; raises :class:`ModelError` for bad input or an unsafe archive.
    """
    from .. import __version__

    t_start = time.perf_counter()
    out = Path(out)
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
    if state == "resume":
        archive = Archive.open(part, study)
        archive.drop_orphan_series()
    else:
        archive = Archive.create(part, study, __version__, units)
    done = archive.done()
    todo = [r for r in runs if r.run_id not in done]
    if max_runs is not None:
        todo_limit = min(max_runs, len(todo))
    else:
        todo_limit = len(todo)
    executed = []
    interrupted = False
    runner = None
    run_time = 0.0
    status = "interrupted"
    try:
        if todo:
            n_workers = workers or _default_workers()
            runner = (_DaskRunner(n_workers, scheduler, warm) if use_dask else
                      _PoolRunner(n_workers, warm))
            say(f"{study.name}: {study.n_runs} runs ({study.n_points} points x "
                f"{study.ensemble.size}), {len(done)} done, {len(todo)} to run on "
                f"{runner.describe} -> {out}")
            t_loop = time.perf_counter()
            interrupted = _loop(study, runner, archive, todo[:todo_limit], executed,
                                progress)
            run_time = time.perf_counter() - t_loop
            interrupted = interrupted or todo_limit < len(todo)
        complete = not interrupted and len(archive.done()) >= study.n_runs
        status = "complete" if complete else "interrupted"
    except BaseException:
        complete = False
        raise
    finally:
        if runner is not None:
            runner.close(abort=not complete)
        failed = archive.failed()
        archive.close(status, complete)
    if complete:
        os.replace(part, out)
    path = out if complete else part
    elapsed = time.perf_counter() - t_start
    say(f"{len(executed)} runs in {elapsed:.1f} s; {failed} failed of {archive.n} in {path}")
    return Outcome(str(path), study.n_runs, archive.n, executed, len(done), failed,
                   interrupted, elapsed, runner.describe if runner else "", run_time)


def _loop(study, runner, archive, todo, executed, progress):
    """Submit with a bounded window, write each row as it arrives; True if interrupted."""
    from collections import deque

    pending = deque(todo)
    inflight = {}
    window = 2 * runner.slots
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), desc=study.name, unit="run", file=sys.stderr,
                   dynamic_ncols=True, smoothing=0.05)
    n_failed = 0
    try:
        with _StopOnSigint() as guard:
            while pending or inflight:
                while pending and len(inflight) < window and not guard.stop:
                    run = pending.popleft()
                    task = study.task(run)
                    inflight[runner.submit(task)] = (run, task)
                if guard.stop:
                    return True
                for fut in runner.wait(list(inflight), 0.2):
                    run, task = inflight.pop(fut)
                    res = runner.result(fut, task)
                    series = res.pop("series", None)
                    archive.add(_row(study, run, res), series)
                    executed.append(run.run_id)
                    n_failed += res["status"] != "ok"
                    if bar is not None:
                        bar.update(1)
                        if n_failed:
                            bar.set_postfix(failed=n_failed, refresh=False)
                if guard.stop:
                    return True
    finally:
        if bar is not None:
            bar.close()
    return False


# ---------------------------------------------------------------------------------------
# the command line
# ---------------------------------------------------------------------------------------

def add_parser(subparsers):
    """Add the ``sweep`` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser(
        "sweep", help="run a parameter study (grid, list or Latin hypercube) into one archive",
        description="Run every run of a study file in parallel and write one HDF5 archive "
                    "(summary table, optional time series). Exit codes: 0 all runs ok, 1 "
                    "some runs failed, 2 bad input, 130 interrupted (--resume continues).")
    p.add_argument("study", metavar="STUDY.yaml", help="study file")
    p.add_argument("-o", "--output", metavar="ARCHIVE.h5",
                   help="archive (HDF5); default STUDYNAME.h5")
    p.add_argument("--workers", type=int, metavar="N",
                   help="worker processes (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="address of an existing dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted study: run only the missing runs")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no messages")
    p.add_argument("--no-dask", action="store_true",
                   help="run on a local process pool instead of dask.distributed")
    p.set_defaults(func=cmd_sweep)
    return p


def cmd_sweep(args):
    """``rattle sweep``: returns the exit code (ModelError propagates: exit 2)."""
    study = load_study(args.study)
    out = Path(args.output) if args.output else Path(f"{study.name}.h5")
    progress = not args.quiet and sys.stderr.isatty()
    resume_hint = f"'rattle sweep {args.study} -o {out} --resume' continues"
    try:
        res = run_study(study, out, workers=args.workers, scheduler=args.scheduler,
                        use_dask=False if args.no_dask else None, resume=args.resume,
                        progress=progress, quiet=args.quiet)
    except KeyboardInterrupt:  # before the runs, or a second Ctrl-C: the archive is closed
        part = Path(f"{out}.part")
        where = f"the finished runs are in {part}; {resume_hint}" if part.exists() else \
            "no run was started"
        print(f"rattle: interrupted; {where}", file=sys.stderr)
        return 130
    if res.interrupted:
        print(f"rattle: interrupted: {res.n_done} of {res.n_runs} runs are in {res.path}; "
              f"{resume_hint}", file=sys.stderr)
        return 130
    if res.failed and not args.quiet:
        print(f"rattle: {res.failed} of {res.n_runs} runs failed; their errors are in "
              f"/summary/error of {res.path}", file=sys.stderr)
    return 1 if res.failed else 0
