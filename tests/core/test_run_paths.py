"""The run's paths beside the integration: grouped kernel calls, kernel exceptions, what a
run keeps in memory, writer failures, the unit-conversion cache."""
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from conftest import run_text
from rattle.core.errors import SolverError
from rattle.core.run import FileSeries

DATA = os.path.join(os.path.dirname(__file__), "..", "data")

GROUPED = f"""
rattle: 1
name: grouped
plugins: [{os.path.join(DATA, "two_input_torque.py")}]
blocks:
  J: {{type: inertia, J: 1.0}}
  src: {{type: torque_source, torque: 1.0, connect: {{flange: J}}}}
  g1: {{type: two_input_torque, connect: {{flange: J}}, inputs: {{a: src.torque, b: 0.0}}}}
  g2: {{type: two_input_torque, connect: {{flange: J}}, inputs: {{a: 0.0, b: src.torque}}}}
  g3: {{type: two_input_torque, connect: {{flange: J}}, inputs: {{a: src.torque, b: 0.0}}}}
scenario: {{t_end: 0.01 s, sample_rate: 1 kHz}}
"""


def test_grouped_blocks_read_their_own_inputs():
    """Three blocks of one type, wired differently: each gets its own inputs (a group is
    called in a loop only when every member is wired the same way)."""
    res = run_text(GROUPED)
    assert res.signals["g1.torque"][-1] == pytest.approx(1.0)
    assert res.signals["g2.torque"][-1] == pytest.approx(10.0)
    assert res.signals["g3.torque"][-1] == pytest.approx(1.0)
    # J accelerates under 1 + 1 + 10 + 1 N m: omega = 13 t
    assert res.final_state[1] == pytest.approx(13 * 0.01, rel=1e-9)


# numba's C wrapper reports the kernel's exception as "unraisable" before the loop stops
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_a_raising_kernel_stops_the_run_naming_the_block():
    text = GROUPED.replace("  g3:", "  bad: {type: raising_block, connect: {flange: J}}\n  g3:")
    with pytest.raises(SolverError, match=r"block 'bad' \(raising_block\) raised"):
        run_text(text)


def test_keep_false_reads_the_file_and_equals_the_kept_run(tmp_path):
    text = GROUPED.replace("t_end: 0.01 s", "t_end: 0.05 s")
    kept = run_text(text)
    lazy = run_text(text, out=tmp_path / "r.h5", keep=False)
    assert isinstance(lazy.signals, FileSeries) and isinstance(lazy.states, FileSeries)
    assert set(lazy.signals) == set(kept.signals)
    for name in kept.signals:
        assert np.array_equal(lazy.signals[name], kept.signals[name])
    for name in kept.states:
        assert np.array_equal(lazy.states[name], kept.states[name])
    assert dict(lazy.signals.items()).keys() == kept.signals.keys()
    only = run_text(text, keep="signals", record=["g2.torque", "no.such"])
    assert list(only.signals) == ["g2.torque"] and only.states == {}


def test_a_failing_writer_fails_the_run_and_keeps_the_part(tmp_path, monkeypatch):
    from rattle.core import results

    calls = {"n": 0}
    write_chunk = results.ResultWriter.write_chunk

    def failing(self, *args, **kw):
        calls["n"] += 1
        if calls["n"] >= 2:
            raise OSError(28, "No space left on device")
        return write_chunk(self, *args, **kw)

    monkeypatch.setattr(results.ResultWriter, "write_chunk", failing)
    out = tmp_path / "r.h5"
    text = GROUPED.replace("t_end: 0.01 s", "t_end: 2 s").replace("1 kHz", "10 kHz")
    with pytest.raises(SolverError, match="No space left") as info:
        run_text(text, out=out, keep=False)
    assert info.value.partial == str(out) + ".part"
    assert os.path.exists(info.value.partial) and not out.exists()
    import threading

    assert not any(t.name == "rattle-writer" for t in threading.enumerate())


def test_unit_strings_are_read_from_the_cache_without_pint(tmp_path):
    """The second process that reads a model's unit strings never imports pint."""
    model = tmp_path / "m.yaml"
    model.write_text(textwrap.dedent("""
        rattle: 1
        name: units
        blocks:
          J: {type: inertia, J: 6.5e-4 kg m^2}
          drag: {type: torque_source, torque: -80 mN m, connect: {flange: J}}
        initial: {J: {omega: 1000 rpm}}
        scenario: {t_end: 20 ms}
        """))
    env = dict(os.environ, RATTLE_CACHE_DIR=str(tmp_path / "cache"))
    script = ("import sys; from rattle.core.model import load_model; "
              f"m = load_model({str(model)!r}); "
              "print(m.blocks['J'].values['J'], m.blocks['drag'].values['torque'], "
              "'pint' in sys.modules)")
    first = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                           text=True, check=True).stdout.split()
    second = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                            text=True, check=True).stdout.split()
    assert first == ["0.00065", "-0.08", "True"]
    assert second == ["0.00065", "-0.08", "False"]
    # a corrupted entry is ignored, not returned
    cache = tmp_path / "cache" / "units.json"
    cache.write_text(cache.read_text().replace("-0.08", '"oops"'))
    third = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                           text=True, check=True).stdout.split()
    assert third[:2] == ["0.00065", "-0.08"]


def test_a_later_run_of_a_system_in_the_process_skips_the_compile_step(monkeypatch):
    """A system this process has compiled or loaded runs again without asking the caches
    (the sweep worker's case); its results equal the first run's."""
    from rattle.core import codegen, cocompile
    from rattle.core.model import load_model
    from rattle.core.run import simulate

    first = simulate(load_model(text=GROUPED))

    def no_compile(*args, **kwargs):
        raise AssertionError("the compile step ran again")

    monkeypatch.setattr(cocompile, "start", no_compile)
    monkeypatch.setattr(codegen, "compile_cached", no_compile)
    again = simulate(load_model(text=GROUPED))
    assert again.stats["cache"] == "hit" and again.stats["compile_time"] < 0.01
    np.testing.assert_array_equal(again.final_state, first.final_state)
    np.testing.assert_array_equal(again.signals["J.omega"], first.signals["J.omega"])


def test_the_loop_is_called_through_its_compiled_entry_point():
    """The run's arguments have the types the loop was compiled for, so numba's dispatch is
    skipped (an entry point, not the dispatcher); arguments replaced later are typed anew."""
    from rattle.core import run as R
    from rattle.core.model import load_model
    from rattle.core.system import recorded_signals

    m = load_model(text=GROUPED)
    lay, mod = R.prepare(m)
    loop, _, _ = R.compile_model(mod, m.solver["method"], lay.ndof)
    run = R.Integration(lay, mod, loop, m.solver, 0.0, 0.01, 1e-3,
                        recorded_signals(lay, m.record))
    args, entry = run._entry
    assert args is run.args and entry is not loop.advance
    run.args = tuple(run.args)  # a new tuple (as bench_overhead builds its variants)
    assert run.advance() in (0, 1)  # a buffer full, or done
    assert run._entry[0] is run.args and run._entry[1] is not loop.advance
