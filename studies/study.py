"""Study files of ``rattle sweep``: parsing, designs (grid, list, and the space-filling
Latin hypercube, Sobol and Halton designs of ``scipy.stats.qmc``), ensembles, and the
columns of the summary table.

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
    design: grid                     # grid (default) | list | lhs | sobol | halton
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
  point (``scipy.stats.qmc.LatinHypercube``).
- ``sobol``: a scrambled Sobol sequence, ``design: {type: sobol, n: 32, seed: 1}``, same
  ranges (``scipy.stats.qmc.Sobol``). n must be a power of 2 (its balance properties hold
  only for n = 2^m points; any other n is refused, naming ``design.n``).
- ``halton``: a scrambled Halton sequence, ``design: {type: halton, n: 20, seed: 1}``, same
  ranges (``scipy.stats.qmc.Halton``); any n.

The three space-filling designs need scipy (``pip install rattle[dask]`` or scipy itself;
it is imported only when such a design is read). Their points are drawn in the unit cube,
seeded with ``numpy.random.default_rng(seed)`` (seed default 0), and scaled linearly into
each range ``lo + u (hi - lo)`` (``lo == hi`` keeps the parameter fixed): the same seed
gives the same points, so a ``--resume`` regenerates the design it started with (the
study fingerprint hashes the points themselves; a scipy whose sequences differ makes the
resume refuse, never mix two designs).

Values may carry units (``"0.06 mm"``); they are converted to the parameter's SI unit when
the study is read, and each run gets them as SI numbers. ``ensemble`` adds ``size`` runs per
design point whose ``perturb.path`` (an initial angle, typically) is shifted by a seeded
uniform random amount in [-scale, +scale]: rattle impacts are chaotic, so compare their
statistics over the ensemble, not run by run. Run ``r`` is design point ``r // size``,
member ``r % size``.

Bounds: before any run, each varied parameter is tried in the base model at its lowest and
its highest value (each of its values, when they are not numbers): a value the model
refuses (a J below 0, a gear no synchroniser engages) is an error on ``vary.PATH``.

Size: a study of more than :data:`MAX_RUNS` runs (design points x ensemble size) is refused
when it is read, before any design is built (``load_study(..., max_runs=N)``, ``rattle sweep
--max-runs N`` allow more). The count is the product of the value-list lengths (a grid), the
rows (a list) or ``n`` (lhs, sobol, halton), times the ensemble size.
"""
from dataclasses import dataclass, field
import hashlib
import itertools
import json
import math
from pathlib import Path

from ..core.errors import ModelError, ModelErrors
from .limits import MAX_RUNS

FORMAT = "rattle-study/2"
STUDY_KEYS = ("rattle_study", "name", "description", "model", "set", "t_end", "vary",
              "design", "ensemble", "metrics", "save_series")
DESIGNS = ("grid", "list", "lhs", "sobol", "halton")
#: the space-filling designs of scipy.stats.qmc: design type -> its name in messages
QMC_DESIGNS = {"lhs": "a Latin hypercube", "sobol": "a Sobol sequence",
               "halton": "a Halton sequence"}
INT_COLUMNS = ("run_id", "point", "member", "steps", "worker", "worker_rss")
TEXT_COLUMNS = ("status", "error", "cache")
RESERVED = INT_COLUMNS + TEXT_COLUMNS + ("perturbation", "wall_time", "solve_time")
COLUMN_DOC = {
    "run_id": ("1", "run number: point * ensemble_size + member"),
    "point": ("1", "design point"),
    "member": ("1", "ensemble member"),
    "status": ("", "ok; failed (the model's error); lost (its worker process died or the "
                   "connection to it was lost: --resume runs it again)"),
    "error": ("", "error message of a failed or lost run"),
    "wall_time": ("s", "wall time of the whole run in the worker (load, solve, metrics)"),
    "solve_time": ("s", "time spent integrating"),
    "steps": ("1", "solver steps (-1 if the run failed)"),
    "worker": ("1", "process id of the worker that ran it"),
    "worker_rss": ("B", "resident memory of the worker process after the run"),
    "cache": ("", "hit: the worker loaded the compiled system from numba's on-disk cache; "
                  "miss: it compiled it"),
}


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
    options: dict = field(default_factory=dict)  # lhs, sobol, halton: n, seed, ranges
    lines: dict = field(default_factory=dict)  # key -> line in the study file
    scenario: dict = field(default_factory=dict)  # the base model's scenario (SI)
    #: ImplausibleValue of the base model, its set: and the design's values (typical.py)
    warnings: list = field(default_factory=list)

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


def _resolve_model(ref, study_file, line, file=None):
    """The base model's path: a file relative to the study (``study_file``, resolved), or a
    built-in model. ``file``: the study's name in error messages."""
    from ..models import MODELS_DIR, builtin

    file = file or study_file
    if not isinstance(ref, str) or not ref.strip():
        raise ModelError("expected a model file or a built-in model name", file, line,
                         "model")
    base = Path(study_file).parent if study_file and not study_file.startswith("<") \
        else Path.cwd()
    cand = Path(ref) if Path(ref).is_absolute() else base / ref
    try:
        if cand.is_file():
            return cand.resolve()
        if cand.is_dir():
            raise ModelError(f"{ref!r} is a folder ({cand}), not a model file", file, line,
                             "model")
    except OSError as exc:  # a name too long, a loop of links
        raise ModelError(f"cannot use {ref[:60]!r} as a model file: {exc.strerror}", file,
                         line, "model") from None
    if "/" not in ref and builtin(Path(ref).stem).is_file():
        return builtin(Path(ref).stem)
    names = sorted(p.stem for p in MODELS_DIR.glob("*.yaml"))
    raise ModelError(f"model {ref!r} not found: neither a file relative to the study "
                     f"({cand}) nor a built-in model ({', '.join(names)})"
                     f"{_suggest(ref, names)}", file, line, "model")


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


def _from_study(exc, file, lines, model_line=None):
    """Point a model error caused by a ``set:`` override at its line in the study file; an
    error in the base model file itself keeps its place there and says which study uses it."""
    items = exc.errors if isinstance(exc, ModelErrors) else [exc]
    out = []
    for e in items:
        if e.file == "--set":
            key = (e.field or "").removeprefix("blocks.")
            line = lines.get(key)
            msg = e.message.split(" (from --set ")[0]
            out.append(ModelError(msg, file, line, f"set.{key}"))
        else:
            at = f"{file}:{model_line}" if model_line else file
            out.append(ModelError(f"{e.message} (in the base model of {at})",
                                  e.file if e.file is not None else file, e.line, e.field))
    return out[0] if len(out) == 1 else ModelErrors(out)


class _RunLimit:
    """The study-size check (design points x ensemble size <= max_runs), made before a
    design is built: a grid of 1e5^3 points must not be built to be refused."""

    def __init__(self, max_runs, size, file, size_line):
        self.max_runs = max_runs
        self.size = size
        self.file = file
        self.size_line = size_line

    def check(self, n_points, line, field, what):
        if self.max_runs is None:
            return
        n = n_points * self.size
        if n <= self.max_runs:
            return
        ens = f" x an ensemble of {self.size:,}" if self.size > 1 else ""
        if n_points <= self.max_runs:  # the ensemble makes it too big
            line, field = self.size_line, "ensemble.size"
        raise ModelError(f"the study would be {n:,} runs ({what}{ens}), more than the limit "
                         f"of {self.max_runs:,} runs: make it smaller, or allow more with "
                         f"--max-runs N (rattle sweep)", self.file, line, field)


def _ensemble_size(raw):
    """The ensemble size as given (checked later by _parse_ensemble), 1 if unusable."""
    size = raw.get("size", 1) if isinstance(raw, dict) else 1
    ok = isinstance(size, int) and not isinstance(size, bool) and size >= 1
    return size if ok else 1


def _raw_model(model):
    """The base model file's YAML tree (for the units of model parameters)."""
    from ..core.yamlio import load_text

    try:
        return load_text(model.text, model.file)
    except ModelError:
        return {}


def _path_info(model, raw_model, path, file, line, field=None):
    """(SI unit, kind, structural) of a --set path in ``model``; ModelError if unknown."""
    from ..core.block import Body
    from ..core.model import SCENARIO_FIELDS, SOLVER_FIELDS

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
        from ..core.block import Body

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
    from ..core.units import UnitMismatch, to_si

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


def _spaced(param, spec, file, line, field, limit=None):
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
    if limit is not None:
        limit.check(num, line, field, f"a {kind} of {num:,} values")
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


def _grid_values(param, raw, file, line, limit=None):
    field = f"vary.{param.path}"
    if isinstance(raw, dict) and ("linspace" in raw or "logspace" in raw):
        return _spaced(param, raw, file, line, field, limit)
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


def _qmc():
    """scipy.stats.qmc, imported only when a space-filling design is built."""
    from scipy.stats import qmc

    return qmc


def qmc_design(kind, ranges, n, seed):
    """``n`` points of the ``kind`` design ("lhs", "sobol", "halton") over ``ranges``
    [(lo, hi), ...], seeded: an (n, d) array, each column scaled into its range.

    The points come from ``scipy.stats.qmc`` (LatinHypercube, scrambled Sobol, scrambled
    Halton) with ``numpy.random.default_rng(seed)``: the same seed gives the same points.
    A Sobol design needs n = 2^m (``random_base2``).
    """
    import numpy as np

    qmc = _qmc()
    d = len(ranges)
    rng = np.random.default_rng(int(seed))
    cls = {"lhs": qmc.LatinHypercube, "sobol": qmc.Sobol, "halton": qmc.Halton}[kind]
    try:
        engine = cls(d, rng=rng)
    except TypeError:  # scipy < 1.15 names it seed
        engine = cls(d, seed=rng)
    if kind == "sobol":
        m = int(n).bit_length() - 1
        if n != 2 ** m:
            raise ValueError(f"a Sobol design needs n = 2^m points, not {n}")
        u = engine.random_base2(m)
    else:
        u = engine.random(int(n))
    lo = np.array([r[0] for r in ranges], dtype=float)
    hi = np.array([r[1] for r in ranges], dtype=float)
    return lo + u * (hi - lo)


def lhs_design(ranges, n, seed):
    """Latin hypercube of ``n`` points over ``ranges`` [(lo, hi), ...], seeded.

    Each range is cut into n equal strata; every stratum of every dimension holds exactly
    one point, at a uniform random place inside it (``scipy.stats.qmc.LatinHypercube``).
    Returns an (n, d) array.
    """
    return qmc_design("lhs", ranges, n, seed)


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
    allowed = {"grid": {"type"}, "list": {"type", "rows"},
               **{k: {"type", "n", "seed"} for k in QMC_DESIGNS}}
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


def _parse_design(kind, opts, vary, model, raw_model, file, line_vary, limit):
    """(params, points, options) of the design; ``limit`` checks the number of runs
    before the points are built."""
    if kind == "list":
        rows = opts.get("rows")
        if not isinstance(rows, list) or not rows:
            raise ModelError("a list design needs rows: [[v1, v2, ...], ...]", file,
                             _line(opts, "rows") or _line(opts, "type"), "design.rows")
        limit.check(len(rows), _line(opts, "rows"), "design.rows", f"{len(rows):,} rows")
        if isinstance(vary, dict):
            raise ModelError("with a list design, 'vary' lists the parameter paths; the "
                             "values are the rows", file, line_vary, "vary")
        if vary is not None and not (isinstance(vary, list) and
                                     all(isinstance(p, str) for p in vary)):
            raise ModelError("with a list design, 'vary' lists the parameter paths: "
                             "[PATH1, PATH2, ...]", file, line_vary, "vary")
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
        limit.check(1, line_vary, "vary", "1 point")
        return [], [()], {}
    if not isinstance(vary, dict) or not vary:
        hint = "PATH: [lo, hi]" if kind in QMC_DESIGNS else "PATH: [values]"
        raise ModelError(f"'vary' must map parameter paths to values ({hint})", file,
                         line_vary, "vary")
    paths = [str(p) for p in vary]
    _check_paths(paths, file, line_vary)
    params = _varied(model, raw_model, paths, file, {p: vary.line_of(p) for p in paths})
    if kind == "grid":
        lists = [_grid_values(p, vary[p.path], file, p.line, limit) for p in params]
        sizes = [len(v) for v in lists]
        limit.check(math.prod(sizes), line_vary, "vary",
                    f"a grid of {' x '.join(f'{n:,}' for n in sizes)} points")
        return params, grid_design(lists), {}
    n, seed = opts.get("n"), opts.get("seed", 0)
    what = QMC_DESIGNS[kind]
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise ModelError(f"an {kind} design needs n, the number of points (an integer >= 1)",
                         file, _line(opts, "n") or _line(opts, "type"), "design.n")
    limit.check(n, _line(opts, "n"), "design.n", f"{what} of n = {n:,} points")
    if kind == "sobol" and n & (n - 1):
        lo2 = 1 << (n.bit_length() - 1)
        raise ModelError(f"a Sobol design needs n = 2^m points (its balance holds only "
                         f"then), not {n:,}: use n: {lo2:,} or n: {2 * lo2:,}, or a halton "
                         f"or lhs design", file, _line(opts, "n"), "design.n")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ModelError("seed must be an integer >= 0", file, _line(opts, "seed"),
                         "design.seed")
    ranges = []
    for p in params:
        r = vary[p.path]
        f = f"vary.{p.path}"
        if p.kind != "number" or p.structural:
            raise ModelError(f"{what} needs continuous numeric parameters", file,
                             p.line, f)
        if not isinstance(r, list) or len(r) != 2:
            raise ModelError("expected a range [lo, hi]", file, p.line, f)
        lo, hi = (_number(v, p.unit, file, p.line, f) for v in r)
        if not hi >= lo:
            raise ModelError(f"empty range: lo ({r[0]}) > hi ({r[1]})", file, p.line, f)
        ranges.append((lo, hi))
    try:
        _qmc()
    except ImportError:
        raise ModelError(f"design {kind!r} needs scipy (scipy.stats.qmc), which is not "
                         f"installed: pip install scipy (or rattle[dask]), or use a grid "
                         f"or list design", file, _line(opts, "type"), "design.type") from None
    pts = qmc_design(kind, ranges, n, seed)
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


#: most distinct non-numeric values of one varied parameter checked one by one
MAX_CHECKED_VALUES = 200


def _check_values(params, points, model_path, fixed, file):
    """Every varied parameter within its bounds before any run: the base model is read
    (about 4 ms) with the parameter at its lowest and its highest value (a bound is an
    interval), or at each of its values when they are not numbers; the first that the
    model refuses is an error on ``vary.PATH`` with the model's reason."""
    from ..core.model import load_model

    for i, p in enumerate(params):
        values = [pt[i] for pt in points]
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            lo, hi = min(values), max(values)
            trial = [(lo, "its lowest value")] + ([(hi, "its highest value")] if hi != lo
                                                  else [])
        else:
            distinct = {json.dumps(_plain(v), sort_keys=True): v for v in values}
            trial = [(v, "one of its values") for v in
                     list(distinct.values())[:MAX_CHECKED_VALUES]]
        for value, which in trial:
            text = _override_text(p, value)
            try:
                load_model(model_path, overrides=fixed + [f"{p.path}={text}"])
            except ModelError as exc:
                items = exc.errors if isinstance(exc, ModelErrors) else [exc]
                why = "; ".join(e.message.split(" (from --set ")[0] for e in items)
                raise ModelError(f"{text} ({which}) is refused by the model: {why}; no run "
                                 f"was started", file, p.line, f"vary.{p.path}") from None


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


def load_study(path=None, text=None, filename=None, max_runs=MAX_RUNS, strict=False):
    """Read and check a study file; returns a :class:`Study` (ModelError on bad input).

    ``max_runs``: the most runs (design points x ensemble size) the study may have; larger
    studies are refused (ModelError naming the vary / design / ensemble field) before their
    design is built. None: no limit. Values outside their parameters' typical ranges, in
    the base model, its ``set:`` or the design, are the study's ``warnings``
    (:mod:`rattle.studies.typical`); ``strict=True`` raises them instead."""
    from ..core.model import load_model
    from ..core.yamlio import load_text, read_text

    if text is None:
        path = Path(path)
        text = read_text(path, "study")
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
    model_path = _resolve_model(data["model"], anchor, data.line_of("model"), file)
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
        raise _from_study(exc, file, set_lines, data.line_of("model")) from None
    raw_model = _raw_model(model)
    kind, opts = _design_section(data.get("design"), file, data.line_of("design"))
    vary = data.get("vary")
    ens_raw = data.get("ensemble")
    size_line = _line(ens_raw, "size") if isinstance(ens_raw, dict) else None
    limit = _RunLimit(max_runs, _ensemble_size(ens_raw), file,
                      size_line or data.line_of("ensemble"))
    params, points, options = _parse_design(kind, opts, vary, model, raw_model, file,
                                            data.line_of("vary") or 1, limit)
    ensemble = _parse_ensemble(data.get("ensemble"), model, raw_model, params, file,
                               data.line_of("ensemble"))
    _check_values(params, points, model_path, fixed, file)
    metrics = _names_option(data.get("metrics"), "metrics", file, data.line_of("metrics"))
    series = _names_option(data.get("save_series"), "save_series", file,
                           data.line_of("save_series"))
    name = data.get("name")
    if name is not None and (not isinstance(name, (str, int, float)) or
                             isinstance(name, bool)):
        raise ModelError("expected a name (text)", file, data.line_of("name"), "name")
    name = str(name or (Path(file).stem if path is not None else "study"))
    from .typical import study_warnings

    warnings = study_warnings(model, raw_model, data, params, points, file, set_lines)
    if strict and warnings:
        raise warnings[0] if len(warnings) == 1 else ModelErrors(warnings)
    return Study(file=file, text=text, name=name, model_file=str(model_path),
                 model_text=model.text, model_name=model.name, fixed=fixed, params=params,
                 design=kind, points=points, ensemble=ensemble, metrics=metrics,
                 save_series=series, options=options,
                 lines={k: data.line_of(k) for k in data}, scenario=dict(model.scenario),
                 warnings=warnings)
