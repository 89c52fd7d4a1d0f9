"""Plausibility (core/plausible.py): values inside the hard bounds that no driveline has
are warned about with file, line and the unit that brings them in, are errors under
--strict, and results that no driveline produces are flagged after the run."""
import math
import textwrap
from pathlib import Path

import h5py
import pytest
import yaml

from rattle.cli import main
from rattle.core import plausible, registry
from rattle.core.block import REQUIRED
from rattle.core.errors import ModelError
from rattle.core.model import load_model
from rattle.core.run import simulate
from rattle.core.units import to_si
from rattle.models import MODELS_DIR
from rattle.studies.study import load_study

DATA = Path(__file__).parents[1] / "data"

#: the docs' two-gear model (tests/test_docs.py runs the same blocks: cached code)
PAIR = """\
rattle: 1
name: pair
parameters: {b: 0.1 mm}
blocks:
  driver: {type: inertia, J: 0.05 kg m^2}
  idler:  {type: inertia, J: 6.5e-4 kg m^2}
  mesh:
    type: gear_mesh
    connect: {a: driver, b: idler}
    base_radius_a: 30 mm
    base_radius_b: 40 mm
    k: 2e8 N/m
    c: 500 N s/m
    backlash: $b
  drag:  {type: torque_source, torque: -0.08 N m, connect: {flange: idler}}
  drive: {type: torque_source, torque: 3 N m, connect: {flange: driver}}
initial:
  steady: {body: driver, omega: 1000 rpm}
scenario: {t_end: 0.01 s, sample_rate: 10 kHz}
"""


def write(tmp_path, text, name="model.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return str(path)


def shipped(kind):
    """The shipped model files (``kind`` "model": they have blocks) or study files."""
    files = sorted(MODELS_DIR.glob("*.yaml"))
    return [f for f in files if ("blocks" in yaml.safe_load(f.read_text())) == (kind == "model")]


# -- the ranges themselves ---------------------------------------------------------------

def builtin_params():
    reg = registry.registry()
    return [(n, p) for n in sorted(reg) if registry.origin(n).startswith("entry point rattle.")
            for p in reg[n].params if p.typical is not None]


def test_every_typical_range_lies_in_the_bounds_and_holds_the_default():
    params = builtin_params()
    assert len(params) > 120  # every physical parameter of every built-in block
    for name, p in params:
        lo, hi = p.typical
        assert p.low <= lo < hi <= p.high, (name, p.name)
        assert p.kind in ("scalar", "int", "list"), (name, p.name)
        if p.default not in (None, REQUIRED) and not isinstance(p.default, str):
            assert plausible.inside(p.typical, p.default), (name, p.name, p.default)


@pytest.mark.parametrize("unit", sorted(plausible.ALTERNATIVES))
def test_every_suggested_unit_reads_as_its_factor(unit):
    for name, factor, *offset in plausible.ALTERNATIVES[unit]:
        expected = factor + (offset[0] if offset else 0.0)
        assert to_si(f"1 {name}", unit) == pytest.approx(expected, rel=1e-12), name


def test_a_suggestion_brings_the_written_number_into_the_range():
    """For every built-in parameter and every unit it is often meant in: a number meant in
    that unit but written bare, outside the range, is warned about, and the suggested text
    (read as rattle reads it) lies in the range."""
    checked = 0
    for name, p in builtin_params():
        lo, hi = p.typical
        mid = math.sqrt(lo * hi) if lo > 0 else (hi if hi > 0 else lo) / 2
        for unit, factor, *offset in plausible.ALTERNATIVES.get(p.unit, ()):
            written = (mid - (offset[0] if offset else 0.0)) / factor
            if plausible.inside(p.typical, written):
                continue  # meant in that unit, but plausible as SI too: nothing to say
            message = plausible.outside(f"x.{p.name}", p, written, written)
            assert message is not None, (name, p.name, unit)
            hint = message.partition("did you mean ")[2].rstrip("?")
            assert hint, message
            assert plausible.inside(p.typical, to_si(hint, p.unit)), (name, p.name, hint)
            checked += 1
    assert checked > 50


def test_zero_is_never_flagged():
    mesh = registry.get("gear_mesh")
    c = next(p for p in mesh.params if p.name == "c")
    assert plausible.outside("mesh.c", c, 0.0, 0) is None
    assert plausible.outside("mesh.c", c, 1e9, 1e9) is not None


# -- shipped models: the oracle of "generous" ----------------------------------------------

@pytest.mark.parametrize("path", shipped("model"), ids=lambda p: p.stem)
def test_every_shipped_model_validates_strictly(path, capsys):
    assert main(["validate", "--strict", str(path)]) == 0
    captured = capsys.readouterr()
    assert "warning" not in captured.err and "OK" in captured.out


@pytest.mark.parametrize("path", shipped("study"), ids=lambda p: p.stem)
def test_every_shipped_study_loads_strictly(path):
    assert load_study(path, strict=True).warnings == []


# -- warnings at validate and run ------------------------------------------------------------

def test_a_radius_in_m_meant_in_mm(tmp_path, capsys):
    path = write(tmp_path, PAIR.replace("base_radius_a: 30 mm", "base_radius_a: 25"))
    assert main(["validate", path]) == 0
    captured = capsys.readouterr()
    assert captured.err.strip() == (
        f"{path}:10: warning: mesh.base_radius_a = 25 m is outside the typical range "
        f"0.001..0.5 m of base-circle radius of gear a; did you mean 25 mm?")
    assert "1 warning)" in captured.out
    assert main(["validate", "--strict", path]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"rattle: error: {path}:10: mesh.base_radius_a = 25 m") \
        and "(--strict)" in err and "Traceback" not in err


def test_a_set_backlash_in_m_meant_in_mm(tmp_path, capsys):
    path = write(tmp_path, PAIR)
    assert main(["validate", path, "--set", "mesh.backlash=0.1"]) == 0
    err = capsys.readouterr().err
    assert err.startswith("--set: warning: mesh.backlash = 0.1 m is outside the typical "
                          "range 1e-6..0.001 m")
    assert "did you mean 0.1 mm?" in err and "(from --set mesh.backlash=0.1)" in err
    assert main(["run", path, "--strict", "--set", "mesh.backlash=0.1",
                 "-o", str(tmp_path / "r.h5")]) == 2
    assert "--set" in capsys.readouterr().err
    assert not (tmp_path / "r.h5").exists()  # nothing ran


def test_a_model_parameter_is_warned_about_where_it_is_written(tmp_path):
    path = write(tmp_path, PAIR.replace("{b: 0.1 mm}", "{b: 0.1}"))
    (w,) = load_model(path).warnings
    assert (w.line, w.field) == (3, "parameters.b")
    assert w.message.startswith("mesh.backlash = $b = 0.1 m is outside")
    (w,) = load_model(path, overrides=["b=0.2"]).warnings
    assert w.file == "--set" and "(from --set b=0.2)" in w.message
    with pytest.raises(ModelError, match=r"model.yaml:3: mesh.backlash = \$b"):
        load_model(path, strict=True)


def test_a_huge_inertia_and_a_list_entry(tmp_path):
    text = PAIR.replace("J: 0.05 kg m^2", "J: 1e5 kg m^2").replace("initial:", (
        "  more: {type: engine, connect: {flange: driver}, amplitudes: [40, 3e6, 2e6]}\n"
        "initial:"))
    first, second = (w.message for w in load_model(write(tmp_path, text)).warnings)
    assert first == ("driver.J = 1e5 kg m^2 is outside the typical range 1e-6..10000 kg m^2 "
                     "of moment of inertia about the axis; did you mean 1e5 kg cm^2?")
    # one warning per parameter: its first entry outside the range
    assert second.startswith("more.amplitudes[1] = 3e6 N m is outside the typical range "
                             "-100000..100000 N m")


def test_values_in_the_range_and_plugin_parameters_are_not_checked(tmp_path):
    model = load_model(write(tmp_path, f"""\
        rattle: 1
        plugins: [{DATA / 'ledger_spring.py'}]
        blocks:
          a: {{type: inertia, J: 0.01}}
          b: {{type: inertia, J: 0.01}}
          s: {{type: ledger_spring, k: 1e30, factor: -7, connect: {{a: a, b: b}}}}
          d: {{type: spring_damper, k: 0, c: 0, connect: {{a: a, b: b}}}}
        """))
    assert model.warnings == []


# -- studies --------------------------------------------------------------------------------

STUDY = """\
name: st
model: pair.yaml
set:
  mesh.k: 300
vary:
  mesh.backlash: [0.06, 8e-5, 0.1]
"""


def test_a_study_is_checked_at_every_level_before_any_run(tmp_path, capsys):
    write(tmp_path, PAIR, "pair.yaml")
    path = write(tmp_path, STUDY, "st.yaml")
    set_w, vary_w = load_study(path).warnings
    assert (set_w.line, set_w.field) == (4, "set.mesh.k")
    assert set_w.message.startswith("mesh.k = 300 N/m is outside the typical range 1e6..1e11")
    assert (vary_w.line, vary_w.field) == (6, "vary.mesh.backlash")
    assert vary_w.message == (
        "mesh.backlash: 2 of its 3 values, 0.06..0.1 m, are outside the typical range "
        "1e-6..0.001 m of total backlash b along the line of action; did you mean "
        "0.06..0.1 mm?")
    out = tmp_path / "st.h5"
    assert main(["sweep", path, "--strict", "--no-dask", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:4: mesh.k = 300" in err and f"{path}:6: mesh.backlash" in err
    assert not out.exists() and not Path(f"{out}.part").exists()


def test_a_varied_model_parameter_names_the_blocks_it_sets(tmp_path):
    write(tmp_path, PAIR, "pair.yaml")
    path = write(tmp_path, "model: pair.yaml\nvary:\n  b: {linspace: [0.05 mm, 2 mm], "
                           "num: 3}\n", "st.yaml")
    (w,) = load_study(path).warnings
    # written with units: no unit is suggested
    assert w.message == ("mesh.backlash = $b: 2 of its 3 values, 0.001025..0.002 m, are "
                         "outside the typical range 1e-6..0.001 m of total backlash b along "
                         "the line of action")
    path = write(tmp_path, "model: pair.yaml\nvary:\n  b: {logspace: [5e-5, 0.5], "
                           "num: 5}\n", "st.yaml")
    (w,) = load_study(path).warnings
    assert w.message.endswith("3 of its 5 values, 0.005..0.5 m, are outside the typical "
                              "range 1e-6..0.001 m of total backlash b along the line of "
                              "action; did you mean 0.005..0.5 mm?")


# -- results --------------------------------------------------------------------------------

def test_a_runaway_speed_is_flagged_in_the_summary_and_in_solver(tmp_path, capsys):
    path = write(tmp_path, PAIR.replace("base_radius_a: 30 mm", "base_radius_a: 25"))
    out = tmp_path / "r.h5"
    assert main(["run", path, "-o", str(out), "--t-end", "2 ms"]) == 0
    captured = capsys.readouterr()
    assert "implausible result (no driveline does this):" in captured.out
    assert "body 'idler' reached" in captured.out and "(50,000 rpm)" in captured.out
    assert f"{out}: warning: implausible result: body 'idler'" in captured.err
    with h5py.File(out) as f:
        assert f["solver"].attrs["plausibility"].startswith("body 'idler' reached")


def test_a_plausible_run_says_ok(tmp_path, capsys):
    out = tmp_path / "ok.h5"
    assert main(["run", write(tmp_path, PAIR), "-o", str(out)]) == 0
    assert "plausibility: ok" in capsys.readouterr().out
    with h5py.File(out) as f:
        assert f["solver"].attrs["plausibility"] == "ok"


LEDGER = f"""\
rattle: 1
plugins: [{DATA / 'ledger_spring.py'}]
blocks:
  a: {{type: inertia, J: 0.01}}
  b: {{type: inertia, J: 0.01}}
  s: {{type: ledger_spring, k: 1000, factor: 1, connect: {{a: a, b: b}}}}
initial: {{a: {{theta: 0.01}}}}
scenario: {{t_end: {math.pi / 2 / math.sqrt(1000 * 200)!r}, sample_rate: 100 kHz}}
"""


def test_an_energy_ledger_that_does_not_close_is_flagged(tmp_path):
    """A quarter period of the two-inertia twist mode: the stored energy 1/2 k phi0^2 has
    turned into kinetic energy. Reported right, the ledger closes; reported twice, the
    balance loses half of it."""
    right = simulate(load_model(text=LEDGER))
    assert right.flags == [] and right.stats["plausibility"] == "ok"
    wrong = simulate(load_model(text=LEDGER, overrides=["s.factor=2"]))
    (flag,) = wrong.flags
    assert flag.startswith("the energy ledger does not close: kinetic + stored - work in + "
                           "dissipated changed by -0.05 J, 0.5 of the energy scale 0.1 J")
    assert wrong.stats["plausibility"] == flag


def test_strict_makes_an_implausible_result_a_failure_with_its_file_written(tmp_path, capsys):
    out = tmp_path / "wrong.h5"
    path = write(tmp_path, LEDGER)
    assert main(["run", path, "--set", "s.factor=2", "--strict", "-q", "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"rattle: error: the result in {out} is implausible (--strict): the energy " \
           f"ledger does not close" in err
    with h5py.File(out) as f:
        assert f.attrs["complete"] == 1
        assert f["solver"].attrs["plausibility"].startswith("the energy ledger")


def test_the_ledger_tolerance_follows_rtol():
    start, scale = (100.0, 0.0, 0.0, 0.0), 100.0
    end = lambda change: (100.0 + change, 0.0, 0.0, 0.0)  # noqa: E731
    assert plausible.ledger_flag(start, end(0.05), 1e-7) is None  # 5e-4 of the scale
    assert plausible.ledger_flag(start, end(0.2), 1e-7) is not None  # 2e-3
    assert plausible.ledger_flag(start, end(0.2), 1e-6) is None  # 1e4 rtol = 1e-2
    assert plausible.ledger_flag(start, end(2.0), 1e-6) is not None
    assert plausible.ledger_flag((0.0,) * 4, (0.0,) * 4, 1e-7) is None  # nothing moved


def test_initial_speeds_have_a_typical_range_too(tmp_path):
    path = write(tmp_path, PAIR.replace("omega: 1000 rpm", "omega: 3000"))
    (w,) = load_model(path).warnings
    assert (w.line, w.field) == (18, "initial.steady.omega")
    assert w.message == ("initial.steady.omega = 3000 rad/s is outside the typical range "
                         "-2100..2100 rad/s of an initial speed of a rotational body; did you "
                         "mean 3000 rpm?")
    (w,) = load_model(write(tmp_path, PAIR), overrides=["initial.idler.omega=2500"]).warnings
    assert w.file == "--set" and w.message.startswith("initial.idler.omega = 2500 rad/s")
    write(tmp_path, PAIR, "pair.yaml")
    study = write(tmp_path, "model: pair.yaml\nvary:\n  initial.steady.omega: [1000, 3000]\n",
                  "st.yaml")
    (w,) = load_study(study).warnings
    assert w.message.startswith("initial.steady.omega: 1 of its 2 values, 3000 rad/s, is "
                                "outside") and w.message.endswith("did you mean 3000 rpm?")


def test_the_fastest_body_of_each_kind_of_a_degree_of_freedom_is_named():
    from types import SimpleNamespace

    dof = SimpleNamespace(index=0, bodies=["slow", "fast", "car"],
                          ratios={"slow": 1.0, "fast": -40.0, "car": 0.3})
    lay = SimpleNamespace(dofs=[dof], body_kind={"slow": "rotational", "fast": "rotational",
                                                 "car": "translational"})
    (flag,) = plausible.speed_flags(lay, [200.0])  # fast: 8000 rad/s; car: 60 m/s
    assert flag.startswith("body 'fast' reached 76,394 rpm, beyond any driveline (50,000 rpm)")
    flags = plausible.speed_flags(lay, [600.0])  # car: 180 m/s
    assert len(flags) == 2 and flags[1].startswith("body 'car' reached 180.0 m/s (648 km/h)")
    assert plausible.speed_flags(lay, [100.0]) == []
