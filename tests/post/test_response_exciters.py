"""rattle response: any block with an order law excites it (core/block.py:
excitation_orders, order_amplitudes, orders_off): an engine, a harmonic_torque by angle and
a plugin (tests/data/order_shaker.py) give the same response for the same order law."""
import math
from pathlib import Path

import numpy as np
import pytest

from conftest import model_from
from rattle.core.errors import ModelError
from rattle.post.modes import engine_blocks, linear_model
from rattle.post.response import forced_response

DATA = Path(__file__).resolve().parents[1] / "data"
W0, C_G = 100.0, 7.0
BASE = """
rattle: 1
name: chain
{plugins}blocks:
  b1: {{type: inertia, J: 0.2}}
  b2: {{type: inertia, J: 0.05}}
  b3: {{type: inertia, J: 0.1}}
  mean: {{type: torque_source, torque: {mean!r}, connect: {{flange: b1}}}}
{source}
  s1: {{type: spring_damper, k: 2000.0, c: 1.8, connect: {{a: b1, b: b2}}}}
  s2: {{type: spring_damper, k: 5000.0, c: 2.0, connect: {{a: b2, b: b3}}}}
  loss: {{type: housing_drag, c: {cg!r}, connect: {{flange: b3}}}}
initial:
  steady: {{body: b1, omega: {w0!r}}}
scenario: {{t_end: 1.0}}
"""
PHASE = 0.7
SOURCES = {
    "engine": "  src: {type: engine, connect: {flange: b1}, torque: 0.0, amplitudes: [0.05, 0.02],"
              f" orders: [2, 4], phases: [{PHASE}, 0.0]}}",
    "harmonic_torque": "  src: {type: harmonic_torque, connect: {flange: b1}, by: angle, "
                       f"amplitudes: [0.05, 0.02], orders: [2, 4], phases: [{PHASE}, 0.0]}}",
    "plugin": "  src: {type: order_shaker, connect: {flange: b1}, omega_ref: 100.0, "
              f"amplitudes: [0.05, 0.02], orders: [2, 4], phases: [{PHASE}, 0.0]}}",
}


def chain(kind):
    plugins = f"plugins: [{str(DATA / 'order_shaker.py')!r}]\n" if kind == "plugin" else ""
    return model_from(BASE.format(plugins=plugins, source=SOURCES[kind], mean=C_G * W0,
                                  cg=C_G, w0=W0))


@pytest.mark.parametrize("kind", ["harmonic_torque", "plugin"])
def test_the_same_order_law_gives_the_engine_s_response(kind):
    omega = np.array([W0])
    ref = forced_response(chain("engine"), [2, 4], omega)
    res = forced_response(chain(kind), [2, 4], omega)
    assert res.engine == "src"
    np.testing.assert_allclose(res.torque_amplitude, [[0.05], [0.02]], rtol=1e-12)
    np.testing.assert_allclose(res.alpha, ref.alpha, rtol=1e-9)
    np.testing.assert_allclose(res.twist, ref.twist, rtol=1e-9)
    assert res.alpha[0, 0, 0] > 0


def test_the_plugin_s_amplitudes_follow_its_law_over_speed():
    """order_shaker's amplitude grows as omega^2: 4x at twice the speed, where the engine's
    stays; the hook is asked at each speed of the grid."""
    res = forced_response(chain("plugin"), [2], np.array([W0, 2 * W0]))
    assert res.torque_amplitude[0] == pytest.approx([0.05, 0.2], rel=1e-12)
    eng = forced_response(chain("engine"), [2], np.array([W0, 2 * W0]))
    assert eng.torque_amplitude[0] == pytest.approx([0.05, 0.05], rel=1e-12)


@pytest.mark.parametrize("kind", ["harmonic_torque", "plugin", "engine"])
def test_the_linear_model_silences_the_orders(kind):
    """The Jacobian must not see the angle derivative of the excitation: orders_off."""
    m = chain(kind)
    assert [s.name for s in engine_blocks(m)] == ["src"]
    lin = linear_model(m, engine_blocks(m))
    assert list(lin.blocks["src"].values["amplitudes"]) == [0.0, 0.0]


def test_a_harmonic_torque_by_time_has_no_order_law():
    text = SOURCES["harmonic_torque"].replace("by: angle", "by: time, frequency: 10 Hz")
    m = model_from(BASE.format(plugins="", source=text, mean=C_G * W0, cg=C_G, w0=W0))
    assert engine_blocks(m) == []
    with pytest.raises(ModelError, match="src is a harmonic_torque by time"):
        forced_response(m, [2], np.array([W0]))


def test_missing_order_is_named_at_the_block():
    with pytest.raises(ModelError, match="src has no order 3 .its orders: 2, 4."):
        forced_response(chain("harmonic_torque"), [3], np.array([W0]))


def test_cli_response_of_a_plugin_excitation(tmp_path, capsys):
    """rattle response on a model file whose excitation is the plugin (named by its path,
    relative to the model file)."""
    import shutil

    from rattle.cli import main

    shutil.copy(DATA / "order_shaker.py", tmp_path / "order_shaker.py")
    text = BASE.format(plugins="plugins: [./order_shaker.py]\n", source=SOURCES["plugin"],
                       mean=C_G * W0, cg=C_G, w0=W0)
    path = tmp_path / "shaker.yaml"
    path.write_text(text)
    assert main(["response", str(path), "--orders", "2", "--speed", "50..200",
                 "--points", "4", "-o", str(tmp_path / "r.h5")]) == 0
    out = capsys.readouterr().out
    assert "forced response to src (order_shaker), orders 2" in out
    import h5py

    with h5py.File(tmp_path / "r.h5") as f:
        U = f["response/torque_amplitude"][0]
    np.testing.assert_allclose(U, 0.05 * (np.array([50, 100, 150, 200]) / W0) ** 2,
                               rtol=1e-12)
