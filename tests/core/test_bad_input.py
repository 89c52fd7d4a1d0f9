"""Every class of bad input gives a clear message naming file, line and field (exit 2)."""
import textwrap

import pytest

from rattle.cli import main

GOOD = """\
rattle: 1
name: base
blocks:
  a: {type: inertia, J: 0.1}
  b: {type: inertia, J: 0.2}
  s:
    type: spring_damper
    k: 1000
    connect: {a: a, b: b}
scenario: {t_end: 0.01}
"""


def run_cli(tmp_path, text, *args, command="validate"):
    path = tmp_path / "model.yaml"
    path.write_text(textwrap.dedent(text))
    return main([command, str(path), *args]), str(path)


CASES = [
    # (description, replace what, by what, expected line, expected words)
    ("unknown block type", "type: spring_damper", "type: spring_dampr", 7,
     ["unknown block type", "spring_damper"]),
    ("unknown parameter", "    k: 1000\n", "    k: 1000\n    kk: 3\n", 9,
     ["unknown parameter 'kk'"]),
    ("missing parameter", "  a: {type: inertia, J: 0.1}", "  a: {type: inertia}", 4,
     ["missing required parameter 'J'"]),
    ("out of bounds", "J: 0.2", "J: -0.2", 5, ["blocks.b.J", ">= 0"]),
    ("negative stiffness", "k: 1000", "k: -1000", 8, ["blocks.s.k", ">= 0"]),
    ("unit mismatch", "k: 1000", "k: 1000 kg", 8, ["unit mismatch", "blocks.s.k"]),
    ("unconnected port", "connect: {a: a, b: b}", "connect: {a: a}", 9,
     ["port 'b' is not connected"]),
    ("port connected twice", "connect: {a: a, b: b}", "connect: {a: a, b: [a, b]}", 9,
     ["connected twice"]),
    ("unknown body", "connect: {a: a, b: b}", "connect: {a: a, b: c}", 9,
     ["unknown body 'c'"]),
    ("body without inertia", "J: 0.2", "J: 0", 5, ["body without inertia"]),
    ("disconnected subsystem", "scenario:", "  c: {type: inertia, J: 1}\nscenario:", 10,
     ["disconnected subsystem"]),
    ("yaml syntax", "connect: {a: a, b: b}", "connect: {a: a, b: b", 10,
     ["YAML syntax", "line 9"]),
    ("unknown top-level key", "scenario:", "scenari:", 10, ["unknown top-level key"]),
    ("bad scenario", "t_end: 0.01", "t_end: -1", 10, ["scenario.t_end"]),
]


@pytest.mark.parametrize("desc,old,new,line,words", CASES, ids=[c[0] for c in CASES])
def test_bad_input_message(tmp_path, capsys, desc, old, new, line, words):
    assert old in GOOD
    code, path = run_cli(tmp_path, GOOD.replace(old, new, 1))
    err = capsys.readouterr().err
    assert code == 2, err
    assert f"{path}:{line}:" in err, err
    for w in words:
        assert w in err, err
    assert "Traceback" not in err


def test_good_model_validates(tmp_path, capsys):
    code, _ = run_cli(tmp_path, GOOD)
    assert code == 0
    assert "OK" in capsys.readouterr().out


def test_algebraic_loop(tmp_path, capsys):
    # two blocks whose inputs feed each other (plugin-free: use a test block from data/)
    from pathlib import Path

    plugin = Path(__file__).parent.parent / "data" / "gain_block.py"
    text = GOOD.replace("blocks:\n", f"plugins: [{plugin}]\nblocks:\n") + textwrap.dedent("""\
    """)
    text = text.replace("scenario:", "  g1: {type: gain, k: 1, inputs: {u: g2.y}}\n"
                        "  g2: {type: gain_torque, k: 1, inputs: {u: g1.y}, connect: {flange: a}}\n"
                        "scenario:")
    code, path = run_cli(tmp_path, text)
    err = capsys.readouterr().err
    assert code == 2
    assert "algebraic loop" in err and "g1" in err and "g2" in err


def test_bad_override(tmp_path, capsys):
    code, _ = run_cli(tmp_path, GOOD, "--set", "s.kk=3")
    err = capsys.readouterr().err
    assert code == 2 and "--set" in err and "kk" in err
    code, _ = run_cli(tmp_path, GOOD, "--set", "s.k=-5")
    err = capsys.readouterr().err
    assert code == 2 and "blocks.s.k" in err


def test_bad_input_does_not_touch_existing_result(tmp_path, capsys):
    out = tmp_path / "result.h5"
    out.write_bytes(b"earlier result")
    bad = GOOD.replace("J: 0.2", "J: -1")
    code, _ = run_cli(tmp_path, bad, "-o", str(out), command="run")
    assert code == 2
    assert out.read_bytes() == b"earlier result"


def test_missing_model_file(capsys):
    assert main(["validate", "/nonexistent/model.yaml"]) == 2
    assert "not found" in capsys.readouterr().err
