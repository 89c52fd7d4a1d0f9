"""The ``rattle`` command line.

    rattle run [MODEL] [-o OUT.h5] [--set PATH=VALUE ...] [--t-end T] [--quiet] [--compression C]
               [--strict]
    rattle validate MODEL [--set ...] [--strict]
    rattle graph MODEL [--dot FILE]
    rattle blocks [NAME]
    rattle models
    rattle modes MODEL [--set ...] [--at SPEED] [--idle locked|free] [-o OUT.h5]
                 [--plot SHAPES.png] [--modes 10,12-14] [--band 100Hz..2kHz] [--block NAMES]
    rattle response MODEL --orders 2,4 --speed 800rpm..6000rpm [--points N] [--engine NAME]
                    [-o OUT.h5] [--plot OUT.png] [--set ...]
    rattle campbell MODEL --speed 800rpm..6000rpm [--points N] [--orders 2,4,6,8] [-o OUT.h5]
                    [--plot OUT.png] [--fmax FREQ] [--log] [--idle locked|free] [--set ...]
    rattle report RESULT.h5 [-o OUTDIR] [--window SECONDS | --per-revolution BODY] [--engine BODY]
    rattle export RESULT.h5 --to csv|mdf [--signals NAME|PATTERN ...] [--states] [-o OUT]
    rattle sweep STUDY.yaml [-o ARCHIVE.h5] [--workers N] [--scheduler ADDRESS] [--resume]
                 [--no-dask] [--max-runs N] [--strict]

Exit codes: 0 success, 2 bad input, 1 run-time failure (a sweep: some runs failed or were
lost), 130 interrupted (Ctrl-C), 143 stopped by SIGTERM (as Ctrl-C: a run keeps its samples).
"""
import argparse
import contextlib
import sys
from pathlib import Path

from . import __version__
from .core import collector
from .core.args import count
from .core.collector import startup_done
from .core.errors import ModelError, RattleError

DEFAULT_MODEL = "reference"


def _model_path(arg):
    """The model file: ``arg`` as :func:`rattle.models.find` finds it (a file, else a
    shipped model's name such as ``creep_1st``; a wrong name lists the shipped ones); no
    ``arg``: the reference model."""
    from .models import builtin, find

    if not arg:
        return builtin(DEFAULT_MODEL)
    return find(arg, "model", "MODEL")


def cmd_models(args):
    """``rattle models``: the shipped models and studies, one line each."""
    from .models import catalogue

    print(catalogue())
    return 0


def _load(args, t_end=None):
    """The model of ``args``; its plausibility warnings on stderr (errors with --strict)."""
    from .core.model import load_model

    model = load_model(_model_path(getattr(args, "model", None)), overrides=args.set or [],
                       max_samples=_max_samples(args), t_end=t_end,
                       strict=getattr(args, "strict", False))
    for w in model.warnings:
        print(w.warning(), file=sys.stderr)
    return model


def _max_samples(args):
    from .core.model import MAX_SAMPLES

    n = getattr(args, "max_samples", None)
    return MAX_SAMPLES if n is None else n


def _quantity(text, unit, option):
    """A command-line quantity (``'500 ms'``, ``2000rpm``) in the SI ``unit``; exit 2 if
    unreadable."""
    from .core.units import to_si

    try:
        return to_si(text, unit)
    except ValueError as exc:
        raise ModelError(str(exc), option) from None


#: the most speeds on a grid of rattle response / campbell (each one linearisation of the
#: model): 1e4 is minutes of computing; more is a typo, not a finer diagram
MAX_POINTS = 10_000
#: the most samples --max-samples may allow (a run writes them to disk as it goes)
MAX_SAMPLES_ALLOWED = 10 ** 12


def _steady_body(model):
    """(name, kind) of the body of the model's steady motion; (None, 'rotational') when it
    has none (the analyses then say that they need one)."""
    steady = model.initial.get("steady")
    if not steady:
        return None, "rotational"
    return steady[0], model.blocks[steady[0]].cls.kind


def cmd_run(args):
    from .core import outpath

    if args.output is not None:  # before the model: a bad -o fails at once
        outpath.check_output(args.output)
    t_end = None
    if args.t_end is not None:
        t_end = _quantity(args.t_end, "s", "--t-end")
    model = _load(args, t_end)
    # the default lands in the working directory, whatever the model's name holds
    out = Path(args.output) if args.output is not None else outpath.default_output(model.name)
    outpath.check_output(out)
    progress = not args.quiet and sys.stderr.isatty()
    with outpath.OutputLock(out) as lock:
        stale = lock.stale_part()
        if stale is not None:
            print(f"rattle: {stale} is left from a run that did not finish; this run "
                  f"replaces it", file=sys.stderr)
        if not args.quiet:
            print(f"rattle {__version__}: running {model.file} -> {out}", file=sys.stderr)
        from .core.run import simulate

        from .post.metrics import store_windowed

        startup_done()
        # the windowed metrics go into the .part before it is renamed (simulate's finalize)
        res = simulate(model, out=out, progress=progress, t_end=t_end, keep=False,
                       compression=args.compression, max_samples=_max_samples(args),
                       finalize=store_windowed)
    if not args.quiet:
        print(summary(res))
    for flag in res.flags or ():
        print(f"{out}: warning: implausible result: {flag}", file=sys.stderr)
    if args.strict and res.flags:
        from .core.errors import SolverError

        raise SolverError(f"the result in {out} is implausible (--strict): "
                          f"{'; '.join(res.flags)}")
    return 0


def summary(res):
    """The end-of-run summary: final speeds, impacts and peak force per pair, solver stats."""
    import math

    lay = res.layout
    st = res.stats
    lines = [f"model {res.model.name}: t = {st['t_final']:.6g} s"]
    lines.append("final speeds:")
    for d in lay.dofs:
        w = res.final_state[lay.ndof + d.index]
        if d.kind == "rotational":
            lines.append(f"  {d.name:<18} {w:12.4f} rad/s  {w * 30 / math.pi:10.1f} rpm")
        else:
            lines.append(f"  {d.name:<18} {w:12.4f} m/s    {w * 3.6:10.2f} km/h")
    if res.events:
        e_min = next(iter(res.events.values()))["impact_energy_threshold"]
        lines.append(f"contacts: entries, impacts (>= {e_min:g} J; drive / coast), peak "
                     "|force|, time in contact:")
        for name, ev in res.events.items():
            mx, mn = res.peaks.get(f"{name}.force", (None, None))
            peak = max(abs(mx), abs(mn)) if mx is not None else float("nan")
            tc = ev["time_contact_drive"] + ev["time_contact_coast"]
            entries = ev["entries_drive"] + ev["entries_coast"]
            lines.append(f"  {name:<18} {entries:7d}  {ev['impacts_drive']:7d} / "
                         f"{ev['impacts_coast']:<7d} {peak:12.4g} N   {tc:.4g} s")
    lines.append(
        f"solver {st['method']}: {st['steps']} steps ({st['rejected']} rejected), "
        f"{st['rhs_evaluations']} rhs evaluations, {st['events']} contacts located")
    lines.append(
        f"time: solve {st['solve_time']:.3f} s, write {st.get('write_time', 0.0):.3f} s "
        f"(in parallel), compile/cache {st['compile_time']:.3f} s ({st['cache']}), wall "
        f"{st['wall_time']:.3f} s")
    if res.flags:
        lines.append("implausible result (no driveline does this):")
        lines += [f"  {flag}" for flag in res.flags]
    else:
        lines.append(f"plausibility: {st.get('plausibility', 'ok')}")
    if res.path:
        lines.append(f"written: {res.path}")
    return "\n".join(lines)


def cmd_validate(args):
    from .core.graph import build_graph
    from .core.system import build_layout, recorded_signals

    model = _load(args)
    sg = build_graph(model)
    recorded_signals(build_layout(sg), model.record)
    n_bodies = len(model.bodies())
    n_warn = len(model.warnings)
    warned = f", {n_warn} warning{'s' if n_warn > 1 else ''}" if n_warn else ""
    print(f"{model.file}: OK ({n_bodies} bodies, {len(model.blocks) - n_bodies} blocks, "
          f"{len(sg.free_dofs)} degrees of freedom{warned})")
    return 0


def cmd_graph(args):
    from .core.graph import build_graph

    if args.dot:
        from .core.outpath import check_output

        check_output(args.dot, "--dot")
    model = _load(args)
    sg = build_graph(model)
    print(sg.describe(), end="")
    if args.dot:
        try:
            Path(args.dot).write_text(sg.to_dot())
        except OSError as exc:
            raise ModelError(f"cannot write {args.dot!r}: {exc.strerror}", "--dot") from None
        print(f"DOT written: {args.dot}")
    return 0


def cmd_blocks(args):
    from .core import registry

    reg = registry.registry()
    for i, spec in enumerate(args.plugin or []):  # document a plugin's blocks too
        registry.load_plugin(spec, Path.cwd(), "--plugin", None, f"--plugin[{i}]")
    if args.markdown:
        print(block_reference(reg), end="")
        return 0
    if args.name:
        cls = reg.get(args.name)
        if cls is None:
            import difflib

            close = difflib.get_close_matches(args.name, list(reg), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ModelError(f"no block type {args.name!r}{hint}", field="blocks")
        print(cls.describe(), end="")
        print(f"\nregistered from: {registry.origin(args.name)}")
        return 0
    width = max(len(n) for n in reg) if reg else 10
    for name in sorted(reg):
        origin = registry.origin(name)
        tag = "" if origin.startswith("entry point rattle.") else f"  [{origin}]"
        print(f"{name:<{width}}  {reg[name].summary}{tag}")
    return 0


def cmd_modes(args):
    """``rattle modes``: linear modes about the operating point; a table, -o an HDF5 group,
    --plot the mode shapes along the driveline (PNG)."""
    from .post.modes import analyse, plot, table, write_h5

    from .core.args import body_speed
    from .post.mode_select import parse_numbers, select

    _check_outputs(args)
    if args.modes is not None:
        parse_numbers(args.modes, 10 ** 9)  # its form, before anything is computed
    band = _band(args.band)
    block = [b.strip() for b in args.block.split(",") if b.strip()] if args.block else None
    model = _load(args)
    at = None
    if args.at is not None:  # in the units of the steady body: rpm, or km/h for a car
        at = body_speed(args.at, *_steady_body(model), "--at")
    startup_done()
    res = analyse(model, at=at, idle=args.idle)
    chosen = select(res, modes=args.modes, band=band, block=block)  # bad input: exit 2 now
    print(table(res))
    _write_outputs(args, res, write_h5, "modes",
                   lambda r, path: plot(r, path, selection=chosen))
    return 0


def _band(text, option="--band"):
    """--band LOW..HIGH of rattle modes (Hz; quantities such as 100Hz..2kHz), or None."""
    if text is None:
        return None
    lo, sep, hi = text.partition("..")
    if not sep:
        raise ModelError(f"expected a band LOW..HIGH such as 100Hz..2kHz, got {text!r}",
                         None, None, option)
    f0, f1 = _quantity(lo, "Hz", option), _quantity(hi, "Hz", option)
    if not 0 <= f0 < f1:
        raise ModelError(f"need 0 <= LOW < HIGH, got {text!r}", None, None, option)
    return f0, f1


def cmd_response(args):
    """``rattle response``: forced response to engine orders and the rattle onset ratio of
    each idle gear over a speed range; a table, -o an HDF5 group, --plot a PNG."""
    from .post.response import body_of, engine_blocks, forced_response, plot, table, write_h5

    _check_outputs(args)
    orders = _orders(args.orders)
    model = _load(args)
    # the grid is the speed of the engine's body; Omega = o omega_e > 0: at rest the free
    # driveline's rigid-body modes make it singular
    body = body_of(engine_blocks(model, args.engine)[0])
    omega = _speed_grid(args.speed, args.points, body, model.blocks[body].cls.kind,
                        low_zero=False)
    startup_done()
    res = forced_response(model, orders, omega, engine=args.engine)
    print(table(res))
    _write_outputs(args, res, write_h5, "response", plot)
    return 0


def cmd_campbell(args):
    """``rattle campbell``: natural frequencies vs engine speed and the crossings of the
    order lines; a table, -o an HDF5 group, --plot a PNG."""
    from .post.campbell import campbell, plot, steady_body, table, write_h5

    _check_outputs(args)
    orders = _orders(args.orders)
    fmax = _positive_quantity(args.fmax, "Hz", "--fmax")
    model = _load(args)
    omega = _speed_grid(args.speed, args.points, steady_body(model), "rotational",
                        low_zero=True)  # modes at rest: defined
    startup_done()
    res = campbell(model, omega, orders, idle=args.idle)
    print(table(res))
    _write_outputs(args, res, write_h5, "campbell",
                   lambda r, path: plot(r, path, fmax=fmax, log=args.log))
    return 0


def _positive_quantity(text, unit, option):
    """An optional positive finite quantity in ``unit`` (None if not given); exit 2 else."""
    import math

    if text is None:
        return None
    v = _quantity(text, unit, option)
    if not (v > 0 and math.isfinite(v)):
        raise ModelError(f"must be a positive {unit} value, got {text!r}", None, None, option)
    return v


def _check_outputs(args):
    """-o and --plot of rattle modes / response / campbell: writable paths, and matplotlib
    installed for --plot, before anything is computed."""
    from .core.outpath import check_output

    for path, option in ((args.output, "-o"), (getattr(args, "plot", None), "--plot")):
        if path is not None:
            check_output(path, option)
    if getattr(args, "plot", None) is not None:
        try:
            import matplotlib  # noqa: F401 (an optional extra)
        except ImportError:
            raise ModelError("needs matplotlib: pip install 'rattle[plot]'", None, None,
                             "--plot") from None


def _write_outputs(args, res, write_h5, group, plot=None):
    """Write ``res`` to -o (HDF5 group ``group``) and --plot (PNG), each if asked."""
    if args.output is not None:
        try:
            write_h5(res, args.output)
        except OSError as exc:  # not an HDF5 file, read-only, a full disk
            raise ModelError(f"cannot write {args.output!r}: {exc}", None, None, "-o") from None
        print(f"written: {args.output} (group /{group})")
    if plot is not None and args.plot is not None:
        plot(res, args.plot)
        print(f"plot written: {args.plot}")


def _orders(text):
    """--orders of rattle response and rattle campbell: positive finite numbers (per
    revolution), such as 2,4,6,8."""
    import math

    try:
        orders = [float(o) for o in text.split(",")]
    except ValueError:
        raise ModelError(f"expected orders such as 2,4,6,8, got {text!r}", None, None,
                         "--orders") from None
    if not all(o > 0 and math.isfinite(o) for o in orders):
        raise ModelError(f"orders must be positive finite numbers, got {text!r}", None, None,
                         "--orders")
    return orders


def _speed_grid(text, points, body, kind, low_zero):
    """The speed grid (SI) of --speed LOW..HIGH, in the units of ``body`` (core/args.py),
    and --points N (already a checked count) of rattle response and rattle campbell."""
    import numpy as np

    from .core.args import speed_range

    w0, w1 = speed_range(text, body, kind, "--speed", low_zero)
    return np.linspace(w0, w1, points)


SPEED_HELP = ("engine speed range, e.g. 800rpm..6000rpm; a bare number is rad/s")
POINTS_HELP = f"speeds on the grid, a whole number from 2 to {MAX_POINTS:,} (default 100)"


def _add_outputs(p, what, group, figure):
    """-o and --plot of rattle modes / response / campbell (see _write_outputs)."""
    p.add_argument("-o", "--output", metavar="OUT.h5",
                   help=f"also write {what} to this HDF5 file (group /{group})")
    p.add_argument("--plot", metavar="OUT.png",
                   help=f"{figure} as a PNG (needs matplotlib)")


def _add_set(p):
    p.add_argument("--set", action="append", metavar="PATH=VALUE",
                   help="override a parameter, e.g. mesh2.backlash=0.1mm (repeatable)")


def add_strict(p, what="a value outside its parameter's typical range"):
    """--strict of rattle run, validate and sweep (core/plausible.py)."""
    p.add_argument("--strict", action="store_true",
                   help=f"every plausibility warning is an error: {what} (exit 2)")


def add_idle_option(p):
    """--idle of rattle modes and rattle campbell (post/contacts.py)."""
    p.add_argument("--idle", choices=("locked", "free"), default="locked",
                   help="idle gears: 'locked' (the default) on the flank their drag presses "
                        "them against, so that every mesh is closed, the linear driveline "
                        "an NVH engineer expects; 'free' leaves each idle gear mid-gap, "
                        "without mesh stiffness: one rigid-body (0 Hz) mode per idle gear. "
                        "Loaded meshes are always closed on the drive flank")


def add_campbell_parser(subparsers):
    """Add the ``campbell`` subcommand to the CLI's subparsers."""
    p = subparsers.add_parser("campbell", help="Campbell diagram: natural frequencies vs "
                                               "engine speed and the engine order lines")
    p.add_argument("model")
    p.add_argument("--speed", required=True, metavar="LOW..HIGH",
                   help=SPEED_HELP + " (LOW may be 0: the modes at rest)")
    p.add_argument("--points", type=count("speeds", 2, MAX_POINTS), default=100, metavar="N",
                   help=POINTS_HELP)
    p.add_argument("--orders", default="2,4,6,8",
                   help="order lines per revolution, e.g. 2,4,6,8 (the default)")
    _add_outputs(p, "the diagram", "campbell", "frequency vs engine speed with the order lines")
    p.add_argument("--fmax", metavar="FREQ", help="top of the plot's frequency axis, e.g. "
                   "1000Hz or 1kHz (default: the highest order at the highest speed, +20 %%)")
    p.add_argument("--log", action="store_true", help="logarithmic frequency axis in the plot")
    _add_set(p)
    add_idle_option(p)
    p.set_defaults(func=cmd_campbell)
    return p


def block_reference(reg):
    """docs/blocks.md: every built-in block type as ``rattle blocks NAME`` documents it."""
    from .core import registry

    names = sorted(n for n in reg if registry.origin(n).startswith("entry point rattle."))
    out = ["# Block reference\n",
           "Every built-in block type, as `rattle blocks NAME` prints it. Generated by",
           "`rattle blocks --markdown > docs/blocks.md`; `tests/test_docs.py` fails when",
           "this file is stale. Units are SI; `[1]` is dimensionless.\n"]
    out += [f"- [`{n}`](#{n}): {reg[n].summary}" for n in names]
    for n in names:
        out.append(f"\n## {n}\n\n```text\n{reg[n].describe().rstrip()}\n```")
    return "\n".join(out) + "\n"


def add_report_parser(subparsers):
    """Add the ``report`` subcommand to the CLI's subparsers."""
    p = subparsers.add_parser("report", help="figures (PNG) and a summary page of a result "
                                             "file (needs matplotlib: rattle[plot])")
    p.add_argument("result", help="result file (HDF5) written by rattle run")
    p.add_argument("-o", "--output", metavar="OUTDIR",
                   help="folder for the figures and summary.md; default RESULT_report/")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--window", metavar="SECONDS",
                   help="fixed windows for the metrics vs engine speed, e.g. 0.05 or '50 ms'")
    g.add_argument("--per-revolution", metavar="BODY",
                   help="one window per revolution of this body")
    p.add_argument("--engine", metavar="BODY",
                   help="body whose speed is the engine speed (default: the first body "
                        "named like flywheel/engine/crank, else the first rotational one)")
    p.add_argument("--impact-energy", metavar="ENERGY",
                   help="count as impacts the entries of at least this energy "
                        "1/2 m_eq Xdot^2, e.g. '1e-6 J' (default: the run's "
                        "solver.impact_energy)")
    p.set_defaults(func=cmd_report)
    return p


def cmd_report(args):
    """``rattle report``: write the report, print the summary; returns the exit code."""
    from .post.report import make_report

    window = None
    if args.window is not None:
        window = _quantity(args.window, "s", "--window")
        if not window > 0:
            raise ModelError("must be positive", "--window", None, "window")
    e_min = None
    if args.impact_energy is not None:
        e_min = _quantity(args.impact_energy, "J", "--impact-energy")
        if not e_min >= 0:
            raise ModelError("must be 0 or more", "--impact-energy", None, "impact_energy")
    from .core.outpath import check_output_folder
    from .post.report import is_file, report_folder
    from .studies.report import is_study_archive, make_study_report

    if is_file(args.result):  # (make_report names a missing one)
        check_output_folder(report_folder(args.result, args.output))  # before any work
    study = is_study_archive(args.result)
    if study:  # its report plots the summary table: no engine speed, no windows
        _refuse_options(args, ("window", "engine", "per_revolution", "impact_energy"),
                        f"{args.result} is a study archive, whose report plots its summary "
                        f"table: OPTION applies to the result of a run")
    startup_done()
    if study:
        text, figures = make_study_report(args.result, args.output)
    else:
        text, figures = make_report(args.result, args.output, window=window,
                                    per_revolution=args.per_revolution, engine=args.engine,
                                    e_min=e_min)
    out = next(iter(figures.values())).parent if figures else args.output
    # the summary page is a file to open, not text for the terminal
    print(f"report written: {Path(out) / 'summary.md'} ({len(figures)} figures: "
          f"{', '.join(sorted(p.name for p in figures.values()))})")
    return 0


def add_export_parser(subparsers):
    """Add the ``export`` subcommand: a result's signals to CSV or MDF4 (post/export.py)."""
    p = subparsers.add_parser("export", help="export a result's signals to CSV or ASAM MDF4 "
                                             "(MDF4 needs asammdf: rattle[mdf])")
    p.add_argument("result", help="result file (HDF5) written by rattle run, or its .part")
    p.add_argument("--to", choices=("csv", "mdf"),
                   help="format: csv (header 'NAME [UNIT]') or mdf (MDF4 4.10); default "
                        "from -o's suffix (.csv, .mf4)")
    p.add_argument("--signals", nargs="+", metavar="NAME",
                   help="signals to export: names or patterns such as 'mesh*.force' "
                        "(several, or comma separated); default all")
    p.add_argument("--states", action="store_true", help="also export the state vector")
    p.add_argument("-o", "--output", metavar="OUT",
                   help="output file; default RESULT.csv / RESULT.mf4 beside the result")
    p.set_defaults(func=cmd_export)
    return p


def cmd_export(args):
    """``rattle export``: write the file, print what it holds."""
    from .post.export import export

    to = args.to
    if to is None:
        suffix = Path(args.output).suffix.lower() if args.output else ""
        to = {".csv": "csv", ".mf4": "mdf", ".mdf": "mdf"}.get(suffix)
        if to is None:
            raise ModelError("give the format (csv or mdf), or an -o ending in .csv or .mf4",
                             None, None, "--to")
    patterns = [p.strip() for s in args.signals or [] for p in s.split(",") if p.strip()]
    startup_done()
    out, n, samples = export(args.result, to, args.output, patterns or None, args.states)
    print(f"exported: {out} ({n} signals, {samples} samples)")
    return 0


def _refuse_options(args, names, why):
    """Options that do not apply to the input: the first of ``names`` given is bad input
    (``why``, OPTION replaced by its name)."""
    for name in names:
        if getattr(args, name, None) is not None:
            option = "--" + name.replace("_", "-")
            raise ModelError(why.replace("OPTION", option), None, None, option)


def build_parser():
    ap = argparse.ArgumentParser(prog="rattle", description=__doc__.split("\n")[0])
    ap.add_argument("--version", action="version", version=f"rattle {__version__}")
    ap.add_argument("-v", "--verbose", action="store_true",
                    help="more messages (debug level), e.g. the cache and compile steps")
    sub = ap.add_subparsers(dest="command", required=True)

    def add_max_samples(p):
        p.add_argument("--max-samples", type=count("samples", 1, MAX_SAMPLES_ALLOWED),
                       metavar="N",
                       help="allow a run to write more than 1e7 samples "
                       "((t_end - t_start) x sample_rate)")

    p = sub.add_parser("run", help="run a model (default: the built-in reference model)")
    p.add_argument("model", nargs="?", help="model file (YAML)")
    p.add_argument("-o", "--output", help="result file (HDF5); default MODELNAME.h5 in the "
                   "working directory")
    p.add_argument("--t-end", help="end time, e.g. 0.5 or '500 ms'")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary")
    p.add_argument("--compression", choices=("gzip", "lzf", "none"), default="gzip",
                   help="HDF5 compression of the samples (default gzip, level 1; lzf needs "
                   "h5py to read; none: 1.7x larger files)")
    _add_set(p)
    add_max_samples(p)
    add_strict(p, "a value outside its parameter's typical range (exit 2, nothing runs), "
                  "an implausible result (exit 1, the file is written)")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("models", help="list the shipped models and studies (run them by "
                                      "name: rattle run demo, rattle sweep demo_sweep)")
    p.set_defaults(func=cmd_models)

    p = sub.add_parser("validate", help="check a model file without running it")
    p.add_argument("model")
    _add_set(p)
    add_max_samples(p)
    add_strict(p)
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("graph", help="print the system graph (bodies, couplings, DOFs)")
    p.add_argument("model")
    p.add_argument("--dot", help="also write the graph as Graphviz DOT to this file")
    _add_set(p)
    p.set_defaults(func=cmd_graph)

    p = sub.add_parser("blocks", help="list block types, or document one")
    p.add_argument("name", nargs="?")
    p.add_argument("--plugin", action="append", metavar="FILE",
                   help="load a plugin (a .py file or a module) and document its blocks too")
    p.add_argument("--markdown", action="store_true",
                   help="print the reference of every built-in block (docs/blocks.md)")
    p.set_defaults(func=cmd_blocks)

    p = sub.add_parser("modes", help="natural frequencies, damping and mode shapes about "
                                     "the operating point (linearised model)")
    p.add_argument("model")
    p.add_argument("--at", metavar="SPEED",
                   help="speed of the steady motion (initial.steady) in its body's units: "
                        "rpm or rad/s for a rotational body, km/h or m/s for a translational "
                        "one (a bare number: rad/s or m/s); 0 (at rest) is allowed")
    _add_outputs(p, "the modes", "modes", "the mode shapes along the driveline (by default "
                 "the modes in which the gearbox takes part, at most 8)")
    p.add_argument("--modes", metavar="LIST", help="plot these modes, by number: 10,12-14")
    p.add_argument("--band", metavar="LOW..HIGH", help="plot the modes with f_n in this "
                   "band, e.g. 100Hz..2kHz")
    p.add_argument("--block", metavar="NAMES", help="plot the modes dominated by these blocks "
                   "or bodies (names or patterns: mesh*,clutch), or 'gearbox'")
    add_idle_option(p)
    _add_set(p)
    p.set_defaults(func=cmd_modes)

    p = sub.add_parser("response", help="steady-state response to engine orders over a "
                                        "speed range and the rattle onset of each idle gear")
    p.add_argument("model")
    p.add_argument("--orders", required=True, help="engine orders per crank revolution, "
                   "e.g. 2,4 (several: their onset ratios are summed, the worst case)")
    p.add_argument("--speed", required=True, metavar="LOW..HIGH",
                   help=SPEED_HELP + " (0 < LOW: the response at rest is not defined)")
    p.add_argument("--points", type=count("speeds", 2, MAX_POINTS), default=100, metavar="N",
                   help=POINTS_HELP)
    p.add_argument("--engine", metavar="NAME",
                   help="the block whose orders excite (an engine, a harmonic_torque by "
                        "angle, a plugin that declares its orders; default: every such "
                        "block, when they all drive one body; else those on the "
                        "initial.steady body)")
    _add_outputs(p, "the curves", "response", "onset ratio vs engine speed")
    _add_set(p)
    p.set_defaults(func=cmd_response)

    from .studies.sweep_cli import add_parser as add_sweep_parser

    add_campbell_parser(sub)
    add_report_parser(sub)
    add_export_parser(sub)
    add_sweep_parser(sub)
    return ap


def _configure_logging(args):
    """rattle's messages (``logging.getLogger("rattle")``) on stderr: info by default,
    warnings only with --quiet, debug with --verbose."""
    import logging

    level = (logging.DEBUG if getattr(args, "verbose", False) else
             logging.WARNING if getattr(args, "quiet", False) else logging.INFO)
    log = logging.getLogger("rattle")
    log.setLevel(level)
    if not any(getattr(h, "_rattle", False) for h in log.handlers):
        class StderrHandler(logging.StreamHandler):
            def emit(self, record):
                self.stream = sys.stderr  # the one of the moment (tests replace it)
                super().emit(record)

        handler = StderrHandler()
        handler.setFormatter(logging.Formatter("rattle: %(message)s"))
        handler._rattle = True
        log.addHandler(handler)
        log.propagate = False


def main(argv=None):
    """Run one command; returns its exit code (argparse's own refusals included: 2, and 0
    for --help and --version), so that programs and tests may call it in-process."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # argparse has printed its message (or the help)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    _configure_logging(args)
    try:
        with _sigterm_interrupts():
            code = args.func(args)
        sys.stdout.flush()  # here, where a broken pipe can still be caught
        return code
    except BrokenPipeError as exc:
        if not _stdout_broken():  # another pipe (a worker's): a run-time failure
            print(f"rattle: error: broken pipe: {exc}", file=sys.stderr)
            return 1
        _silence_stdout()  # `rattle blocks | head`: the reader has what it wanted
        return 0
    except RattleError as exc:
        print(f"rattle: error: {exc}", file=sys.stderr)
        partial = getattr(exc, "partial", None)
        if partial:
            print(f"rattle: the samples computed so far are in {partial}", file=sys.stderr)
        if getattr(exc, "fatal", False):  # the HDF5 library cannot go on after a failed write
            print("rattle: the HDF5 library failed to write the file; rattle ends at once",
                  file=sys.stderr)
            sys.stdout.flush()
            sys.stderr.flush()
            import os

            os._exit(exc.exit_code)
        return exc.exit_code
    except KeyboardInterrupt as exc:
        import signal

        signum = getattr(exc, "signum", signal.SIGINT)
        partial = getattr(exc, "partial", None)
        where = f"; the samples computed so far are in {partial}" if partial else ""
        how = "interrupted" if signum == signal.SIGINT else \
            f"stopped by {signal.Signals(signum).name}"
        print(f"rattle: {how}{where}", file=sys.stderr)
        return 128 + signum


@contextlib.contextmanager
def _sigterm_interrupts():
    """SIGTERM (kill) stops a command as Ctrl-C does, whatever it is doing: it raises
    :class:`~rattle.core.errors.Interrupted` (a KeyboardInterrupt), so that a run keeps its
    samples and says where, with exit code 143 (a sweep catches both signals itself). Only
    in the main thread; the handler before is restored after."""
    import signal

    from .core.errors import Interrupted

    def stop(signum, frame):
        raise Interrupted(signum)

    try:
        old = signal.signal(signal.SIGTERM, stop)
    except ValueError:  # not the main thread: signals are not ours to catch
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old if old is not None else signal.SIG_DFL)


def console():
    """The ``rattle`` command (and ``python -m rattle``): :func:`main`, then the process ends.

    A command's start-up (importing numba, numpy and networkx, reading the model) makes
    over a hundred thousand objects that the collector tracks and that live as long as the
    process; its passes over them cost 0.08 s of a warm run and freed nothing. So the
    collector is off until the command says its start-up is done (:func:`startup_done`),
    then on again with everything made so far frozen (``gc.freeze``: never scanned again).
    At the end the rest is frozen too: the interpreter's last collections of numba's
    objects took 0.2-0.35 s. Only here, not in ``main``, which tests and other programs
    call."""
    import gc

    collector.hold()
    try:
        return main()
    finally:
        startup_done()
        gc.freeze()


def _stdout_broken():
    """True if the reader of stdout has gone (the pipe reports an error or a hang-up)."""
    import select

    try:
        poll = select.poll()
        poll.register(sys.stdout.fileno(), select.POLLOUT)
        return any(ev & (select.POLLERR | select.POLLHUP) for _, ev in poll.poll(0))
    except (OSError, ValueError, AttributeError):
        return True  # no usable stdout at all: nothing to report on it either


def _silence_stdout():
    """After a broken pipe, point stdout at /dev/null so that the interpreter's final flush
    does not raise again."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":  # python -m rattle.cli: the package's module, not a second copy
    from rattle import cli

    sys.exit(cli.console())
