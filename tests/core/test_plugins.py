"""Plugin blocks from outside the package, and the built-in registry."""
import math
from pathlib import Path

import numpy as np
import pytest

from conftest import model_from, run_text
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
