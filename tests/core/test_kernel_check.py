"""Plugin kernels that write or read outside the entries they are handed are refused before
a run (rattle/core/kernelcheck.py); the built-in kernels pass the same check."""
import glob
import textwrap
from pathlib import Path

import pytest

from conftest import model_from
from rattle.cli import main
from rattle.core import kernelcheck, registry
from rattle.core.errors import ModelError
from rattle.core.graph import build_graph
from rattle.core.system import build_layout

DATA = Path(__file__).parent.parent / "data"
ROOT = Path(__file__).parent.parent.parent
STRAY = DATA / "stray_kernels.py"

MODEL = """\
rattle: 1
name: stray
plugins: [{plugin}]
blocks:
  wheel: {{type: inertia, J: 0.5}}
  hub: {{type: inertia, J: 0.5}}
  shaft: {{type: spring_damper, k: 100, c: 1, connect: {{a: wheel, b: hub}}}}
  brake: {{type: {type}, c: 0.25, {connect}}}
initial: {{wheel: {{omega: 100.0}}}}
scenario: {{t_end: 0.05, sample_rate: 100}}
"""
FLANGE = "connect: {flange: wheel}"


@pytest.fixture
def fresh_marks(tmp_path, monkeypatch):
    """Marks of checked kernels in a folder of this test's own: every kernel is checked."""
    marks = tmp_path / "marks"
    monkeypatch.setattr(kernelcheck, "_marks", lambda: marks)
    return marks


def _run(tmp_path, block_type, connect=FLANGE, plugin=STRAY):
    path = tmp_path / "m.yaml"
    path.write_text(MODEL.format(plugin=plugin, type=block_type, connect=connect))
    return main(["run", str(path), "-o", str(tmp_path / "r.h5"), "--quiet"])


# (block type, the line of the stray access in stray_kernels.py, expected in the message)
STRAYS = [
    ("y_past_brake", "y[1] = 2.0 * T",
     ["writes y[1], past the end", "1 entry (its outputs: torque)"]),
    ("e_past_brake", "e[3] = 0.5", ["writes e[3], past the end", "3 entries"]),
    ("dx_past_brake", "dx[1] = 1.0", ["writes dx[1], past the end", "1 entry"]),
    ("tau_other_brake", "tau[a + 1] -= T", ["writes tau[1], of body 'hub'",
                                            "not at one of its ports", "'wheel'"]),
    ("u_past_brake", "u[0] * u[1]", ["reads u[1], past the end", "(its signal inputs: g)"]),
    ("omega_other_brake", "omega[a + 1]", ["reads omega[1], of body 'hub'"]),
]


def _line_of(text):
    lines = STRAY.read_text().splitlines()
    return next(i for i, ln in enumerate(lines, 1) if text in ln)


@pytest.mark.parametrize("block_type, source, words", STRAYS, ids=[s[0] for s in STRAYS])
def test_a_stray_kernel_is_refused_naming_block_array_and_index(tmp_path, capsys, fresh_marks,
                                                                  block_type, source, words):
    assert _run(tmp_path, block_type) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert f"stray_kernels.py:{_line_of(source)}: {block_type}.kernel:" in err, err
    assert f"of block type {block_type!r} (block 'brake')" in err, err
    for w in words:
        assert w in err, err
    assert not (tmp_path / "r.h5").exists() and not fresh_marks.exists()


def test_a_clearance_kernel_that_writes_its_parameters_is_refused(tmp_path, capsys,
                                                                   fresh_marks):
    connect = "c: 1e4, b: 0.01, connect: {a: wheel, b: hub}"
    text = MODEL.replace("c: 0.25, ", "")
    path = tmp_path / "m.yaml"
    path.write_text(text.format(plugin=STRAY, type="p_writing_backlash", connect=connect))
    assert main(["run", str(path), "-o", str(tmp_path / "r.h5"), "--quiet"]) == 2
    err = capsys.readouterr().err
    line = _line_of("p[2] *= 0.5")
    assert f"stray_kernels.py:{line}: p_writing_backlash.clearance_kernel:" in err, err
    assert "writes p[2], which it may only read" in err, err


def test_a_sound_plugin_is_checked_once(tmp_path, capsys, fresh_marks, monkeypatch):
    """viscous_brake passes and is marked; the next run of it checks nothing."""
    assert _run(tmp_path, "viscous_brake", plugin=DATA / "viscous_brake.py") == 0
    assert len(list(fresh_marks.iterdir())) == 1

    def fail(*args):
        raise AssertionError("a marked kernel was checked again")

    monkeypatch.setattr(kernelcheck, "_check_block", fail)
    assert _run(tmp_path, "viscous_brake", plugin=DATA / "viscous_brake.py") == 0


def test_an_edited_kernel_is_checked_again(tmp_path):
    """The mark's name holds the hash of the kernel's source file."""
    plugin = tmp_path / "brake.py"
    plugin.write_text((DATA / "viscous_brake.py").read_text())
    registry.forget_plugins()  # as load_model does: the earlier tests' plugins are gone
    cls = registry.load_plugin(str(plugin), tmp_path)[0]
    shape = (1, 0, 0, 1, 1)
    before = kernelcheck._key(cls.kernel, "kernel", shape)
    plugin.write_text(plugin.read_text().replace("y[0] = T", "y[0] = T + 0.0"))
    assert kernelcheck._key(cls.kernel, "kernel", shape) != before
    assert kernelcheck._key(cls.kernel, "kernel", (1, 0, 0, 2, 1)) != before
    registry.forget_plugins()


# ---- the oracle: every built-in kernel passes the same check ----------------------------

# the built-in kernels that no shipped model uses
EXTRA = ["""\
rattle: 1
blocks:
  a: {type: inertia, J: 0.1}
  b: {type: inertia, J: 0.2}
  lash: {type: backlash, c: 1e4, d: 1, b: 0.01, connect: {a: a, b: b}}
  motor: {type: speed_source, omega: 10, k: 100, connect: {flange: a}}
""", """\
rattle: 1
blocks:
  car: {type: mass, m: 1200}
  road: {type: road_load, f_r: 0.012, m: 1200, grade: 0.05, connect: {body: car}}
initial: {car: {omega: 3.0}}
"""]


def _layouts():
    for path in sorted(glob.glob(str(ROOT / "models" / "*.yaml"))):
        try:
            model = model_from(Path(path).read_text(), filename=path)
        except ModelError:
            continue  # a study file
        yield build_layout(build_graph(model))
    for text in EXTRA:
        yield build_layout(build_graph(model_from(text)))


def test_every_builtin_kernel_passes_the_check():
    from rattle.core.codegen import system_module

    checked = set()
    for lay in _layouts():
        system_module(lay)  # materializes the kernels
        checked |= {getattr(f, "py_func", f) for (f, _, _) in
                    kernelcheck._pending(lay, trust_builtin=False, marks=False)}
        kernelcheck.check_layout(lay, trust_builtin=False, marks=False)
    every = {getattr(k, "py_func", k) for cls in registry.registry().values()
             for k in (cls.kernel, cls.clearance_kernel) if k is not None}
    assert not {f.__name__ for f in every - checked}
