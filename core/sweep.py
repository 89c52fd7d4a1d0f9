"""Parameter sweeps and design studies: ``rattle sweep STUDY.yaml -o ARCHIVE.h5``.

A study runs one base model many times with different parameter values, in parallel
(dask.distributed, or a plain process pool), and keeps every run's rattle metrics in one
HDF5 archive that only the client process writes.

Study file
----------
::

    rattle_study: 1                  # format version (optional)
    name: demo_backlash              # default: the file's stem
    model: demo                      # a built-in model, or a file relative to this one
    set:                             # fixed overrides, exactly like --set
      scenario.sample_rate: 10 kHz   #   (a mapping, or a list of "PATH=VALUE" strings)
    t_end: 0.1 s                     # optional: the end time of every run
    vary:                            # the varied parameters: any --set path
      rattle2.backlash: [0.06 mm, 0.08 mm, 0.10 mm, 0.12 mm]
      idler.J: {linspace: [4.0e-4 kg m^2, 9.0e-4 kg m^2], num: 3}
    design: grid                     # grid (default) | list | lhs
    ensemble:                        # optional: K perturbed runs per design point
      size: 4
      seed: 7
      perturb: {path: initial.idler.theta, scale: 1e-9 rad}
    metrics: all                     # or names / glob patterns: [rattle2.*, "final.*"]
    save_series: false               # true (or a list of signals): each run's time series

Designs:

- ``grid``: the full factorial of the value lists under ``vary`` (the last parameter
  varies fastest). A value list is a list, a single value, ``{linspace: [lo, hi], num: N}``
  or ``{logspace: [lo, hi], num: N}`` (N values, evenly or geometrically spaced in SI).
  Without ``vary``, the one point of the base model (an ensemble of it).
- ``list``: explicit rows, ``design: {type: list, rows: [[v1, v2], ...]}`` with
  ``vary: [PATH1, PATH2]``, or rows as mappings ``{PATH1: v1, PATH2: v2}`` (``vary``
  may then be left out).
- ``lhs``: a Latin hypercube, ``design: {type: lhs, n: 20, seed: 1}`` with
  ``vary: {PATH: [lo, hi]}``: each of the n equal strata of every range holds exactly one
  point; the same seed gives the same design.

Values may carry units (``"0.06 mm"``); they are converted to the parameter's SI unit when
the study is read, and each run gets them as SI numbers. ``ensemble`` adds ``size`` runs per
design point whose ``perturb.path`` (an initial angle, typically) is shifted by a seeded
uniform random amount in [-scale, +scale]: rattle impacts are chaotic, so compare their
statistics over the ensemble, not run by run. Run ``r`` is design point ``r // size``,
member ``r % size``.

Archive layout (HDF5, written by the client as ``ARCHIVE.h5.part``, renamed to
``ARCHIVE.h5`` when every run is done)::

    /                      attrs: format (rattle-study/1), rattle_version, created,
                                  study_name, model_name, n_runs, n_done, complete, status
    /study                 attrs: fingerprint, design, n_points, n_runs, ensemble_size,
                                  ensemble_seed, perturb_path, perturb_scale, perturb_unit,
                                  metrics, save_series, lhs_n, lhs_seed (lhs only)
    /study/yaml            the study file's text; attr file
    /study/model_yaml      the base model file's text; attrs: file, overrides (the fixed ones)
    /study/points/PATH     (n_points,) the design: each varied parameter in SI, attr unit
    /summary/COLUMN        (n_runs,) one dataset per column, one row per finished run:
        run_id, point, member           int64
        PATH                            each varied parameter, SI (attr unit); text for
                                        choice / text parameters, JSON for lists / tables
        perturbation                    the ensemble offset of perturb.path (attr unit)
        status                          "ok" or "failed"
        error                           the error message of a failed run ("" if ok)
        wall_time, solve_time           s: the whole task in the worker, and the solve
        steps                           solver steps (-1 if failed)
        cache                           "hit" when the worker loaded the compiled system
                                        from numba's on-disk cache, "miss" if it compiled
        worker, worker_rss              pid and resident memory (B) of the worker process
        PAIR.METRIC                     rattle metrics (rattle.core.analysis.flat_metrics),
                                        attr unit; NaN where a run failed
        final.DOF.omega                 final speed of every degree of freedom
    /runs/NNNN/...         only with save_series: time, signals/BLOCK/OUTPUT (attr unit)
                           and events/PAIR/{time, flank, velocity} of run NNNN

Rows are appended (and flushed) the moment each run ends, in the order the runs finish;
the complete archive is sorted by run_id. ``--resume`` opens ``ARCHIVE.h5.part``, keeps
every row (status ok or failed) and runs only the run_ids that are missing. Read the
summary with :func:`load_summary` (numpy arrays; ``.to_frame()`` for pandas), or with
plain h5py: ``{k: f["summary"][k][()] for k in f["summary"]}``. While a study runs, HDF5
file locking keeps readers out of the ``.part`` file; ``HDF5_USE_FILE_LOCKING=FALSE`` lets
you peek.

Execution: the client compiles the model's topology once (a tiny run fills numba's on-disk
cache); each worker process then loads the machine code from that cache once, and every
run after that only loads the model and integrates. Workers return small dicts (metrics,
status, times, error text, optional series); they never touch the archive. Exit codes of
``rattle sweep``: 0 all runs ok, 1 some runs failed (the archive is complete all the same),
2 bad input, 130 interrupted (``--resume`` continues).
"""
from dataclasses import dataclass, field
import datetime as _dt
import fnmatch
import hashlib
import itertools
import json
import math
import os
from pathlib import Path
import signal
import sys
import time
import traceback

from .errors import ModelError, ModelErrors, RattleError

FORMAT = "rattle-study/1"
STUDY_KEYS = ("rattle_study", "name", "description", "model", "set", "t_end", "vary",
              "design", "ensemble", "metrics", "save_series")
DESIGNS = ("grid", "list", "lhs")
INT_COLUMNS = ("run_id", "point", "member", "steps", "worker", "worker_rss")
TEXT_COLUMNS = ("status", "error", "cache")
RESERVED = INT_COLUMNS + TEXT_COLUMNS + ("perturbation", "wall_time", "solve_time")
COLUMN_DOC = {
    "run_id": ("1", "run number: point * ensemble_size + member"),
    "point": ("1", "design point"),
    "member": ("1", "ensemble member"),
    "status": ("", "ok or failed"),
    "error": ("", "error message of a failed run"),
    "wall_time": ("s", "wall time of the whole run in the worker (load, solve, metrics)"),
    "solve_time": ("s", "time spent integrating"),
    "steps": ("1", "solver steps (-1 if the run failed)"),
    "worker": ("1", "process id of the worker that ran it"),
    "worker_rss": ("B", "resident memory of the worker process after the run"),
    "cache": ("", "hit: the worker loaded the compiled system from numba's on-disk cache; "
                  "miss: it compiled it"),
}
METRIC_UNITS = {
    "impacts": "1", "impacts_drive": "1", "impacts_coast": "1", "impact_rate": "1/s",
    "v_impact_mean": "m/s", "v_impact_max": "m/s", "v_impact_rms": "m/s",
    "impact_energy": "J", "rattle_power": "W", "force_peak": "N", "force_rms": "N",
    "force_std": "N", "impulse_per_impact": "N*s", "separation_fraction": "1",
}


# ---------------------------------------------------------------------------------------
# the study file
# ---------------------------------------------------------------------------------------

@dataclass
class Varied:
    """One varied parameter: its --set path and how its values are read."""

    path: str
    unit: str  # SI unit; "" when not known (a model parameter used nowhere numeric)
    kind: str  # "number" (SI float), "text", "list" or "table" (stored as JSON text), or
    #            "auto" (a model parameter of unknown unit: numbers as given, else text)
    structural: bool  # may change the compiled topology (int, list, table, choice...)
    line: int = None


@dataclass
class Ensemble:
    """K runs per design point, with a seeded perturbation of one numeric path."""

    size: int = 1
    seed: int = 0
    path: str = None
    scale: float = 0.0
    unit: str = ""
    base: float = 0.0  # the path's value in the base model (with the fixed overrides)


@dataclass
class RunSpec:
    """One run of a study: which design point and member, and its --set overrides."""

    run_id: int
    point: int
    member: int
    values: tuple
    perturbation: float
    overrides: list


@dataclass
class Study:
    """A checked study: the base model, the design points and the run options."""

    file: str
    text: str
    name: str
    model_file: str
    model_text: str
    model_name: str
    fixed: list  # "PATH=VALUE" overrides of every run (t_end included)
    params: list  # [Varied]
    design: str
    points: list  # [tuple of values, in the order of params]
    ensemble: Ensemble
    metrics: list = None  # glob patterns, or None for all
    save_series: object = False  # False, True or a list of signal names
    options: dict = field(default_factory=dict)  # lhs: n, seed
    lines: dict = field(default_factory=dict)  # key -> line in the study file
    scenario: dict = field(default_factory=dict)  # the base model's scenario (SI)

    @property
    def n_points(self):
        return len(self.points)

    @property
    def n_runs(self):
        return len(self.points) * self.ensemble.size

    def runs(self):
        """Every run of the study, in run_id order."""
        out = []
        K = self.ensemble.size
        names = [p.path for p in self.params]
        for i, values in enumerate(self.points):
            base_over = self.fixed + [f"{p.path}={_override_text(p, v)}"
                                      for p, v in zip(self.params, values)]
            for m in range(K):
                delta = 0.0
                over = list(base_over)
                ens = self.ensemble
                if ens.path:
                    delta = perturbation(ens.seed, i, m, ens.scale)
                    base = values[names.index(ens.path)] if ens.path in names else ens.base
                    over.append(f"{ens.path}={float(base) + delta!r}")
                out.append(RunSpec(i * K + m, i, m, tuple(values), delta, over))
        return out

    def task(self, run, overrides=None):
        """The small, picklable job description a worker gets for ``run``."""
        return {"run_id": None if run is None else run.run_id,
                "model_file": self.model_file, "model_text": self.model_text,
                "overrides": list(run.overrides if overrides is None else overrides),
                "metrics": self.metrics, "series": self.save_series}

    def fingerprint(self):
        """A hash of everything that determines the runs (not comments or layout)."""
        ens = self.ensemble
        blob = json.dumps({
            "model": self.model_text, "fixed": self.fixed,
            "params": [(p.path, p.unit, p.kind) for p in self.params],
            "points": [[_json_value(v) for v in pt] for pt in self.points],
            "ensemble": [ens.size, ens.seed, ens.path, ens.scale],
            "metrics": self.metrics, "series": self.save_series,
        }, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:32]


def perturbation(seed, point, member, scale):
    """The seeded ensemble offset of (point, member): uniform in [-scale, +scale]."""
    import numpy as np

    rng = np.random.default_rng([int(seed), int(point), int(member)])
    return float(scale * (2.0 * rng.random() - 1.0))


def _json_value(v):
    return v if isinstance(v, (int, float, str)) else json.dumps(_plain(v))


def _plain(obj):
    """LineDict / LineList / tuples to plain dicts and lists (for json and yaml dumps)."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj


def _override_text(param, value):
    """VALUE of a PATH=VALUE override: SI numbers exactly (repr), anything else as JSON."""
    if param.kind == "number" and isinstance(value, float):
        return repr(value)
    return json.dumps(_plain(value))


def _column_value(param, value):
    if param.kind in ("list", "table"):
        return json.dumps(_plain(value))
    return value


def _suggest(word, options):
    import difflib

    close = difflib.get_close_matches(str(word), [str(o) for o in options], n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _line(mapping, key):
    return mapping.line_of(key) if hasattr(mapping, "line_of") else None


def _resolve_model(ref, study_file, line):
    """The base model's path: a file relative to the study, or a built-in model."""
    from ..models import MODELS_DIR, builtin

    if not isinstance(ref, str) or not ref.strip():
        raise ModelError("expected a model file or a built-in model name", study_file, line,
                         "model")
    base = Path(study_file).parent if study_file and not study_file.startswith("<") \
        else Path.cwd()
    cand = Path(ref) if Path(ref).is_absolute() else base / ref
    if cand.is_file():
        return cand.resolve()
    if "/" not in ref and builtin(Path(ref).stem).is_file():
        return builtin(Path(ref).stem)
    names = sorted(p.stem for p in MODELS_DIR.glob("*.yaml"))
    raise ModelError(f"model {ref!r} not found: neither a file relative to the study "
                     f"({cand}) nor a built-in model ({', '.join(names)})"
                     f"{_suggest(ref, names)}", study_file, line, "model")


def _fixed_overrides(raw, file, line):
    """``set:`` as "PATH=VALUE" strings, and the study line of each path."""
    out, lines = [], {}
    if raw is None:
        return out, lines
    if isinstance(raw, dict):
        for path, value in raw.items():
            out.append(f"{path}={json.dumps(_plain(value))}")
            lines[str(path)] = _line(raw, path)
        return out, lines
    if isinstance(raw, list):
        for i, text in enumerate(raw):
            if not isinstance(text, str) or "=" not in text:
                raise ModelError("expected PATH=VALUE, e.g. mesh2.backlash=0.1mm", file,
                                 _line(raw, i), f"set[{i}]")
            out.append(text)
            lines[text.partition("=")[0].strip()] = _line(raw, i)
        return out, lines
    raise ModelError("'set' must map parameter paths to values (or list PATH=VALUE)", file,
                     line, "set")


def _from_study(exc, file, lines):
    """Point a model error caused by a ``set:`` override at its line in the study file."""
    items = exc.errors if isinstance(exc, ModelErrors) else [exc]
    out = []
    for e in items:
        if e.file == "--set":
            key = (e.field or "").removeprefix("blocks.")
            line = lines.get(key)
            msg = e.message.split(" (from --set ")[0]
            out.append(ModelError(msg, file, line, f"set.{key}"))
        else:
            out.append(e)
    return out[0] if len(out) == 1 else ModelErrors(out)


def _raw_model(model):
    """The base model file's YAML tree (for the units of model parameters)."""
    from .yamlio import load_text

    try:
        return load_text(model.text, model.file)
    except ModelError:
        return {}


def _path_info(model, raw_model, path, file, line, field=None):
    """(SI unit, kind, structural) of a --set path in ``model``; ModelError if unknown."""
    from .block import Body
    from .model import SCENARIO_FIELDS, SOLVER_FIELDS

    parts = path.split(".")
    field = field or f"vary.{path}"
    if path in RESERVED:
        raise ModelError(f"{path!r} is a reserved column name of the summary", file, line,
                         field)
    if len(parts) == 1:
        if path not in model.parameters:
            raise ModelError(f"no model parameter {path!r}"
                             f"{_suggest(path, list(model.parameters))}; use BLOCK.PARAM for "
                             f"a block parameter", file, line, field)
        uses = set()
        for name, blk in (raw_model.get("blocks") or {}).items():
            spec = model.blocks.get(str(name))
            if spec is None or not isinstance(blk, dict):
                continue
            for key, v in blk.items():
                if v == f"${path}":
                    prm = next((p for p in spec.cls.params if p.name == key), None)
                    uses.add((prm.unit, prm.kind) if prm else ("", "raw"))
        if len(uses) == 1:
            unit, kind = next(iter(uses))
            if kind == "scalar":
                return unit, "number", False
        return "", "auto", True
    head = parts[0]
    if head in ("scenario", "solver") and len(parts) == 2:
        fields = SCENARIO_FIELDS if head == "scenario" else SOLVER_FIELDS
        if head == "solver" and parts[1] == "method":
            return "", "text", True
        if parts[1] not in fields:
            raise ModelError(f"unknown {head} setting {parts[1]!r}"
                             f"{_suggest(parts[1], list(fields))}", file, line, field)
        return fields[parts[1]][0], "number", False
    if head == "initial" and len(parts) == 3:
        who, what = parts[1], parts[2]
        if who == "steady":
            if "steady" not in model.initial:
                raise ModelError("the base model has no initial.steady (give "
                                 "initial.steady.body in 'set:')", file, line, field)
            if what == "body":
                return "", "text", False
            if what == "omega":
                body = model.initial.get("steady", (None,))[0]
                trans = body and model.blocks[body].cls.kind != "rotational"
                return ("m/s" if trans else "rad/s"), "number", False
        spec = model.blocks.get(who)
        if spec is not None and issubclass(spec.cls, Body):
            rot = spec.cls.kind == "rotational"
            units = {"theta": "rad" if rot else "m", "x": "m", "omega": "rad/s" if rot
                     else "m/s", "v": "m/s"}
            if what in units:
                return units[what], "number", False
            raise ModelError(f"unknown initial value {what!r} (theta, omega)", file, line,
                             field)
        if spec is not None:
            states = {s.name: s for s in spec.cls.internal_states(spec.values)}
            if what in states:
                return states[what].unit, "number", False
            raise ModelError(f"block {who!r} has no internal state {what!r}"
                             f"{_suggest(what, list(states))}", file, line, field)
        raise ModelError(f"unknown body {who!r}{_suggest(who, list(model.blocks))}", file,
                         line, field)
    if len(parts) == 2 and head in model.blocks:
        spec = model.blocks[head]
        if parts[1] in ("type", "connect", "inputs"):
            raise ModelError(f"a study cannot vary {parts[1]!r}", file, line, field)
        prm = next((p for p in spec.cls.params if p.name == parts[1]), None)
        if prm is None:
            names = [p.name for p in spec.cls.params]
            raise ModelError(f"block {head!r} ({spec.cls.name}) has no parameter "
                             f"{parts[1]!r}{_suggest(parts[1], names)}", file, line, field)
        if prm.kind == "scalar":
            return prm.unit, "number", False
        if prm.kind == "int":
            return prm.unit, "number", True
        if prm.kind in ("choice", "text"):
            return "", "text", True
        return prm.unit, prm.kind, True
    raise ModelError(f"unknown parameter path {path!r}"
                     f"{_suggest(head, list(model.blocks))}", file, line, field)


def _base_value(model, path, unit, file, line):
    """The value of a numeric path in the loaded base model (for the ensemble offset)."""
    parts = path.split(".")
    field = "ensemble.perturb.path"
    if len(parts) == 1:
        return _number(model.parameters.get(path), unit, file, line, field)
    if parts[0] in ("scenario", "solver"):
        return float(getattr(model, parts[0])[parts[1]])
    if parts[0] == "initial":
        who, what = parts[1], parts[2]
        what = {"x": "theta", "v": "omega"}.get(what, what)
        if who in model.initial and who != "steady":
            if what in model.initial[who]:
                return float(model.initial[who][what])
        spec = model.blocks.get(who)
        from .block import Body

        if spec is not None and issubclass(spec.cls, Body):
            if what == "omega" and "steady" in model.initial:
                raise ModelError("cannot perturb an initial speed that 'steady' sets; give "
                                 f"{path} explicitly in 'set:' or perturb an initial angle",
                                 file, line, field)
            return 0.0
        if spec is not None:
            st = {s.name: s for s in spec.cls.internal_states(spec.values)}[what]
            return float(spec.initial.get(what, st.initial))
    blk = model.blocks[parts[0]]
    return float(blk.values[parts[1]])


def _number(value, unit, file, line, field):
    from .units import UnitMismatch, to_si

    try:
        return to_si(value, unit)
    except UnitMismatch as exc:
        raise ModelError(f"unit mismatch: {exc}", file, line, field) from None
    except ValueError as exc:
        raise ModelError(str(exc), file, line, field) from None


def _value(param, raw, file, line, field):
    """One design value of ``param`` from the study file (SI float, text or raw)."""
    if param.kind == "number":
        return _number(raw, param.unit, file, line, field)
    if param.kind == "text":
        if isinstance(raw, (dict, list)):
            raise ModelError("expected a single value", file, line, field)
        return str(raw)
    if param.kind == "auto":  # a model parameter of unknown unit: numbers kept as SI
        if isinstance(raw, (int, float)) and not isinstance(raw, bool):
            return float(raw)
        return raw if isinstance(raw, str) else _plain(raw)
    return _plain(raw)


def _spaced(param, spec, file, line, field):
    """Values of ``{linspace: [lo, hi], num: N}`` or ``{logspace: ...}``."""
    import numpy as np

    kind = "linspace" if "linspace" in spec else "logspace"
    unknown = set(spec) - {kind, "num"}
    if unknown:
        raise ModelError(f"unknown key {sorted(unknown)[0]!r} in a {kind} (give "
                         f"{{{kind}: [lo, hi], num: N}})", file, line, field)
    ends = spec[kind]
    if not isinstance(ends, list) or len(ends) not in (2, 3):
        raise ModelError(f"expected {{{kind}: [lo, hi], num: N}}", file, line, field)
    num = ends[2] if len(ends) == 3 else spec.get("num")
    if not isinstance(num, int) or isinstance(num, bool) or num < 1:
        raise ModelError(f"{kind} needs num, an integer >= 1", file, line, field)
    if param.kind != "number":
        raise ModelError(f"a {kind} needs a numeric parameter", file, line, field)
    lo, hi = (_number(v, param.unit, file, line, field) for v in ends[:2])
    if kind == "logspace":
        if not (lo > 0 and hi > 0):
            raise ModelError("a logspace needs lo > 0 and hi > 0", file, line, field)
        vals = np.geomspace(lo, hi, num)
    else:
        vals = np.linspace(lo, hi, num)
    return [float(v) for v in vals]


def _grid_values(param, raw, file, line):
    field = f"vary.{param.path}"
    if isinstance(raw, dict) and ("linspace" in raw or "logspace" in raw):
        return _spaced(param, raw, file, line, field)
    if isinstance(raw, dict):
        raise ModelError("expected a list of values, a single value or {linspace: [lo, hi], "
                         "num: N}", file, line, field)
    depth = {"list": 1, "table": 2}.get(param.kind, 0)  # nesting of ONE value
    items = raw if isinstance(raw, list) and _nested(raw, depth + 1) else [raw]
    if not items:
        raise ModelError("empty list of values", file, line, field)
    return [_value(param, v, file, _line(raw, i) if isinstance(raw, list) else line, field)
            for i, v in enumerate(items)]


def _nested(value, depth):
    """True if ``value`` is a list nested ``depth`` deep in every first element."""
    for _ in range(depth):
        if not isinstance(value, list) or not value:
            return False
        value = value[0]
    return True


def grid_design(value_lists):
    """Full factorial of the value lists: every combination, the last varying fastest."""
    return [tuple(p) for p in itertools.product(*value_lists)]


def lhs_design(ranges, n, seed):
    """Latin hypercube of ``n`` points over ``ranges`` [(lo, hi), ...], seeded.

    Each range is cut into n equal strata; every stratum of every dimension holds exactly
    one point, at a uniform random place inside it. Returns an (n, d) array.
    """
    import numpy as np

    rng = np.random.default_rng(int(seed))
    d = len(ranges)
    out = np.empty((n, d))
    for j, (lo, hi) in enumerate(ranges):
        u = (rng.permutation(n) + rng.random(n)) / n
        out[:, j] = lo + u * (hi - lo)
    return out


def _design_section(raw, file, line):
    """(type, options) of ``design:``."""
    if raw is None:
        return "grid", {}
    if isinstance(raw, str):
        raw_type, opts = raw, {}
    elif isinstance(raw, dict):
        raw_type, opts = raw.get("type", "grid"), raw
    else:
        raise ModelError(f"expected one of {', '.join(DESIGNS)}, or a mapping with 'type'",
                         file, line, "design")
    if raw_type not in DESIGNS:
        raise ModelError(f"unknown design {raw_type!r}; one of {', '.join(DESIGNS)}"
                         f"{_suggest(raw_type, DESIGNS)}", file, _line(opts, "type") or line,
                         "design.type")
    allowed = {"grid": {"type"}, "list": {"type", "rows"}, "lhs": {"type", "n", "seed"}}
    for key in opts:
        if key not in allowed[raw_type]:
            raise ModelError(f"unknown key {key!r} of a {raw_type} design "
                             f"({', '.join(sorted(allowed[raw_type]))})", file,
                             _line(opts, key), f"design.{key}")
    return raw_type, opts


def _varied(model, raw_model, paths, file, lines):
    return [Varied(p, *_path_info(model, raw_model, p, file, lines.get(p)), lines.get(p))
            for p in paths]


def _check_paths(paths, file, line):
    for p in paths:
        if not isinstance(p, str) or not p:
            raise ModelError(f"expected a parameter path, got {p!r}", file, line, "vary")
    dup = [p for p in set(paths) if paths.count(p) > 1]
    if dup:
        raise ModelError(f"{dup[0]!r} is varied twice", file, line, "vary")


def _parse_design(kind, opts, vary, model, raw_model, file, line_vary):
    """(params, points, options) of the design."""
    if kind == "list":
        rows = opts.get("rows")
        if not isinstance(rows, list) or not rows:
            raise ModelError("a list design needs rows: [[v1, v2, ...], ...]", file,
                             _line(opts, "rows") or _line(opts, "type"), "design.rows")
        if isinstance(vary, dict):
            raise ModelError("with a list design, 'vary' lists the parameter paths; the "
                             "values are the rows", file, line_vary, "vary")
        paths = [str(p) for p in vary] if vary is not None else None
        if paths is None:
            if not isinstance(rows[0], dict):
                raise ModelError("name the columns in 'vary: [PATH, ...]' or give the rows "
                                 "as mappings", file, line_vary, "vary")
            paths = [str(k) for k in rows[0]]
        _check_paths(paths, file, line_vary)
        lines = {p: (vary.line_of(i) if hasattr(vary, "line_of") else line_vary)
                 for i, p in enumerate(paths)} if vary is not None else \
            {p: _line(rows[0], p) for p in paths}
        params = _varied(model, raw_model, paths, file, lines)
        points = []
        for i, row in enumerate(rows):
            rl = _line(rows, i)
            f = f"design.rows[{i}]"
            if isinstance(row, dict):
                if set(map(str, row)) != set(paths):
                    raise ModelError(f"row keys {sorted(map(str, row))} differ from the "
                                     f"varied parameters {sorted(paths)}", file, rl, f)
                vals = [row[p] for p in paths]
            elif isinstance(row, list) and len(row) == len(paths):
                vals = list(row)
            else:
                raise ModelError(f"expected a row of {len(paths)} values "
                                 f"({', '.join(paths)})", file, rl, f)
            points.append(tuple(_value(p, v, file, rl, f"{f}.{p.path}")
                                for p, v in zip(params, vals)))
        return params, points, {}
    if kind == "grid" and not vary and vary != []:  # nothing varied: one point (ensembles)
        return [], [()], {}
    if not isinstance(vary, dict) or not vary:
        hint = "PATH: [lo, hi]" if kind == "lhs" else "PATH: [values]"
        raise ModelError(f"'vary' must map parameter paths to values ({hint})", file,
                         line_vary, "vary")
    paths = [str(p) for p in vary]
    _check_paths(paths, file, line_vary)
    params = _varied(model, raw_model, paths, file, {p: vary.line_of(p) for p in paths})
    if kind == "grid":
        lists = [_grid_values(p, vary[p.path], file, p.line) for p in params]
        return params, grid_design(lists), {}
    n, seed = opts.get("n"), opts.get("seed", 0)
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise ModelError("an lhs design needs n, the number of points (an integer >= 1)",
                         file, _line(opts, "n") or _line(opts, "type"), "design.n")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ModelError("seed must be an integer >= 0", file, _line(opts, "seed"),
                         "design.seed")
    ranges = []
    for p in params:
        r = vary[p.path]
        f = f"vary.{p.path}"
        if p.kind != "number" or p.structural:
            raise ModelError("a Latin hypercube needs continuous numeric parameters", file,
                             p.line, f)
        if not isinstance(r, list) or len(r) != 2:
            raise ModelError("expected a range [lo, hi]", file, p.line, f)
        lo, hi = (_number(v, p.unit, file, p.line, f) for v in r)
        if not hi >= lo:
            raise ModelError(f"empty range: lo ({r[0]}) > hi ({r[1]})", file, p.line, f)
        ranges.append((lo, hi))
    pts = lhs_design(ranges, n, seed)
    return params, [tuple(float(v) for v in row) for row in pts], {"n": n, "seed": seed,
                                                                     "ranges": ranges}


def _parse_ensemble(raw, model, raw_model, params, file, line):
    if raw is None:
        return Ensemble()
    if not isinstance(raw, dict):
        raise ModelError("expected {size: K, seed: S, perturb: {path: P, scale: X}}", file,
                         line, "ensemble")
    for key in raw:
        if key not in ("size", "seed", "perturb"):
            raise ModelError(f"unknown key {key!r} (size, seed, perturb)", file,
                             _line(raw, key), f"ensemble.{key}")
    size, seed = raw.get("size", 1), raw.get("seed", 0)
    if not isinstance(size, int) or isinstance(size, bool) or size < 1:
        raise ModelError("size must be an integer >= 1", file, _line(raw, "size"),
                         "ensemble.size")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ModelError("seed must be an integer >= 0", file, _line(raw, "seed"),
                         "ensemble.seed")
    pert = raw.get("perturb")
    if pert is None:
        if size > 1:
            raise ModelError("an ensemble of identical runs is pointless: give perturb: "
                             "{path: initial.BODY.theta, scale: 1e-9 rad}", file, line,
                             "ensemble.perturb")
        return Ensemble(size, seed)
    pl = _line(raw, "perturb")
    if not isinstance(pert, dict) or set(pert) != {"path", "scale"}:
        raise ModelError("expected perturb: {path: PATH, scale: VALUE}", file, pl,
                         "ensemble.perturb")
    path = str(pert["path"])
    unit, kind, structural = _path_info(model, raw_model, path, file, _line(pert, "path"),
                                        "ensemble.perturb.path")
    if kind != "number" or structural:
        raise ModelError(f"{path!r} is not a continuous numeric parameter", file,
                         _line(pert, "path"), "ensemble.perturb.path")
    scale = _number(pert["scale"], unit, file, _line(pert, "scale"), "ensemble.perturb.scale")
    if not scale > 0:
        raise ModelError("scale must be > 0", file, _line(pert, "scale"),
                         "ensemble.perturb.scale")
    base = 0.0
    if path not in [p.path for p in params]:
        base = _base_value(model, path, unit, file, _line(pert, "path"))
    return Ensemble(size, seed, path, scale, unit, base)


def _names_option(raw, key, file, line):
    """metrics / save_series: all (None or True), none (False), or a list of patterns."""
    if raw is None or raw == "all":
        return None if key == "metrics" else False
    if isinstance(raw, bool) and key == "save_series":
        return raw
    if isinstance(raw, list) and raw and all(isinstance(x, str) for x in raw):
        return [str(x) for x in raw]
    want = "'all' or a list of names" if key == "metrics" else "true, false or a list of " \
        "signal names"
    raise ModelError(f"expected {want}", file, line, key)


def load_study(path=None, text=None, filename=None):
    """Read and check a study file; returns a :class:`Study` (ModelError on bad input)."""
    from .model import load_model
    from .yamlio import load_text

    if text is None:
        path = Path(path)
        if not path.is_file():
            raise ModelError(f"study file {str(path)!r} not found")
        text = path.read_text()
    file = filename or (str(path) if path is not None else "<study>")
    data = load_text(text, file)
    if not isinstance(data, dict):
        raise ModelError("a study file must be a mapping with 'model' and 'vary'", file, 1)
    for key in data:
        if key not in STUDY_KEYS:
            raise ModelError(f"unknown top-level key {key!r}{_suggest(key, STUDY_KEYS)}",
                             file, data.line_of(key), str(key))
    if data.get("rattle_study", 1) != 1:
        raise ModelError(f"unsupported study format {data.get('rattle_study')!r} (this is "
                         f"version 1)", file, data.line_of("rattle_study"), "rattle_study")
    if "model" not in data:
        raise ModelError("missing 'model' (a model file or a built-in model name)", file, 1,
                         "model")
    anchor = str(Path(path).resolve()) if path is not None else file
    model_path = _resolve_model(data["model"], anchor, data.line_of("model"))
    fixed, set_lines = _fixed_overrides(data.get("set"), file, data.line_of("set"))
    if data.get("t_end") is not None:
        t_end = _number(data["t_end"], "s", file, data.line_of("t_end"), "t_end")
        if not t_end > 0:
            raise ModelError("t_end must be > 0 s", file, data.line_of("t_end"), "t_end")
        fixed.append(f"scenario.t_end={t_end!r}")
        set_lines["scenario.t_end"] = data.line_of("t_end")
    try:
        model = load_model(model_path, overrides=fixed)
    except ModelError as exc:
        raise _from_study(exc, file, set_lines) from None
    raw_model = _raw_model(model)
    kind, opts = _design_section(data.get("design"), file, data.line_of("design"))
    vary = data.get("vary")
    params, points, options = _parse_design(kind, opts, vary, model, raw_model, file,
                                            data.line_of("vary") or 1)
    ensemble = _parse_ensemble(data.get("ensemble"), model, raw_model, params, file,
                               data.line_of("ensemble"))
    metrics = _names_option(data.get("metrics"), "metrics", file, data.line_of("metrics"))
    series = _names_option(data.get("save_series"), "save_series", file,
                           data.line_of("save_series"))
    name = str(data.get("name") or (Path(file).stem if path is not None else "study"))
    return Study(file=file, text=text, name=name, model_file=str(model_path),
                 model_text=model.text, model_name=model.name, fixed=fixed, params=params,
                 design=kind, points=points, ensemble=ensemble, metrics=metrics,
                 save_series=series, options=options,
                 lines={k: data.line_of(k) for k in data}, scenario=dict(model.scenario))


# ---------------------------------------------------------------------------------------
# the worker side
# ---------------------------------------------------------------------------------------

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
        res = simulate(model)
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


# ---------------------------------------------------------------------------------------
# the archive (client side only)
# ---------------------------------------------------------------------------------------

class Archive:
    """The study archive, open for appending rows (see the module doc for the layout)."""

    def __init__(self, f, path):
        self.f = f
        self.path = str(path)
        self.summary = f["summary"] if f.mode == "r" else f.require_group("summary")
        self.columns = {k: self.summary[k] for k in self.summary}
        self.n = min((ds.shape[0] for ds in self.columns.values()), default=0)
        for ds in self.columns.values():  # a row torn by a killed process is dropped
            if ds.shape[0] != self.n and f.mode != "r":
                ds.resize((self.n,))
        self.width = max(4, len(str(max(int(f.attrs.get("n_runs", 1)) - 1, 1))))

    @classmethod
    def create(cls, path, study, version, metric_units):
        """A new archive for ``study`` with the columns known before the first run."""
        import h5py
        import numpy as np

        try:
            f = h5py.File(path, "w")
        except OSError as exc:
            raise ModelError(f"cannot create the archive: {exc}", str(path), None,
                             "--output") from None
        f.attrs["format"] = FORMAT
        f.attrs["rattle_version"] = version
        f.attrs["created"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        f.attrs["study_name"] = study.name
        f.attrs["model_name"] = study.model_name
        f.attrs["n_runs"] = study.n_runs
        f.attrs["n_done"] = 0
        f.attrs["complete"] = False
        f.attrs["status"] = "running"
        sg = f.create_group("study")
        y = sg.create_dataset("yaml", data=study.text)
        y.attrs["description"] = "text of the study file"
        y.attrs["file"] = study.file
        ens = study.ensemble
        attrs = {"fingerprint": study.fingerprint(), "design": study.design,
                 "n_points": study.n_points, "n_runs": study.n_runs,
                 "ensemble_size": ens.size, "ensemble_seed": ens.seed,
                 "perturb_path": ens.path or "", "perturb_scale": ens.scale,
                 "perturb_unit": ens.unit, "metrics": json.dumps(study.metrics),
                 "save_series": json.dumps(study.save_series)}
        if study.design == "lhs":
            attrs.update(lhs_n=study.options["n"], lhs_seed=study.options["seed"])
        for k, v in attrs.items():
            sg.attrs[k] = v
        m = sg.create_dataset("model_yaml", data=study.model_text)
        m.attrs["description"] = "text of the base model file"
        m.attrs["file"] = study.model_file
        m.attrs["overrides"] = list(study.fixed)
        pg = sg.create_group("points")
        for j, p in enumerate(study.params):
            vals = [_column_value(p, pt[j]) for pt in study.points]
            data = np.asarray(vals, dtype=float) if _numeric(vals) else \
                np.asarray([str(v) for v in vals], dtype=h5py.string_dtype())
            ds = pg.create_dataset(p.path, data=data)
            ds.attrs["unit"] = p.unit
            ds.attrs["description"] = f"design values of {p.path} (SI)"
        self = cls(f, path)
        for name, (unit, doc) in COLUMN_DOC.items():
            self._column(name, unit, doc, "i8" if name in INT_COLUMNS else
                         ("str" if name in TEXT_COLUMNS else "f8"))
        for j, p in enumerate(study.params):
            numeric = _numeric([_column_value(p, pt[j]) for pt in study.points])
            self._column(p.path, p.unit, f"varied parameter {p.path} (SI)",
                         "f8" if numeric else "str")
        if ens.path:
            self._column("perturbation", ens.unit, f"ensemble offset of {ens.path}", "f8")
        for name, unit in metric_units.items():
            self._column(name, unit, "rattle metric (rattle.core.analysis)", "f8")
        f.flush()
        return self

    @classmethod
    def open(cls, path, study, mode="a"):
        """Reopen an archive of the same study: to resume it (mode "a"), or to read it."""
        import h5py

        try:
            f = h5py.File(path, mode)
        except OSError as exc:
            raise ModelError(f"cannot open the archive to resume it ({exc}); it may be "
                             f"damaged or open in another process", str(path)) from None
        if f.attrs.get("format") != FORMAT or "study" not in f:
            f.close()
            raise ModelError("not a rattle study archive", str(path))
        if f["study"].attrs.get("fingerprint") != study.fingerprint():
            f.close()
            raise ModelError("the archive was written by a different study (its design, "
                             "model or options changed): --resume needs the same study; "
                             "write to another -o ARCHIVE, or delete this one",
                             str(path))
        self = cls(f, path)
        if mode != "r":
            f.attrs["status"] = "running"
        return self

    def done(self):
        """run_ids already in the archive (status ok or failed)."""
        if self.n == 0 or "run_id" not in self.columns:
            return set()
        ids = self.columns["run_id"][()]
        st = self.columns["status"].asstr()[()]
        return {int(i) for i, s in zip(ids, st) if s in ("ok", "failed")}

    def failed(self):
        """How many rows have status failed."""
        if self.n == 0:
            return 0
        return int(sum(s == "failed" for s in self.columns["status"].asstr()[()]))

    def _column(self, name, unit, doc, dtype):
        import h5py
        import numpy as np

        if name in self.columns:
            return self.columns[name]
        dt = h5py.string_dtype() if dtype == "str" else dtype
        fill = "" if dtype == "str" else (-1 if dtype == "i8" else math.nan)
        ds = self.summary.create_dataset(name, shape=(self.n,), maxshape=(None,), dtype=dt,
                                         chunks=(256,))
        if self.n:
            ds[:] = np.full(self.n, fill, dtype=object if dtype == "str" else dtype)
        ds.attrs["unit"] = unit
        ds.attrs["description"] = doc
        self.columns[name] = ds
        return ds

    def add(self, row, series=None):
        """Append one finished run (and its series) and flush: nothing is lost after."""
        rid = int(row["run_id"])
        if series is not None:
            self._write_series(rid, row, series)
        for name, v in row.items():
            if name not in self.columns:
                kind = "str" if isinstance(v, str) else "f8"
                unit = METRIC_UNITS.get(name.rpartition(".")[2], "")
                self._column(name, unit, "rattle metric (rattle.core.analysis)", kind)
        n = self.n
        for name, ds in self.columns.items():
            v = row.get(name)
            if v is None:
                v = "" if ds.dtype.kind == "O" else (-1 if ds.dtype.kind == "i" else math.nan)
            ds.resize((n + 1,))
            ds[n] = v
        self.n = n + 1
        self.f.attrs["n_done"] = self.n
        self.f.flush()

    def run_group(self, run_id):
        return f"runs/{run_id:0{self.width}d}"

    def _write_series(self, rid, row, series):
        from .results import _split

        name = self.run_group(rid)
        if name in self.f:
            del self.f[name]
        g = self.f.require_group(name)
        g.attrs["run_id"] = rid
        g.attrs["point"] = int(row["point"])
        g.attrs["member"] = int(row["member"])
        opts = dict(compression="gzip", compression_opts=4, shuffle=True)
        ds = g.create_dataset("time", data=series["time"], **opts)
        ds.attrs["unit"] = "s"
        for sig, arr in series["signals"].items():
            blk, out = _split(sig)
            ds = g.require_group("signals").require_group(blk).create_dataset(out, data=arr,
                                                                               **opts)
            ds.attrs["unit"] = series["units"].get(sig, "")
        for pair, ev in series["events"].items():
            eg = g.require_group("events").require_group(pair)
            for k, unit in (("time", "s"), ("flank", "1"), ("velocity", "m/s")):
                eg.create_dataset(k, data=ev[k]).attrs["unit"] = unit

    def drop_orphan_series(self):
        """Delete /runs groups of runs that have no summary row (killed mid-write)."""
        if "runs" not in self.f:
            return
        done = self.done()
        for key in list(self.f["runs"]):
            if int(key) not in done:
                del self.f["runs"][key]

    def sort(self):
        """Reorder every summary column by run_id."""
        import numpy as np

        if self.n < 2:
            return
        order = np.argsort(self.columns["run_id"][()], kind="stable")
        if np.all(order == np.arange(self.n)):
            return
        for ds in self.columns.values():
            ds[...] = ds[()][order]

    def close(self, status, complete=False):
        f = self.f
        if complete:
            self.sort()
        f.attrs["status"] = status
        f.attrs["complete"] = bool(complete)
        f.attrs["n_done"] = self.n
        f.close()


def _numeric(values):
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


class Summary(dict):
    """The summary table: {column: numpy array}, in run_id order; ``units``; a DataFrame."""

    units: dict
    attrs: dict

    def to_frame(self):
        """The table as a pandas DataFrame (needs pandas)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("to_frame() needs pandas (pip install pandas); the table is "
                              "also this dict of numpy arrays") from None
        return pd.DataFrame(dict(self))


def load_summary(path, frame=False):
    """Read an archive's summary table: a :class:`Summary` (dict of numpy arrays, sorted by
    run_id, with ``.units`` and ``.attrs``), or a pandas DataFrame when ``frame=True``."""
    import h5py
    import numpy as np

    with h5py.File(path, "r") as f:
        if f.attrs.get("format") != FORMAT:
            raise ModelError("not a rattle study archive", str(path))
        out = Summary()
        out.units = {}
        for k, ds in f["summary"].items():
            if ds.dtype.kind == "O":
                out[k] = np.array(ds.asstr()[()], dtype=str)
            else:
                out[k] = ds[()]
            out.units[k] = str(ds.attrs.get("unit", ""))
        out.attrs = dict(f.attrs)
    if "run_id" in out and out["run_id"].size:
        order = np.argsort(out["run_id"], kind="stable")
        for k in list(out):
            out[k] = out[k][order]
    return out.to_frame() if frame else out


# ---------------------------------------------------------------------------------------
# running a study
# ---------------------------------------------------------------------------------------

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
