"""Hostile and careless input: every case exits 2 with file:line:field, never a traceback,
and leaves an existing result untouched (issue 9's classes 1-5 and 9)."""
import os
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from rattle.cli import main

DATA = Path(__file__).parent.parent / "data"

BASE = """\
rattle: 1
name: base
parameters: {k_shaft: 1000}
blocks:
  a: {type: inertia, J: 0.1}
  b: {type: inertia, J: 0.2}
  c: {type: inertia, J: 6.5e-4}
  s:
    type: spring_damper
    k: $k_shaft
    connect: {a: a, b: b}
  m:
    type: gear_mesh
    connect: {a: a, b: c}
    base_radius_a: 20 mm
    base_radius_b: 30 mm
    k: 2.0e8 N/m
    c: 600 N s/m
    backlash: 0.1 mm
  drive: {type: torque_source, torque: 5, connect: {flange: a}}
scenario: {t_end: 0.01}
"""
# lines of BASE, for the expected locations
L_PARAMS, L_A, L_B, L_C, L_S, L_K, L_M, L_BACKLASH, L_SCEN = 3, 5, 6, 7, 8, 10, 12, 19, 21


@dataclass
class Case:
    id: str
    old: str = ""  # replace this in BASE ...
    new: str = ""  # ... by this (or text: the whole file)
    line: object = None  # expected line in the message (None: not checked)
    words: list = field(default_factory=list)  # expected in the message
    args: list = field(default_factory=list)  # extra command-line arguments
    command: str = "validate"
    text: object = None  # str or bytes: the whole file


CASES = [
    # -- class 4: files that are not YAML text, values YAML gives as other types --------
    Case("binary file", text=b"\x89HDF\r\n\x1a\n\x00\x00\x00", line=1, words=["binary"]),
    Case("utf-16 file", text=BASE.encode("utf-16"), line=1, words=["UTF-16"]),
    Case("latin-1 file", text=BASE.replace("name: base", "name: b\xe4se").encode("latin-1"),
         line=2, words=["UTF-8"]),
    Case("empty file", text="", words=["mapping"]),
    Case("a list, not a mapping", text="- a\n- b\n", line=1, words=["mapping"]),
    Case("J null", "J: 0.2", "J: null", L_B, ["blocks.b.J", "no value"]),
    Case("J a list", "J: 0.2", "J: [1, 2]", L_B, ["blocks.b.J"]),
    Case("J a mapping", "J: 0.2", "J: {x: 1}", L_B, ["blocks.b.J"]),
    Case("J true", "J: 0.2", "J: true", L_B, ["blocks.b.J"]),
    Case("non-string key", "blocks:\n", "blocks:\n  ? [x, y]\n  : {type: inertia, J: 1}\n",
         5, ["blocks", "name"]),
    Case("block named by a number", "  c: {type: inertia", "  7: {type: inertia", L_C,
         ["blocks.7", "name"]),
    Case("parameters a list", "parameters: {k_shaft: 1000}", "parameters: [1, 2]", L_PARAMS,
         ["parameters", "mapping"]),
    Case("blocks a list", text="rattle: 1\nblocks: [a, b]\n", line=2, words=["blocks"]),
    Case("block a string", "  c: {type: inertia, J: 6.5e-4}", "  c: inertia", L_C,
         ["blocks.c", "mapping"]),
    Case("type a number", "  c: {type: inertia", "  c: {type: 3", L_C, ["blocks.c.type"]),
    Case("connect a list", "connect: {a: a, b: b}", "connect: [a, b]", L_S + 3,
         ["blocks.s.connect"]),
    Case("inputs a list", "connect: {flange: a}}", "connect: {flange: a}, inputs: [1]}",
         L_SCEN - 1, ["blocks.drive.inputs"]),
    Case("scenario a list", "scenario: {t_end: 0.01}", "scenario: [0.01]", L_SCEN,
         ["scenario"]),
    Case("solver a number", "scenario: {t_end: 0.01}", "scenario: {t_end: 0.01}\nsolver: 3",
         L_SCEN + 1, ["solver"]),
    Case("initial a list", "scenario:", "initial: [1]\nscenario:", L_SCEN, ["initial"]),
    Case("initial body a list", "scenario:", "initial: {a: [1]}\nscenario:", L_SCEN,
         ["initial.a"]),
    Case("record a mapping", "scenario:", "record: {a: 1}\nscenario:", L_SCEN, ["record"]),
    Case("plugins a string", "blocks:\n", "plugins: 3\nblocks:\n", 4, ["plugins"]),
    Case("format version a string", "rattle: 1", "rattle: one", 1, ["rattle", "version"]),
    Case("name a mapping", "name: base", "name: {a: 1}", 2, ["name"]),
    # -- class 5: values that parse but are invalid -----------------------------------
    Case("J inf", "J: 0.2", "J: .inf", L_B, ["blocks.b.J", "finite"]),
    Case("J nan", "J: 0.2", "J: .nan", L_B, ["blocks.b.J", "finite"]),
    Case("backlash 1e400 m", "backlash: 0.1 mm", "backlash: 1e400 m", L_BACKLASH,
         ["blocks.m.backlash", "finite"]),
    Case("k inf", "k: 2.0e8 N/m", "k: .inf", L_M + 5, ["blocks.m.k", "finite"]),
    Case("parameter inf", "k_shaft: 1000", "k_shaft: .inf", L_K, ["blocks.s.k", "finite"]),
    Case("spring from a body to itself", "connect: {a: a, b: b}", "connect: {a: a, b: a}",
         L_S + 3, ["blocks.s.connect", "itself"]),
    Case("mesh from a body to itself", "connect: {a: a, b: c}", "connect: {a: c, b: c}",
         L_M + 2, ["blocks.m.connect", "itself"]),
    Case("t_end before t_start", "{t_end: 0.01}", "{t_start: 1, t_end: 0.5}", L_SCEN,
         ["scenario.t_end", "t_start"]),
    Case("t_end 1e300", "{t_end: 0.01}", "{t_end: 1e300}", L_SCEN,
         ["scenario", "samples", "--max-samples"]),
    Case("sample rate 1e12 Hz", "{t_end: 0.01}", "{t_end: 1, sample_rate: 1e12 Hz}", L_SCEN,
         ["scenario", "samples"]),
    Case("unknown record signal", "scenario:", "record: [m.forse]\nscenario:", L_SCEN,
         ["record", "m.forse", "m.force"]),
    Case("record not a wire", "scenario:", "record: [7]\nscenario:", L_SCEN, ["record"]),
    Case("duplicate key in a block", "    k: 2.0e8 N/m\n", "    k: 2.0e8 N/m\n    k: 3\n",
         L_M + 6, ["blocks.m.k", "duplicate"]),
    Case("duplicate block", "  c: {type: inertia, J: 6.5e-4}\n",
         "  c: {type: inertia, J: 6.5e-4}\n  c: {type: inertia, J: 1}\n", L_C + 1,
         ["blocks.c", "duplicate"]),
    Case("bare unit", "backlash: 0.1 mm", "backlash: mm", L_BACKLASH,
         ["blocks.m.backlash", "without a value"]),
    Case("arithmetic in a unit string", "J: 0.2", "J: 10**10**10 kg m^2", L_B,
         ["blocks.b.J"]),
    Case("two numbers", "J: 0.2", "J: 0.2 0.3 kg m^2", L_B, ["blocks.b.J"]),
    Case("unknown unit", "J: 0.2", "J: 0.2 kg blorp^2", L_B, ["blocks.b.J"]),
    Case("temperature difference for a temperature", "scenario:",
         "  oil: {type: oil, nu_40: 100 cSt, nu_100: 15 cSt, T_rho_ref: 15 delta_degC}\n"
         "scenario:", L_SCEN, ["blocks.oil.T_rho_ref", "difference"]),
    Case("below absolute zero", "scenario:",
         "  oil: {type: oil, nu_40: 100 cSt, nu_100: 15 cSt, T_rho_ref: -300 degC}\n"
         "scenario:", L_SCEN, ["blocks.oil.T_rho_ref"]),
    Case("null model parameter", "parameters: {k_shaft: 1000}", "parameters: {k_shaft: null}",
         L_PARAMS, ["parameters.k_shaft", "null"]),
    Case("a signal recorded twice", "scenario:", "record: [m.force, m.force]\nscenario:",
         L_SCEN, ["record[1]", "twice"]),
    Case("--set record twice", args=["--set", "record=[m.force, m.force]"],
         words=["--set", "record[1]", "twice"]),
    Case("too many samples: the line of t_end", "scenario: {t_end: 0.01}",
         "scenario:\n  sample_rate: 1 kHz\n  t_end: 1e9", L_SCEN + 2,
         ["scenario.t_end", "samples"]),
    Case("too many samples from --set", args=["--set", "scenario.sample_rate=1e12"],
         words=["--set", "scenario.sample_rate", "samples"]),
    Case("fixed step beyond max_steps", command="run",
         args=["--set", "solver.method=rk4", "--set", "solver.step=1e-11"],
         words=["solver.step", "max_steps"]),
    # -- class 3: small inputs that would exhaust the machine ------------------------------
    Case("alias bomb", text=(
        "rattle: 1\n"
        "parameters:\n"
        "  a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1]\n"
        + "".join(f"  a{i}: &a{i} [{', '.join(['*a%d' % (i - 1)] * 9)}]\n"
                  for i in range(1, 9))
        + "blocks:\n  x: {type: inertia, J: $a8}\n"), words=["expand"]),
    Case("huge exponent", "J: 0.2", "J: 1 kg m^100000000", L_B, ["blocks.b.J"]),
    Case("over-long value", "J: 0.2", "J: " + "1" * 5000 + " kg", L_B, ["blocks.b.J"]),
    # -- command-line overrides ---------------------------------------------------------
    Case("--set initial of unknown body", args=["--set", "initial.zz.omega=5"],
         words=["--set", "initial.zz", "unknown body"]),
    Case("--set without =", args=["--set", "s.k"], words=["--set", "PATH=VALUE"]),
    Case("--set inf", args=["--set", "s.k=.inf"], words=["--set", "blocks.s.k", "finite"]),
    Case("--set frequency for a stiffness", args=["--set", "s.k=50Hz"],
         words=["--set", "blocks.s.k", "unit"]),
    Case("--set unknown block", args=["--set", "zz.k=1"], words=["--set", "zz.k"]),
    Case("--set unknown solver setting", args=["--set", "solver.rtoll=1e-6"],
         words=["--set", "solver.rtoll"]),
    Case("--t-end -1", command="run", args=["--t-end", "-1"],
         words=["--t-end", "after t_start"]),
    Case("--t-end with a unit of length", command="run", args=["--t-end", "3 m"],
         words=["--t-end", "unit"]),
    Case("--t-end 1e300", command="run", args=["--t-end", "1e300"],
         words=["--t-end", "samples", "--max-samples"]),
    # -- class 9: plugins are code ------------------------------------------------------
    Case("plugin calls sys.exit", "blocks:\n", f"plugins: [{DATA / 'exits_plugin.py'}]\n"
         "blocks:\n", 4, ["plugins[0]", "exit"]),
    Case("plugin replaces a built-in", "blocks:\n",
         f"plugins: [{DATA / 'replaces_inertia.py'}]\nblocks:\n", 4,
         ["plugins[0]", "built-in", "inertia"]),
    Case("plugin is a standard library module", "blocks:\n", "plugins: [antigravity]\nblocks:\n",
         4, ["plugins[0]", "standard library"]),
    Case("plugin module not installed", "blocks:\n", "plugins: [no_such_rattle_plugin]\n"
         "blocks:\n", 4, ["plugins[0]", "no module"]),
    Case("plugin file missing", "blocks:\n", "plugins: [./missing.py]\nblocks:\n", 4,
         ["plugins[0]", "not found"]),
    Case("plugin raises on import", "blocks:\n",
         f"plugins: [{DATA / 'raises_plugin.py'}]\nblocks:\n", 4,
         ["plugins[0]", "ZeroDivisionError"]),
]


def _write(tmp_path, case):
    path = tmp_path / "model.yaml"
    if case.text is None:
        assert case.old in BASE, case.old
        text = BASE.replace(case.old, case.new, 1)
    else:
        text = case.text
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(tmp_path, capsys, monkeypatch, case):
    monkeypatch.chdir(tmp_path)
    path = _write(tmp_path, case)
    args = [case.command, str(path), *case.args]
    earlier = tmp_path / "result.h5"
    if case.command == "run":
        earlier.write_bytes(b"an earlier result")
        args += ["-o", str(earlier), "--quiet"]
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    if case.line is not None:
        assert f"{path}:{case.line}:" in err, err
    for w in case.words:
        assert w in err, err
    if case.command == "run":
        assert earlier.read_bytes() == b"an earlier result"
        assert not Path(f"{earlier}.part").exists()


def test_base_model_is_good(tmp_path, capsys):
    assert main(["validate", str(_write(tmp_path, Case("good")))]) == 0


def test_the_speed_of_the_steady_body_moves_the_whole_steady_motion():
    from rattle.core.model import load_model
    from rattle.core.system import build_layout, initial_state
    from rattle.core.graph import build_graph

    text = BASE.replace("scenario:", "initial:\n  steady: {body: a, omega: 100}\nscenario:")

    def speeds(overrides):
        model = load_model(text=text, overrides=overrides, filename="m.yaml")
        lay = build_layout(build_graph(model))
        y = initial_state(lay)
        return {d.name: y[lay.ndof + d.index] for d in lay.dofs}

    base = speeds([])
    moved = speeds(["initial.a.omega=200"])
    for name, w in base.items():  # every body at twice its speed: one steady motion
        assert moved[name] == pytest.approx(2 * w)
    alone = speeds(["initial.c.omega=5"])  # another body: its own DOF only
    assert alone["c"] == 5 and alone["a"] == pytest.approx(base["a"])


def test_t_end_on_the_command_line_rescues_a_long_model(tmp_path, capsys):
    path = tmp_path / "m.yaml"
    path.write_text(BASE.replace("{t_end: 0.01}", "{t_end: 1e6}"))
    assert main(["validate", str(path)]) == 2  # the file alone: 1e9 samples
    assert "--max-samples" in capsys.readouterr().err
    assert main(["run", str(path), "--t-end", "0.01", "-o", str(tmp_path / "r.h5"),
                 "--quiet"]) == 0


@pytest.mark.parametrize("target", ["", "part folder"])
def test_outputs_that_cannot_be_files(tmp_path, capsys, target):
    path = tmp_path / "m.yaml"
    path.write_text(BASE)
    if target == "part folder":
        (tmp_path / "r.h5.part").mkdir()
        target = str(tmp_path / "r.h5")
    assert main(["run", str(path), "-o", target, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "-o:" in err and "Traceback" not in err


def test_max_steps_caps_the_total(tmp_path, capsys):
    path = tmp_path / "m.yaml"
    path.write_text(BASE)
    assert main(["run", str(path), "-o", str(tmp_path / "r.h5"), "--quiet",
                 "--set", "solver.max_steps=5"]) == 1  # it takes 10
    assert "steps by t =" in capsys.readouterr().err


def test_yaml_merge_keys_may_be_overridden_but_own_keys_not_repeated():
    from rattle.core.errors import ModelError
    from rattle.core.yamlio import load_text

    data = load_text("base: &b {type: inertia, J: 1}\nx:\n  <<: *b\n  J: 2\n", "m.yaml")
    assert data["x"] == {"type": "inertia", "J": 2} and data["x"].line_of("J") == 4
    with pytest.raises(ModelError, match="m.yaml:4: x.J: duplicate key 'J'"):
        load_text("base: &b {type: inertia, J: 1}\nx:\n  J: 2\n  J: 3\n", "m.yaml")


@pytest.mark.parametrize("text", [
    "a: &a {x: 1}\nb: &b {x: 2}\nc: {<<: [*a, *b]}\n",  # the first mapping listed wins
    "base: &base {x: 1}\na: &a {<<: *base, x: 2}\nc: {<<: *a}\n",  # a merged merge
    "c: {<<: &a {<<: {x: 1}, x: 2}}\nd: *a\n",  # an anchored node used twice
])
def test_yaml_merge_rules_as_pyyaml(text):
    import yaml

    from rattle.core.yamlio import load_text

    assert load_text(text) == yaml.safe_load(text)
