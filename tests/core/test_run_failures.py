"""What a run does when things go wrong around it (issue 9, classes 1, 4, 6, 7, 8, 11):
where it writes, a killed process, a full disk, two writers, a collapsed step, Ctrl-C, a
plugin kernel numba cannot compile, a closed pipe. Each checks the exit code, the message
and that what was written before survives or stays readable."""
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from rattle.cli import main
from rattle.core.outpath import OutputLock
from rattle.core.results import load_results

DATA = Path(__file__).parent.parent / "data"
DEMO = Path(__file__).parents[2] / "models" / "demo.yaml"

SMALL = """\
rattle: 1
name: {name}
blocks:
  a: {{type: inertia, J: 0.1}}
  b: {{type: inertia, J: 0.2}}
  s: {{type: spring_damper, k: 1000, c: 0.1, connect: {{a: a, b: b}}}}
  drive: {{type: torque_source, torque: 5, connect: {{flange: a}}}}
scenario: {{t_end: 0.01}}
"""


def _model(tmp_path, name="small", text=SMALL):
    path = tmp_path / "model.yaml"
    path.write_text(text.format(name=name))
    return path


def _rattle(*args, limit_file=None, **kw):
    """``python -m rattle ARGS`` in a subprocess (optionally under ``ulimit -f``)."""
    def limits():
        if limit_file is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (limit_file, limit_file))

    return subprocess.Popen([sys.executable, "-m", "rattle", *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=limits, **kw)


def _wait_for_size(path, size, proc, timeout=60):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if path.exists() and path.stat().st_size >= size:
            return
        if proc.poll() is not None:
            pytest.fail(f"the run ended early: {proc.communicate()}")
        time.sleep(0.05)
    pytest.fail(f"{path} did not reach {size} bytes")


# ---- class 1: where a run writes -----------------------------------------------------

def test_default_output_stays_in_the_working_directory(tmp_path, monkeypatch, capsys):
    (tmp_path / "results").mkdir()
    important = tmp_path / "results" / "important.h5"
    important.write_bytes(b"keep me")
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    model = _model(tmp_path, name="../results/important")
    assert main(["run", str(model), "--quiet"]) == 0
    assert important.read_bytes() == b"keep me"
    assert (work / "results_important.h5").is_file()
    assert not list(work.glob("*.lock"))


@pytest.mark.parametrize("what", ["folder", "missing folder", "long name", "unwritable"])
def test_bad_output_fails_before_the_model_is_read(tmp_path, capsys, what):
    if what == "unwritable" and os.geteuid() == 0:
        pytest.skip("root may write anywhere")
    target = {"folder": tmp_path,
              "missing folder": tmp_path / "nowhere" / "r.h5",
              "long name": tmp_path / ("r" * 300 + ".h5"),
              "unwritable": tmp_path / "ro" / "r.h5"}[what]
    if what == "unwritable":
        (tmp_path / "ro").mkdir()
        (tmp_path / "ro").chmod(0o555)
    # the model is bad too: the -o error comes first, so -o was checked before anything
    model = _model(tmp_path, text=SMALL.replace("J: 0.2", "J: -1"))
    assert main(["run", str(model), "-o", str(target)]) == 2
    err = capsys.readouterr().err
    assert "-o:" in err and "blocks.b.J" not in err and "Traceback" not in err
    assert not list(tmp_path.glob("*.part"))


def test_dot_into_a_missing_folder(tmp_path, capsys):
    model = _model(tmp_path)
    assert main(["graph", str(model), "--dot", str(tmp_path / "no" / "g.dot")]) == 2
    err = capsys.readouterr().err
    assert "--dot" in err and "does not exist" in err


# ---- class 8: two writers, a stale .part ---------------------------------------------

def test_a_second_writer_is_refused_naming_the_first(tmp_path, capsys):
    out = tmp_path / "r.h5"
    out.write_bytes(b"earlier result")
    with OutputLock(out):  # as another rattle run holds it
        assert main(["run", str(_model(tmp_path)), "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"pid {os.getpid()}" in err and str(out) in err
    assert out.read_bytes() == b"earlier result"
    assert main(["run", str(_model(tmp_path)), "-o", str(out), "--quiet"]) == 0


def test_a_stale_part_is_replaced_and_said_so(tmp_path, capsys):
    out = tmp_path / "r.h5"
    Path(f"{out}.part").write_bytes(b"left by a crash")
    assert main(["run", str(_model(tmp_path)), "-o", str(out), "--quiet"]) == 0
    assert "did not finish" in capsys.readouterr().err
    assert load_results(out).attrs["complete"]


# ---- class 7: killed, disk full --------------------------------------------------------

def _check_readable_part(part):
    r = load_results(part)
    n = len(r.time)
    assert n > 0 and not r.attrs["complete"]
    assert np.all(np.diff(r.time) > 0)
    for name, values in r.signals.items():
        assert len(values) == n and np.all(np.isfinite(values)), name
    return r


def _stopped_run(tmp_path, signum, size):
    """A long demo run stopped by ``signum`` once its .part holds ``size`` bytes:
    (the process after its end, its stderr, the .part)."""
    out = tmp_path / "k.h5"
    part = Path(f"{out}.part")
    proc = _rattle("run", DEMO, "-o", out, "--quiet", "--t-end", "100")
    _wait_for_size(part, size, proc)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    return proc, err, part


def test_kill_9_mid_run_leaves_a_readable_part(tmp_path):
    _, _, part = _stopped_run(tmp_path, signal.SIGKILL, 3_000_000)
    r = _check_readable_part(part)
    assert r.attrs["status"] == "running"
    assert len(r.time) % 4096 == 0  # whole chunks only: the in-flight one is not read


def test_a_full_disk_stops_the_run_with_a_readable_part(tmp_path):
    out = tmp_path / "full.h5"
    out.write_bytes(b"earlier result")
    proc = _rattle("run", DEMO, "-o", out, "--quiet", "--t-end", "5",
                   limit_file=3_000_000)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, err
    assert "Traceback" not in err and "disk is full" in err and ".part" in err
    assert out.read_bytes() == b"earlier result"
    r = _check_readable_part(Path(f"{out}.part"))
    assert r.attrs["status"].startswith("failed: the disk is full")


def test_a_disk_full_before_the_header_is_a_clear_error(tmp_path):
    out = tmp_path / "full.h5"
    proc = _rattle("run", DEMO, "-o", out, "--quiet", "--t-end", "0.05", limit_file=40_000)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, err
    assert "disk is full" in err and "Traceback" not in err and "Segmentation" not in err
    assert not out.exists() and not Path(f"{out}.lock").exists()


# ---- class 6: run-time failures ----------------------------------------------------------

def test_a_collapsed_step_fails_naming_time_and_state(tmp_path, capsys):
    out = tmp_path / "stiff.h5"
    code = main(["run", str(DEMO), "-o", str(out), "--quiet", "--set", "mesh1.k=1e25",
                 "--set", "solver.max_steps=1e6"])
    err = capsys.readouterr().err
    assert code == 1, err
    assert "step size collapsed near t =" in err
    assert "the shortest contact is mesh1's" in err and "limits the" in err
    assert f"{out}.part" in err


def test_ctrl_c_says_where_the_samples_are(tmp_path):
    proc, err, part = _stopped_run(tmp_path, signal.SIGINT, 2_000_000)
    assert proc.returncode == 130, err
    assert "interrupted" in err and str(part) in err and "Traceback" not in err
    r = _check_readable_part(part)
    assert r.attrs["status"] == f"interrupted at t = {r.time[-1]:.6g} s"  # all it computed
    for pair, ev in r.events.items():  # the counters count what the file holds
        # the counts come from the records in memory, the datasets from the writer thread:
        # every record reached the file
        n_file = int(np.isfinite(ev["velocity"]).sum())  # the records that are entries
        assert ev["entries_drive"] + ev["entries_coast"] == n_file, pair


# ---- class 4: a plugin kernel numba cannot compile ------------------------------------

def test_a_kernel_numba_cannot_compile_names_plugin_block_and_kernel(tmp_path, capsys):
    text = (f"rattle: 1\nplugins: [{DATA / 'untypable_kernel.py'}]\nblocks:\n"
            "  w: {type: inertia, J: 1}\n"
            "  brake: {type: text_brake, c: 1, connect: {flange: w}}\n")
    path = tmp_path / "m.yaml"
    path.write_text(text)
    assert main(["run", str(path), "-o", str(tmp_path / "r.h5"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "untypable_kernel.py:" in err and "text_brake_kernel" in err
    assert "blocks brake" in err and "numba says" in err and "Traceback" not in err


# ---- class 11: a reader that leaves early ---------------------------------------------

@pytest.mark.parametrize("command", [["blocks"], ["blocks", "gear_mesh"]])
def test_a_closed_pipe_is_no_error(command):
    proc = _rattle(*command)
    proc.stdout.close()  # the reader is gone before rattle writes (like `| head -0`)
    err = proc.stderr.read()
    proc.wait(timeout=60)
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "BrokenPipe" not in err


def test_report_into_a_closed_pipe(tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "r.h5"
    assert main(["run", str(DEMO), "-o", str(out), "--quiet", "--t-end", "0.05"]) == 0
    proc = _rattle("report", out, "-o", tmp_path / "rep")
    proc.stdout.close()
    err = proc.stderr.read()
    proc.wait(timeout=120)
    assert proc.returncode == 0, err
    assert "Traceback" not in err


def test_h5py_reads_a_part_without_rattle(tmp_path):
    """The watermark is plain HDF5: any reader can cut an incomplete file where it is safe."""
    _, _, part = _stopped_run(tmp_path, signal.SIGKILL, 2_000_000)
    with h5py.File(part, "r") as f:
        n = int(f.attrs["samples_written"])
        assert n > 0 and f["time"][:n].shape == (n,)
        for g in f["events"].values():
            m = g.attrs["written"]
            assert g["entry_time"][:m].shape[0] == m
            assert np.all(np.isfinite(f["time"][:n]))  # what is past the mark: NaN (unwritten)


def test_a_chunk_handed_twice_is_written_once(tmp_path):
    """A Ctrl-C between the writer taking a chunk and the caller knowing it makes the caller
    hand the chunk again: the writer keeps each chunk number once."""
    from rattle.core.run import prepare
    from rattle.core.model import load_model
    from rattle.core.results import ResultWriter
    from rattle.core.system import recorded_signals

    model = load_model(DEMO)
    lay, _ = prepare(model)
    rec = recorded_signals(lay, model.record)
    w = ResultWriter(str(tmp_path / "w.h5"), model, lay, rec, "test", 16)
    t = np.arange(16) * 1e-3
    samples = (t, np.zeros((16, lay.n_states)), np.zeros((16, len(rec))))
    events = (np.zeros((0, 6)), np.zeros(0, dtype=np.int64))
    w.submit(samples, events, seq=0)
    w.submit(samples, events, seq=0)  # the same chunk again
    w.submit((t + 0.016, *samples[1:]), events, seq=1)
    w.finish("complete", {}, [(None, None)] * len(rec), [], True)
    r = load_results(tmp_path / "w.h5")
    np.testing.assert_allclose(r.time, np.arange(32) * 1e-3)


def test_modes_into_a_file_that_is_not_hdf5(tmp_path, capsys):
    bad = tmp_path / "x.h5"
    bad.write_text("not HDF5")
    assert main(["modes", str(DEMO), "-o", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "-o:" in err and "Traceback" not in err
    assert bad.read_text() == "not HDF5"
