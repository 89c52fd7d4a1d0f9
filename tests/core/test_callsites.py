"""The generated system's call sites: loops over runs, tables past a bound (core/callsites.py).

The text must not grow with the number of blocks of a type (its compile would grow with
it), and a group called from the table must compute exactly what the written-out calls do.
"""
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "system"))
from scale_model import scale_model  # noqa: E402

from rattle.core import callsites, codegen  # noqa: E402
from rattle.core.model import load_model  # noqa: E402
from rattle.core.run import prepare  # noqa: E402


def _layout(tmp_path, sections, **kw):
    path = tmp_path / f"chain{sections}.yaml"
    path.write_text(scale_model(sections, t_end=0.004, **kw))
    return prepare(load_model(path))


def _group(lay, block_type):
    return next(gc for gc in lay.calls if lay.kernels[gc.members[0]].spec.cls.name == block_type)


def test_a_group_splits_into_runs_at_equal_strides(tmp_path):
    lay, _ = _layout(tmp_path, 6)
    sources = _group(lay, "torque_source")  # the engine, then six drags alike
    assert not sources.tabled
    assert [len(r.members) for r in sources.runs] == [1, 6]
    assert sources.runs[0].steps is None and sources.runs[1].steps["p_off"] == 11
    meshes = _group(lay, "gear_mesh")
    assert len(meshes.runs) == 1 and meshes.runs[0].steps["ports"] == 2


def test_irregular_groups_are_tabled_and_the_text_does_not_grow(tmp_path):
    sizes = {}
    for n in (16, 64):
        lay, mod = _layout(tmp_path, n, irregular=True)
        sources = _group(lay, "torque_source")
        assert sources.tabled and sources.row == callsites.ROW
        rows = lay.ix[sources.table:sources.table + sources.row * len(sources.members)]
        assert rows.reshape(-1, sources.row)[:, callsites.NUMBER].tolist() == [
            j + 1 for j in sources.members]
        sizes[n] = Path(mod.__file__).read_text().count("\n")
    assert sizes[16] == sizes[64]
    lay, _ = _layout(tmp_path, 6, irregular=True)  # six runs of one: written out
    assert not _group(lay, "torque_source").tabled


def test_a_table_row_outside_its_arrays_is_caught(tmp_path):
    lay, _ = _layout(tmp_path, 16, irregular=True)
    gc = _group(lay, "torque_source")
    ix = lay.ix.copy()
    ix[gc.table + callsites.P_LEN] = lay.p.size
    with pytest.raises(RuntimeError, match="table row 0"):
        callsites.check_rows(lay, lay.calls, ix)


def _evaluate(lay, mod, y, t=0.013):
    from rattle.core.abi import array_functions
    from rattle.core.system import initial_work

    rhs, clearances = array_functions(mod)
    W, ds = initial_work(lay), np.zeros(lay.n_states)
    rhs(t, y, lay.p.copy(), ds, W, lay.ix)
    n = max(len(lay.clearances), 1)
    X, V, H = np.zeros(n), np.zeros(n), np.zeros(n)
    clearances(t, y, lay.p.copy(), W.copy(), lay.ix, X, V, H)
    return np.concatenate([ds, W[:-1], X, V, H])


def test_the_reference_called_from_tables_computes_the_same(monkeypatch):
    """Every group, the bodies and the equations of motion forced onto the table: the same
    derivatives, outputs and clearances, bit for bit, at perturbed states (the reference has
    wired signals, synchronisers that move bodies, DOFs of several bodies)."""
    from rattle.core.system import initial_state
    from rattle.models import builtin

    model = load_model(builtin("reference"))
    written = prepare(model)
    monkeypatch.setattr(callsites, "MAX_SITES", -1)
    monkeypatch.setattr(codegen, "MAX_BODY_SITES", -1)
    tabled = prepare(model)
    text = Path(tabled[1].__file__).read_text()
    assert text.count("for r in range(") == len(tabled[0].groups)
    assert "view_at(p_at, ix[r + 2], ix[r + 3]))" in text.split("def clearances")[1]
    y0 = initial_state(written[0])
    rng = np.random.default_rng(7)
    for _ in range(5):
        y = y0 + 1e-3 * rng.standard_normal(y0.size) * np.maximum(1.0, np.abs(y0))
        np.testing.assert_array_equal(_evaluate(*tabled, y), _evaluate(*written, y))


def test_a_tabled_run_matches_the_written_one(tmp_path, monkeypatch):
    """An irregular chain simulated with its drags from the table and written out."""
    import rattle

    path = tmp_path / "irregular.yaml"
    path.write_text(scale_model(12, t_end=0.003, irregular=True))
    model = load_model(path)
    tabled = rattle.simulate(model)
    assert _group(tabled.layout, "torque_source").tabled
    monkeypatch.setattr(callsites, "MAX_SITES", 10**9)
    written = rattle.simulate(model)
    assert not _group(written.layout, "torque_source").tabled
    assert tabled.stats["steps"] == written.stats["steps"]
    assert tabled.states.keys() == written.states.keys()
    for name in written.states:
        np.testing.assert_array_equal(tabled.states[name], written.states[name], err_msg=name)
    for name in written.signals:
        np.testing.assert_array_equal(tabled.signals[name], written.signals[name], err_msg=name)
