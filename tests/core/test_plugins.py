"""Plugin blocks from outside the package, and the built-in registry."""
import math
from pathlib import Path

import numpy as np
import pytest

from conftest import model_from, run_text
from rattle.cli import main
from rattle.core import registry
from rattle.core.errors import ModelError

DATA = Path(__file__).parent.parent / "data"


def test_plugin_file_block_runs_with_closed_form():
    text = f"""
    rattle: 1
    name: plugin
    plugins: [{DATA / 'viscous_brake.py'}]
    blocks:
      wheel: {{type: inertia, J: 0.5}}
      brake: {{type: viscous_brake, c: 0.25, connect: {{flange: wheel}}}}
    initial: {{wheel: {{omega: 100.0}}}}
    scenario: {{t_end: 2.0, sample_rate: 100}}
    solver: {{rtol: 1e-10}}
    """
    res = run_text(text)
    expected = 100.0 * np.exp(-0.25 / 0.5 * res.time)
    np.testing.assert_allclose(res.signals["wheel.omega"], expected, rtol=1e-8)
    assert registry.origin("viscous_brake").startswith("plugin")


def test_plugin_relative_path(tmp_path):
    (tmp_path / "blocks_here.py").write_text((DATA / "viscous_brake.py").read_text())
    path = tmp_path / "m.yaml"
    path.write_text("rattle: 1\nplugins: [./blocks_here.py]\nblocks:\n"
                    "  w: {type: inertia, J: 1}\n"
                    "  b: {type: viscous_brake, c: 1, connect: {flange: w}}\n")
    from rattle.core.model import load_model

    m = load_model(path)
    assert m.blocks["b"].cls.name == "viscous_brake"


def test_missing_plugin_is_a_clear_error():
    with pytest.raises(ModelError) as exc:
        model_from("rattle: 1\nplugins: [./nowhere.py]\nblocks:\n  w: {type: inertia, J: 1}\n")
    assert "nowhere.py" in str(exc.value) and "test.yaml:2" in str(exc.value)


def test_builtin_blocks_are_entry_points():
    from importlib import metadata

    eps = metadata.entry_points().select(group="rattle.blocks")
    names = {e.name for e in eps}
    for name in ("inertia", "mass", "ground", "spring_damper", "gear_mesh", "rigid",
                 "gear_ratio", "torque_source"):
        assert name in names
        assert registry.get(name) is not None
        doc = registry.get(name).describe()
        assert name in doc


def test_a_replaced_builtin_does_not_leak_into_the_next_model(tmp_path):
    """A plugin that replaces 'inertia' (with replaces = 'inertia') serves its own model;
    the next model loaded in the same process, without the plugin, gets the built-in."""
    plugin = tmp_path / "repl.py"
    plugin.write_text(
        "from rattle.blocks.bodies import Inertia\n\n"
        "class MyInertia(Inertia):\n    name = 'inertia'\n    replaces = 'inertia'\n")
    from rattle.blocks.bodies import Inertia

    first = model_from(f"rattle: 1\nplugins: [{plugin}]\nblocks:\n  w: {{type: inertia, J: 1}}\n")
    assert first.blocks["w"].cls.__name__ == "MyInertia" and first.plugins
    second = model_from("rattle: 1\nblocks:\n  w: {type: inertia, J: 1}\n")
    assert second.blocks["w"].cls is Inertia and not second.plugins


# ---- the registry: a type defined twice, a replaces that does not replace -------------

BRAKE = (DATA / "viscous_brake.py").read_text()
KERNEL_BLOCK = """\
from rattle.core.block import Block, Flange, Output
from rattle.core.jit import jit


@jit
def k(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    y[0] = 0.0
    e[0] = 0.0
    e[1] = 0.0
    e[2] = 0.0


class {cls}(Block):
    name = {name!r}
    replaces = {replaces!r}
    ports = (Flange("a", "a"), Flange("b", "b"))
    outputs = (Output("torque", "N*m", "torque"),)
    kernel = k
"""


SPRING = "  s: {type: spring_damper, k: 1, connect: {a: w, b: v}}\n"


def _validate(tmp_path, capsys, plugins, block=SPRING):
    """Exit code and stderr of ``rattle validate`` of a model with these plugin files."""
    path = tmp_path / "m.yaml"
    path.write_text("rattle: 1\nplugins:\n" + "".join(f"  - {p}\n" for p in plugins)
                    + "blocks:\n  w: {type: inertia, J: 1}\n  v: {type: inertia, J: 1}\n"
                    + block)
    code = main(["validate", str(path)])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


def test_two_plugins_defining_one_type_are_refused_naming_both_files(tmp_path, capsys):
    first, second = tmp_path / "brakes_a.py", tmp_path / "brakes_b.py"
    first.write_text(BRAKE)
    second.write_text(BRAKE)
    code, err = _validate(tmp_path, capsys, [first, second])
    assert code == 2
    assert "m.yaml:4: plugins[1]:" in err and "'viscous_brake' is defined twice" in err
    assert str(first) in err and str(second) in err


def test_one_plugin_defining_a_type_twice_is_refused(tmp_path, capsys):
    plugin = tmp_path / "twice.py"
    plugin.write_text(BRAKE + "\n\nclass Again(ViscousBrake):\n    name = 'viscous_brake'\n")
    code, err = _validate(tmp_path, capsys, [plugin])
    assert code == 2 and "'viscous_brake' is defined twice" in err
    assert "class ViscousBrake" in err and "class Again" in err


def test_a_plugin_named_twice_is_one_definition(tmp_path, capsys):
    plugin = tmp_path / "brake.py"
    plugin.write_text(BRAKE)
    code, err = _validate(tmp_path, capsys, [plugin, plugin])
    assert code == 0, err


BODY = """\
from rattle.blocks.bodies import Inertia, Mass


class {cls}({base}):
    name = {name!r}
    replaces = {replaces!r}
"""

REPLACES = [
    # (plugin text, words expected in the message)
    (BODY.format(cls="MyInertia", base="Inertia", name="my_inertia", replaces="inertia"),
     ["class MyInertia", "says replaces = 'inertia', but registers as 'my_inertia'"]),
    (BODY.format(cls="Flywheel", base="Inertia", name="flywheel", replaces="flywheel"),
     ["says replaces = 'flywheel', but no block type 'flywheel' is installed"]),
    (KERNEL_BLOCK.format(cls="NotABody", name="inertia", replaces="inertia"),
     ["class NotABody", "'inertia' is a body and NotABody is not"]),
    (BODY.format(cls="BodySpring", base="Inertia", name="spring_damper",
                 replaces="spring_damper"),
     ["'spring_damper' is not a body and BodySpring is one"]),
    (BODY.format(cls="Slider", base="Mass", name="inertia", replaces="inertia"),
     ["'inertia' is a rotational body and Slider a translational one"]),
]


@pytest.mark.parametrize("text, words", REPLACES, ids=["other name", "nothing to replace",
                                                      "non-body for a body",
                                                      "body for a non-body", "other kind"])
def test_a_replaces_that_does_not_replace_is_refused(tmp_path, capsys, text, words):
    plugin = tmp_path / "repl.py"
    plugin.write_text(text)
    code, err = _validate(tmp_path, capsys, [plugin])
    assert code == 2, err
    assert "m.yaml:3: plugins[0]:" in err and str(plugin) in err, err
    for w in words:
        assert w in err, err


def test_two_entry_points_of_one_type_keep_the_first_and_say_so(monkeypatch, capsys):
    """Two installed distributions that register one name: the second is ignored, with a
    message naming both (a refusal at start-up would break every other block)."""
    from rattle.blocks.springs import SpringDamper

    class EP:
        def __init__(self, value):
            self.name, self.value = "twice", value

        def load(self):
            return SpringDamper

    eps = [EP("pkg_a.blocks:Twice"), EP("pkg_b.blocks:Twice"), EP("pkg_a.blocks:Twice")]
    monkeypatch.setattr(registry, "_entry_points", lambda: eps)
    for name in ("_origin", "_installed"):
        monkeypatch.setattr(registry, name, {})
    monkeypatch.setattr(registry, "_registry", None)
    assert registry.registry()["twice"] is SpringDamper
    assert registry.origin("twice") == "entry point pkg_a.blocks:Twice"
    err = capsys.readouterr().err
    assert err.count("defined twice") == 1  # the same distribution seen twice is no conflict
    assert "pkg_a.blocks:Twice" in err and "pkg_b.blocks:Twice" in err
