"""Property-based input checks (issue 21, item 4): generated model files, study files and
command lines never give a traceback and never write outside the outputs they name.

Three properties, each driven by hypothesis:

- **the model loader**: a real model (``models/demo.yaml``) mutated (values, keys, blocks of
  every registered type with its real parameter and port names, ``--set`` overrides, and
  raw text edits that break the YAML) and run through ``rattle validate`` in-process:
  exit 0 or 2, no traceback on stderr, no file written;
- **the study loader**: generated study files through ``load_study``: a Study or a
  ModelError, nothing else;
- **every command's parser and checks**: argument lists built from the parser itself
  (every subcommand, every option, values from a list of hostile ones and free text) run
  through ``main``; the computation each command ends in (simulate, the modes, the
  response, the Campbell diagram, the reports, the study's runs) is replaced by a stand-in
  that stops the command there, so nothing is compiled: exit 0 or 2 (or the stand-in
  reached), no traceback, new files only at the paths given to -o / --plot / --dot.

In CI the examples are few and derandomized (the same every run, well under a minute in
all). ``python tests/fuzz_long.py --examples N`` runs the same properties with N random
examples each (``RATTLE_FUZZ_EXAMPLES``, ``RATTLE_FUZZ_SEED``).
"""
import contextlib
import io
import os
import tempfile
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, seed, settings, strategies as st  # noqa: E402
import yaml  # noqa: E402

from rattle.cli import build_parser, main  # noqa: E402
from rattle.core.errors import ModelError  # noqa: E402
from rattle.core.registry import registry  # noqa: E402
from rattle.models import builtin  # noqa: E402

LONG = int(os.environ.get("RATTLE_FUZZ_EXAMPLES", "0"))
SEED = int(os.environ.get("RATTLE_FUZZ_SEED", "21"))


def _settings(ci_examples):
    """Few derandomized examples in CI; RATTLE_FUZZ_EXAMPLES random ones (seeded) by hand."""
    return settings(max_examples=LONG or ci_examples, deadline=None, derandomize=not LONG,
                    database=None, print_blob=False,
                    suppress_health_check=list(HealthCheck))


# ---------------------------------------------------------------------------------------
# values: the hostile and the ordinary
# ---------------------------------------------------------------------------------------

QUANTITIES = ["0.1 mm", "1000 rpm", "50 Hz", "80 degC", "80 delta_degC", "mm", "1e400 m",
              "10**10**10 kg", "-1 kg m^2", "6.5e-4 kg m^2", "2e8 N/m", "36 km/h", "1 m/s",
              ".inf", "nan", "-0", "1e-300", "1e308", "3 kg", "5 rad^2/s", "2000rpm",
              "0.5 s", "10 kHz", "1/0", "1 N m/Hz", "°", "Δ°C", "1²", "(", ")", "1e", "--1"]
WORDS = ["$gear", "$nope", "$b", "driver.omega", "mesh.force", "a.b.c", "all", "none",
         "rigid", "spline", "seed", "no_pull", "dopri5", "rk4", "on", "off", "", " ",
         "\x00", "é", "../x", "/etc/passwd", "a" * 300]
ATOMS = st.one_of(
    st.integers(-10 ** 6, 10 ** 6), st.integers(), st.floats(), st.booleans(), st.none(),
    st.sampled_from(QUANTITIES), st.sampled_from(WORDS), st.text(max_size=8))


def _nested(leaf):
    return st.recursive(leaf, lambda c: st.one_of(
        st.lists(c, max_size=4), st.dictionaries(st.text(max_size=5), c, max_size=3)),
        max_leaves=6)


VALUES = _nested(ATOMS)
REG = registry()
TYPES = sorted(REG)
PARAMS = sorted({p.name for cls in REG.values() for p in cls.params})
PORTS = sorted({p.name for cls in REG.values() for p in cls.ports})
DEMO = yaml.safe_load(builtin("demo").read_text())
BODIES = [n for n, b in DEMO["blocks"].items() if b.get("type") in ("inertia", "mass", "ground")]
BLOCKS = list(DEMO["blocks"])
TOP = ["rattle", "name", "description", "plugins", "parameters", "blocks", "initial",
       "scenario", "solver", "record", "extra"]
SECTION_KEYS = {"scenario": ["t_end", "t_start", "sample_rate", "x"],
                "solver": ["method", "rtol", "step", "max_step", "max_step_fraction",
                           "speed_error", "ledger_error", "peaks", "chunk", "max_events",
                           "max_steps", "beta", "impact_energy", "chatter", "x"],
                "initial": ["steady", *BODIES, *BLOCKS[:3], "nobody"]}


@st.composite
def block_specs(draw):
    """A block of a registered type with some of its real parameters and ports."""
    cls = REG[draw(st.sampled_from(TYPES))]
    spec = {"type": draw(st.sampled_from([cls.name, cls.name, "no_such_type"]))}
    for prm in draw(st.lists(st.sampled_from([p.name for p in cls.params] or ["x"]),
                             max_size=4)):
        spec[prm] = draw(VALUES)
    ports = [p.name for p in cls.ports]
    if ports and draw(st.booleans()):
        spec["connect"] = {p: draw(st.sampled_from(BODIES + ["ghost", "mesh"])) for p in
                           draw(st.lists(st.sampled_from(ports + ["zz"]), max_size=3))}
    if draw(st.integers(0, 4)) == 0:
        spec[draw(st.sampled_from(["inputs", "initial", "doc", "connect"]))] = draw(VALUES)
    return spec


@st.composite
def edits(draw):
    """One change to the model tree: a value anywhere, a new or removed block, a key."""
    kind = draw(st.sampled_from(["param", "param", "block", "drop", "top", "section"]))
    if kind == "param":
        return ("blocks", draw(st.sampled_from(BLOCKS)),
                draw(st.sampled_from(PARAMS + ["type", "connect", "inputs"])), draw(VALUES))
    if kind == "block":
        return ("blocks", draw(st.sampled_from(BLOCKS + ["new1", "1bad", ""])), None,
                draw(block_specs()))
    if kind == "drop":
        return ("drop", draw(st.sampled_from(BLOCKS + TOP)), None, None)
    if kind == "top":
        return ("top", draw(st.sampled_from(TOP)), None, draw(VALUES))
    section = draw(st.sampled_from(sorted(SECTION_KEYS)))
    return (section, draw(st.sampled_from(SECTION_KEYS[section])), None, draw(VALUES))


def _apply(tree, edit):
    where, key, sub, value = edit
    if where == "drop":
        tree.pop(key, None)
        (tree.get("blocks") or {}).pop(key, None) if isinstance(tree.get("blocks"),
                                                                dict) else None
    elif where == "top":
        tree[key] = value
    elif where == "blocks":
        if not isinstance(tree.get("blocks"), dict):
            tree["blocks"] = {}
        if sub is None:
            tree["blocks"][key] = value
        elif isinstance(tree["blocks"].get(key), dict):
            tree["blocks"][key][sub] = value
    else:
        if not isinstance(tree.get(where), dict):
            tree[where] = {}
        tree[where][key] = value


OVERRIDE_PATHS = (st.sampled_from([f"{b}.{p}" for b in BLOCKS for p in ("J", "k", "backlash",
                                                                        "type", "zz")]
                                  + ["scenario.t_end", "scenario.sample_rate", "solver.rtol",
                                     "initial.steady.omega", "initial.idler.theta", "gear",
                                     "record", "nope", "", "a.b.c.d"]))
OVERRIDES = st.lists(st.builds(lambda p, v: f"{p}={v}", OVERRIDE_PATHS,
                               st.one_of(st.sampled_from(QUANTITIES + WORDS),
                                         st.text(max_size=6)))
                     | st.text(max_size=10), max_size=3)


@st.composite
def model_texts(draw):
    """The text of a mutated model file (a tree edited, dumped, maybe its text broken)."""
    import copy

    tree = copy.deepcopy(DEMO)
    for e in draw(st.lists(edits(), min_size=1, max_size=4)):
        _apply(tree, e)
    try:
        text = yaml.safe_dump(tree, allow_unicode=True, sort_keys=False)
    except yaml.YAMLError:
        text = str(tree)
    if draw(st.integers(0, 3)) == 0:  # break the text itself
        pos = draw(st.integers(0, len(text)))
        junk = draw(st.sampled_from(["\t", ": :", "{", "]", "&a", "*a", "!!python/object:os.system",
                                     "\n  - ", "'", "%YAML 9", "\x00", "\n---\n"])
                    | st.text(max_size=4))
        text = text[:pos] + junk + text[pos + draw(st.integers(0, 5)):]
    return text


# ---------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------

@contextlib.contextmanager
def _folder():
    """A fresh working directory for one example; its files before and after."""
    old = os.getcwd()
    with tempfile.TemporaryDirectory(prefix="rattle-fuzz-") as d:
        os.chdir(d)
        try:
            yield Path(d)
        finally:
            os.chdir(old)


def _files(folder):
    return {p.relative_to(folder) for p in folder.rglob("*") if p.is_file()}


def _call(argv):
    """main(argv) in-process: (exit code or the stand-in's name, stderr)."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(argv)
        except _Reached as exc:
            code = str(exc)
    return code, err.getvalue()


class _Reached(Exception):
    """Raised by the stand-in of a command's computation: its checks all passed."""


def _assert_clean(code, err, argv):
    assert code in (0, 2) or isinstance(code, str), (argv, code, err)
    assert "Traceback" not in err, (argv, err)


# ---------------------------------------------------------------------------------------
# the model loader
# ---------------------------------------------------------------------------------------

@_settings(60)
@seed(SEED)
@given(text=model_texts(), overrides=OVERRIDES)
def test_the_model_loader_never_tracebacks(text, overrides):
    with _folder() as folder:
        (folder / "m.yaml").write_text(text)
        before = _files(folder)
        argv = ["validate", "m.yaml"] + [a for o in overrides for a in ("--set", o)]
        code, err = _call(argv)
        _assert_clean(code, err, argv)
        assert isinstance(code, int)
        assert _files(folder) == before  # validate writes nothing


# ---------------------------------------------------------------------------------------
# the study loader
# ---------------------------------------------------------------------------------------

VARY_PATHS = st.sampled_from(["idler.J", "rattle2.backlash", "flywheel.J", "scenario.t_end",
                              "solver.rtol", "initial.idler.theta", "initial.steady.omega",
                              "nope", "idler.type", "rattle2.law", "scenario.zz", ""])
RANGE = st.one_of(
    st.lists(ATOMS, max_size=4),
    st.builds(lambda lo, hi, n: {"linspace": [lo, hi], "num": n}, ATOMS, ATOMS,
              st.integers(-2, 6) | ATOMS),
    st.builds(lambda lo, hi, n: {"logspace": [lo, hi], "num": n}, ATOMS, ATOMS,
              st.integers(-2, 6)),
    ATOMS)


@st.composite
def study_texts(draw):
    tree = {"model": draw(st.sampled_from(["demo", "demo", "nope", "", "../models/x.yaml"])
                          | VALUES)}
    if draw(st.booleans()):
        tree["vary"] = draw(st.dictionaries(VARY_PATHS, RANGE, max_size=3) | VALUES)
    if draw(st.booleans()):
        design = draw(st.sampled_from(["grid", "list", "lhs", "sobol", "halton", "zz"]))
        tree["design"] = design if draw(st.booleans()) else {
            "type": design, "n": draw(st.integers(-1, 40) | ATOMS),
            "seed": draw(st.integers(-1, 5) | ATOMS),
            "rows": draw(st.lists(st.lists(ATOMS, max_size=3), max_size=3) | ATOMS)}
    if draw(st.booleans()):
        tree["ensemble"] = {"size": draw(st.integers(-1, 5) | ATOMS),
                            "seed": draw(st.integers(-1, 5) | ATOMS),
                            "perturb": draw(st.builds(lambda p, s: {"path": p, "scale": s},
                                                      VARY_PATHS, ATOMS) | VALUES)}
    for key in draw(st.lists(st.sampled_from(["set", "t_end", "metrics", "save_series",
                                              "name", "rattle_study", "zz"]), max_size=3)):
        tree[key] = draw(VALUES)
    return yaml.safe_dump(tree, allow_unicode=True)


@_settings(40)
@seed(SEED)
@given(text=study_texts())
def test_the_study_loader_never_tracebacks(text):
    from rattle.studies.study import load_study

    with _folder() as folder:
        before = _files(folder)
        try:
            study = load_study(text=text, filename="s.yaml", max_runs=10_000)
        except ModelError as exc:
            assert str(exc) and "Traceback" not in str(exc)
        else:
            assert study.n_runs >= 1 and len(study.runs()) == study.n_runs
        assert _files(folder) == before


# ---------------------------------------------------------------------------------------
# every command's arguments
# ---------------------------------------------------------------------------------------

STUDY = "model: demo\nt_end: 0.01 s\nvary:\n  idler.J: [5e-4 kg m^2, 6e-4 kg m^2]\n"
CAR = ("rattle: 1\nblocks:\n  car: {type: mass, m: 1200 kg}\n  push: {type: force_source, "
       "force: 100 N, connect: {body: car}}\ninitial:\n  steady: {body: car, omega: 10 m/s}\n"
       "scenario: {t_end: 0.05 s}\n")
#: the computation each command ends in, replaced by a stand-in
COMPUTING = [("rattle.core.run", "simulate"), ("rattle.post.modes", "analyse"),
             ("rattle.post.response", "forced_response"), ("rattle.post.campbell", "campbell"),
             ("rattle.post.report", "make_report"), ("rattle.studies.report",
                                                     "make_study_report"),
             ("rattle.studies.sweep", "run_study")]
OUTPUT_OPTIONS = ("-o", "--output", "--plot", "--dot")
OUTPUTS = ["out.h5", "sub/out.h5", "nodir/x/out.h5", ".", "", "existing.txt", "out.png",
           "/proc/nope/x.h5", "a" * 300 + ".h5", "car.yaml", "dir"]
POSITIONALS = ["reference", "demo", "car.yaml", "s.yaml", "existing.txt", "missing.yaml",
               "dir", "", "reference.yaml", "fake.h5"]
SAFE = {"--plugin": ["nope.py", "os", "no_such_module_zz", "car.yaml"],
        "--scheduler": ["tcp://127.0.0.1:1", "zz"]}
ARG_VALUES = st.one_of(
    st.sampled_from(["inf", "-inf", "nan", "1e400", "1e300", "1e8", "0", "-1", "2.5", "2",
                     "100", "1e4", "1e7", "1e12", "2000rpm", "36km/h", "10 m/s", "0..10",
                     "800rpm..6000rpm", "10km/h..50km/h", "6000rpm..800rpm", "1..", "..",
                     "2,4", "2,-4", "0.05", "50 ms", "3 kg", "1e-6 J", "flywheel", "car",
                     "locked", "free", "gzip", "none", "gear=7", "solver.rtol=1",
                     "mesh.backlash=0.1mm", "initial.steady.omega=36km/h", "=", "x="]),
    st.sampled_from(QUANTITIES + WORDS), st.text(max_size=6))


#: values that pass an option's own check, so that the examples also reach the later ones
LIKELY = {"--speed": ["800rpm..6000rpm", "0..10", "10km/h..50km/h"], "--orders": ["2,4", "2"],
          "--points": ["5", "2"], "--at": ["2000rpm", "36km/h", "0"], "--t-end": ["0.01 s"],
          "--set": ["gear=2", "solver.rtol=1e-6", "mesh2.backlash=0.1mm", "gear=7"],
          "--max-samples": ["1e8"], "--max-runs": ["10"], "--workers": ["2"],
          "--window": ["0.05"], "--engine": ["flywheel", "engine"], "--idle": ["free"],
          "--compression": ["lzf"], "--impact-energy": ["1e-6 J"]}
REQUIRED = {"response": ["--orders", "--speed"], "campbell": ["--speed"]}


def _commands():
    """{subcommand: (positional count, [(option, takes a value)])} from the parser itself."""
    import argparse

    ap = build_parser()
    sub = next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))
    out = {}
    for name, p in sub.choices.items():
        opts = [(a.option_strings[-1], a.nargs != 0) for a in p._actions
                if a.option_strings and a.option_strings[-1] not in ("--help",)]
        npos = sum(1 for a in p._actions if not a.option_strings)
        out[name] = (npos, opts)
    return out


COMMANDS = _commands()


@st.composite
def command_lines(draw):
    name = draw(st.sampled_from(sorted(COMMANDS)))
    npos, opts = COMMANDS[name]
    argv = [name] + [draw(st.sampled_from(POSITIONALS) | st.text(max_size=5))
                     for _ in range(draw(st.sampled_from([npos, npos, 0, npos + 1])))]
    chosen = draw(st.lists(st.sampled_from(opts), max_size=5)) if opts else []  # models
    if draw(st.booleans()):
        chosen = [(o, True) for o in REQUIRED.get(name, [])] + chosen
    for option, takes in chosen:
        argv.append(option)
        if takes:
            argv.append(draw(st.sampled_from(OUTPUTS)) if option in OUTPUT_OPTIONS
                        else draw(st.sampled_from(SAFE[option])) if option in SAFE
                        else draw(st.sampled_from(LIKELY.get(option, ["2"])) | ARG_VALUES))
    if draw(st.integers(0, 5)) == 0:
        argv.append(draw(st.sampled_from(["--help", "--version", "-v", "--zz", "-"])))
    return argv


def _allowed(argv):
    """The paths that argv names as outputs (a report's folder: anything under it)."""
    return [Path(argv[i + 1]) for i, a in enumerate(argv[:-1]) if a in OUTPUT_OPTIONS]


@_settings(150)
@seed(SEED)
@given(argv=command_lines())
def test_every_command_line_is_checked_without_a_traceback(argv):
    import importlib

    def stand_in(*a, **k):
        raise _Reached("computing")

    saved = [(importlib.import_module(m), n) for m, n in COMPUTING]
    saved = [(mod, n, getattr(mod, n)) for mod, n in saved]
    with _folder() as folder:
        (folder / "car.yaml").write_text(CAR)
        (folder / "s.yaml").write_text(STUDY)
        (folder / "existing.txt").write_text("keep")
        (folder / "fake.h5").write_text("not HDF5")
        (folder / "dir").mkdir()
        before = _files(folder)
        for mod, n, _ in saved:
            setattr(mod, n, stand_in)
        try:
            code, err = _call(argv)
        finally:
            for mod, n, f in saved:
                setattr(mod, n, f)
        _assert_clean(code, err, argv)
        allowed = [(folder / p).resolve() for p in _allowed(argv)]
        for new in _files(folder) - before:
            path = (folder / new).resolve()
            assert any(path == a or a in path.parents for a in allowed), (argv, new)
        assert (folder / "existing.txt").read_text() == "keep" or \
            any(a == (folder / "existing.txt").resolve() for a in allowed)
