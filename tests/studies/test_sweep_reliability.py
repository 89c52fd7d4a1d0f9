"""rattle sweep when things go wrong: SIGTERM, a worker process that dies, the archive's
default name, bad -o, two writers, studies too large to build, hostile study files.

Workers are harmed by the test plugin ``tests/data/worker_hazards.py`` (a block whose
parameters kill or stall the worker process that loads it, only in worker processes and only
while RATTLE_TEST_WORKER_HAZARDS=1): every run is the small two-gear model of 0.02 s, so
numba compiles it at most once."""
import glob
import os
from pathlib import Path
import signal
import subprocess
import sys
import textwrap
import time

import h5py
import numpy as np
import pytest
from pair_model import pair_model

from rattle.cli import main
from rattle.studies import sweep
from rattle.core.errors import ModelError
from rattle.studies.sweep import load_study, load_summary, run_study

DATA = Path(__file__).parent.parent / "data"
HAZARDS = "RATTLE_TEST_WORKER_HAZARDS"

PAIR = pair_model("reliability_pair", DATA / "worker_hazards.py",
                  "  hazard: {type: worker_hazard, connect: {flange: idler}}\n")

# runs 0 and 1 finish at once, the others keep their worker busy for a minute (while
# RATTLE_TEST_WORKER_HAZARDS=1; without it every run takes milliseconds)
STALL = """\
name: stall
model: pair.yaml
vary: [hazard.stall]
design:
  type: list
  rows: [[0], [0], [60 s], [60 s], [60 s], [60 s]]
metrics: [mesh.impacts]
"""

# run 2 kills its worker; run 3 fails (the model's error: an idle gear without inertia, J =
# 0 within the parameter's bound, which the study checks before any run)
KILL = """\
name: kill
model: pair.yaml
vary: [hazard.die, idler.J]
design:
  type: list
  rows:
    - [0, 6.5e-4]
    - [0, 5.0e-4]
    - [1, 8.0e-4]
    - [0, 0.0]
    - [0, 7.0e-4]
    - [0, 7.5e-4]
metrics: [mesh.impacts]
"""


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("reliability")
    (d / "pair.yaml").write_text(PAIR)
    (d / "bad_model.yaml").write_text("rattle: 1\nblocks:\n  a: {type: inertia, J: -1}\n")
    (d / "a_folder").mkdir()
    return d


def study_file(folder, text, name="study.yaml"):
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


def descendants(pid):
    """Every process below ``pid`` (children, their children...), from /proc."""
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        for path in glob.glob(f"/proc/{p}/task/*/children"):
            try:
                with open(path) as f:
                    kids = [int(k) for k in f.read().split()]
            except OSError:
                continue
            for k in kids:
                if k not in out:
                    out.add(k)
                    todo.append(k)
    return out


def alive(pid):
    """The process exists and is not a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            state = f.read().rpartition(")")[2].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


def rows_in(part):
    try:
        with h5py.File(part, "r", locking=False) as f:
            return int(f.attrs["n_done"])
    except (OSError, KeyError):
        return 0  # not created yet, or caught between two writes


# ---------------------------------------------------------------------------------------
# 1. SIGTERM
# ---------------------------------------------------------------------------------------

def _sigterm(folder, tmp_path, extra, capsys):
    """Start a sweep, SIGTERM it once a run is in the archive; returns what happened."""
    study = study_file(folder, STALL, "stall.yaml")
    out = tmp_path / "stall.h5"
    part = tmp_path / "stall.h5.part"
    env = dict(os.environ, **{HAZARDS: "1"})
    proc = subprocess.Popen([sys.executable, "-m", "rattle", "sweep", str(study), "-o",
                             str(out), "--workers", "2", "--quiet", *extra], env=env,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    kids = set()
    second = None
    try:
        t_give_up = time.monotonic() + 60
        while rows_in(part) < 1 and proc.poll() is None and time.monotonic() < t_give_up:
            kids |= descendants(proc.pid)
            time.sleep(0.05)
        time.sleep(0.2)  # the stalled runs have reached their workers
        kids |= descendants(proc.pid)
        assert proc.poll() is None and rows_in(part) >= 1
        # 3. a second writer of the same archive is refused, naming the first
        capsys.readouterr()
        second = (main(["sweep", str(study), "-o", str(out), "--no-dask", "-q"]),
                  capsys.readouterr().err)
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        rc = proc.wait(timeout=30)
        t_exit = time.monotonic() - t0
        while any(alive(k) for k in kids) and time.monotonic() - t0 < 10:
            time.sleep(0.02)
        t_gone = time.monotonic() - t0
        survivors = sorted(k for k in kids if alive(k))
        print(f"SIGTERM {extra}: exit {rc} after {t_exit:.2f} s; its {len(kids)} child "
              f"processes gone after {t_gone:.2f} s")
        err = proc.stderr.read()
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        for k in kids:
            if alive(k):
                try:
                    os.kill(k, signal.SIGKILL)
                except OSError:
                    pass
    return dict(rc=rc, t_exit=t_exit, t_gone=t_gone, kids=kids, survivors=survivors,
                err=err, second=second, study=study, out=out, part=part, pid=proc.pid)


def _check_stopped_and_resumable(r, monkeypatch):
    assert r["rc"] == 143, r["err"]
    assert len(r["kids"]) >= 2  # the workers (and multiprocessing's resource tracker)
    assert r["survivors"] == [], f"still running after SIGTERM: {r['survivors']}"
    assert r["t_exit"] < 8 and r["t_gone"] < 10
    assert "SIGTERM" in r["err"] and "--resume" in r["err"] and "Traceback" not in r["err"]
    rc2, err2 = r["second"]
    assert rc2 == 2 and f"pid {r['pid']}" in err2 and "-o" in err2
    assert r["part"].exists() and not r["out"].exists()
    with h5py.File(r["part"], "r") as f:
        assert f.attrs["status"] == "interrupted" and not f.attrs["complete"]
    before = load_summary(r["part"])
    assert 1 <= len(before["run_id"]) < 6 and np.all(before["status"] == "ok")
    assert not Path(f"{r['out']}.lock").exists()
    monkeypatch.delenv(HAZARDS, raising=False)  # no more stalls: the rest runs at once
    res = run_study(load_study(r["study"]), r["out"], workers=2, use_dask=False,
                    resume=True)
    assert sorted(res.executed) == sorted(set(range(6)) - set(before["run_id"]))
    after = load_summary(r["out"])
    assert list(after["run_id"]) == list(range(6)) and np.all(after["status"] == "ok")


def test_sigterm_stops_the_process_pool_at_once_and_resume_completes(folder, tmp_path,
                                                                      capsys, monkeypatch):
    r = _sigterm(folder, tmp_path, ["--no-dask"], capsys)
    _check_stopped_and_resumable(r, monkeypatch)


def test_sigterm_stops_the_dask_cluster_at_once(folder, tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    r = _sigterm(folder, tmp_path, [], capsys)
    _check_stopped_and_resumable(r, monkeypatch)


def test_stop_signals_defer_then_raise():
    from rattle.studies.execution import Interrupted, StopSignals

    with StopSignals() as guard:
        with guard.defer():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.01)
            assert guard.stop and guard.stopped() == signal.SIGTERM
        with pytest.raises(Interrupted) as info:
            guard.check()
        assert info.value.signum == signal.SIGTERM
    with StopSignals():
        with pytest.raises(KeyboardInterrupt):  # outside defer(): at once
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1)
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL


# ---------------------------------------------------------------------------------------
# 2. a worker process that dies
# ---------------------------------------------------------------------------------------

def test_a_killed_pool_worker_loses_only_its_run_and_resume_retries_it(
        folder, tmp_path, capfd, monkeypatch):
    study = study_file(folder, KILL, "kill.yaml")
    out = tmp_path / "kill.h5"
    part = tmp_path / "kill.h5.part"
    monkeypatch.setenv(HAZARDS, "1")
    rc = main(["sweep", str(study), "-o", str(out), "--no-dask", "--workers", "2"])
    err = capfd.readouterr().err
    assert rc == 1 and "Traceback" not in err and "BrokenProcessPool" not in err
    assert "1 of 6 runs were lost" in err and "--resume" in err
    assert part.exists() and not out.exists()
    s = load_summary(part)
    assert list(s["run_id"]) == list(range(6))
    assert list(s["status"]) == ["ok", "ok", "lost", "failed", "ok", "ok"], list(s["error"])
    assert "worker process died" in s["error"][2] and "killed by SIG" in s["error"][2]
    assert "--resume" in s["error"][2] and "killed by SIGKILL" in err
    assert "body without inertia" in s["error"][3] and "idler" in s["error"][3]
    with h5py.File(part, "r") as f:
        assert f.attrs["status"] == "incomplete" and f.attrs["n_done"] == 5
    # --resume runs the lost run again, not the failed one (the model's own error)
    monkeypatch.delenv(HAZARDS)
    res = run_study(load_study(study), out, workers=1, use_dask=False, resume=True)
    assert res.executed == [2] and res.failed == 1 and res.lost == 0
    assert res.path == str(out) and not part.exists()
    after = load_summary(out)
    assert list(after["run_id"]) == list(range(6))
    assert list(after["status"]) == ["ok", "ok", "ok", "failed", "ok", "ok"]
    for i in (0, 1, 3, 4, 5):  # the other rows are kept as they were
        assert after["worker"][i] == s["worker"][i] and after["error"][i] == s["error"][i]
    assert after["mesh.impacts"][2] > 0 and after["error"][2] == ""


def test_a_killed_dask_worker_is_a_lost_run(folder, tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    import dask

    study = study_file(folder, KILL, "kill_dask.yaml")
    out = tmp_path / "kill.h5"
    monkeypatch.setenv(HAZARDS, "1")
    # KilledWorker at the first death (dask's default retries the task on 3 more workers)
    with dask.config.set({"distributed.scheduler.allowed-failures": 0,
                          "distributed.scheduler.worker-saturation": 1.0}):
        res = run_study(load_study(study), out, workers=2, use_dask=True)
    assert not res.interrupted and not res.stopped
    s = load_summary(res.path)
    status = list(s["status"])
    expect = ["ok", "ok", "lost", "failed", "ok", "ok"]
    assert status[2] == "lost" and "KilledWorker" in s["error"][2]
    # dask decides what else it lost with the killed worker (a result it held there, a
    # task it had sent there): such rows are lost too, never failed
    assert all(st in (want, "lost") for st, want in zip(status, expect)), status
    lost = [i for i, st in enumerate(status) if st == "lost"]
    assert res.lost == len(lost) and res.failed == status.count("failed")
    monkeypatch.delenv(HAZARDS)
    again = run_study(load_study(study), out, workers=1, use_dask=False, resume=True)
    assert sorted(again.executed) == lost and again.lost == 0 and again.path == str(out)
    assert list(load_summary(out)["status"]) == ["ok", "ok", "ok", "failed", "ok", "ok"]


def test_workers_that_keep_dying_stop_the_study_with_exit_1(folder, tmp_path, capfd,
                                                            monkeypatch):
    study = study_file(folder, """\
        name: deadly
        model: pair.yaml
        vary: [hazard.die]
        design: {type: list, rows: [[1], [1], [1], [0]]}
        metrics: [mesh.impacts]
        """, "deadly.yaml")
    out = tmp_path / "deadly.h5"
    monkeypatch.setenv(HAZARDS, "1")
    monkeypatch.setattr(sweep, "MAX_BREAKS", 1)
    rc = main(["sweep", str(study), "-o", str(out), "--no-dask", "--workers", "1", "-q"])
    err = capfd.readouterr().err
    assert rc == 1 and "Traceback" not in err
    assert "keep dying" in err and "--resume" in err
    s = load_summary(f"{out}.part")
    assert set(s["status"]) == {"lost"} and 1 <= len(s["run_id"]) < 4


# ---------------------------------------------------------------------------------------
# 3. the archive's name, -o, one writer
# ---------------------------------------------------------------------------------------

def test_default_archive_lands_in_the_working_directory(folder, tmp_path, monkeypatch):
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    study = study_file(folder, "name: ../../important\nmodel: pair.yaml\n"
                               "vary: {mesh.backlash: [0.1 mm]}\nmetrics: [mesh.impacts]\n",
                       "escape.yaml")
    (tmp_path / "important.h5").write_text("precious")
    monkeypatch.chdir(work)
    assert main(["sweep", str(study), "--no-dask", "--workers", "1", "-q"]) == 0
    assert (work / "important.h5").is_file()
    assert (tmp_path / "important.h5").read_text() == "precious"
    assert sorted(p.name for p in work.iterdir()) == ["important.h5"]


@pytest.mark.parametrize("what", ["missing folder", "a folder", "long name", "read-only"])
def test_bad_output_fails_at_once_with_exit_2(folder, tmp_path, what, capsys, monkeypatch):
    study = study_file(folder, "model: pair.yaml\nvary: {mesh.backlash: [0.1 mm]}\n",
                       "out.yaml")
    if what == "read-only":
        if os.geteuid() == 0:
            pytest.skip("root writes into read-only folders")
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        out = ro / "x.h5"
    else:
        out = {"missing folder": tmp_path / "nowhere" / "x.h5", "a folder": tmp_path,
               "long name": tmp_path / ("x" * 300 + ".h5")}[what]

    def never(*a, **k):
        raise AssertionError("the study was read or compiled before -o was checked")

    monkeypatch.setattr(sweep, "load_study", never)
    monkeypatch.setattr(sweep, "warm_up", never)
    assert main(["sweep", str(study), "-o", str(out), "--no-dask"]) == 2
    err = capsys.readouterr().err
    assert "-o" in err and "Traceback" not in err
    with pytest.raises(ModelError) as info:  # run_study checks it too
        run_study(load_study(study), out, use_dask=False)
    assert info.value.file == "-o"


# ---------------------------------------------------------------------------------------
# 4. studies too large to build
# ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("body, field, count", [
    ("vary:\n  mesh.backlash: {linspace: [0.05 mm, 0.1 mm], num: 100000}\n"
     "  mesh.c: {linspace: [100, 900], num: 100000}\n"
     "  idler.J: {linspace: [4e-4, 9e-4], num: 100000}\n", "vary", "1,000,000,000,000,000"),
    ("vary:\n  mesh.backlash: {linspace: [0.05 mm, 0.1 mm], num: 1000000000000}\n",
     "vary.mesh.backlash", "1,000,000,000,000"),
    ("design: {type: lhs, n: 1000000000000}\nvary: {mesh.backlash: [0.05 mm, 0.1 mm]}\n",
     "design.n", "1,000,000,000,000"),
    ("vary: {mesh.backlash: [0.05 mm, 0.1 mm]}\nensemble:\n  size: 100000\n"
     "  perturb: {path: initial.idler.theta, scale: 1e-9 rad}\n", "ensemble.size",
     "200,000"),
    ("vary: [mesh.backlash]\ndesign: {type: list, rows: [[0.05 mm], [0.1 mm]]}\n"
     "ensemble:\n  size: 60000\n  perturb: {path: initial.idler.theta, scale: 1e-9}\n",
     "ensemble.size", "120,000"),
])
def test_a_study_too_large_is_refused_before_it_is_built(folder, body, field, count,
                                                         capsys):
    path = study_file(folder, "model: pair.yaml\n" + body, "huge.yaml")
    t0 = time.perf_counter()
    with pytest.raises(ModelError) as info:
        load_study(path)
    assert time.perf_counter() - t0 < 5  # nothing of its size was built
    err = info.value
    assert err.file == str(path) and err.field == field and err.line is not None
    assert count in err.message and "--max-runs" in err.message and "100,000" in err.message
    assert main(["sweep", str(path), "-o", str(folder / "huge.h5"), "--no-dask"]) == 2
    assert field in capsys.readouterr().err


def test_max_runs_sets_the_limit(folder, capsys):
    path = study_file(folder, "model: pair.yaml\nvary: {mesh.backlash: "
                              "{linspace: [0.05 mm, 0.1 mm], num: 6}}\n", "six.yaml")
    assert load_study(path, max_runs=6).n_runs == 6
    with pytest.raises(ModelError, match="6 runs"):
        load_study(path, max_runs=5)
    assert load_study(path, max_runs=None).n_runs == 6
    assert main(["sweep", str(path), "-o", str(folder / "six.h5"), "--max-runs", "5"]) == 2
    assert "vary" in capsys.readouterr().err
    import argparse

    ap = argparse.ArgumentParser()
    sweep.add_parser(ap.add_subparsers())
    assert ap.parse_args(["sweep", "s.yaml", "--max-runs", "1e6"]).max_runs == 1_000_000
    assert ap.parse_args(["sweep", "s.yaml"]).max_runs is None
    for bad in ("0", "-3", "2.5", "many", "inf", "nan", "1e300"):
        with pytest.raises(SystemExit):
            ap.parse_args(["sweep", "s.yaml", "--max-runs", bad])


# ---------------------------------------------------------------------------------------
# 5. hostile study files: exit 2, file, line and field, never a traceback
# ---------------------------------------------------------------------------------------

M = "model: pair.yaml\n"
HOSTILE = [
    ("vary a number", M + "vary: 5\n", "vary"),
    ("vary a text", M + "vary: mesh.backlash\n", "vary"),
    ("vary value null", M + "vary: {mesh.backlash: null}\n", "vary.mesh.backlash"),
    ("vary empty list", M + "vary: {mesh.backlash: []}\n", "vary.mesh.backlash"),
    ("vary wrong unit", M + "vary: {mesh.backlash: [0.1 kg]}\n", "vary.mesh.backlash"),
    ("vary unit squared", M + "vary: {mesh.backlash: ['0.1 mm mm']}\n",
     "vary.mesh.backlash"),
    ("vary a boolean", M + "vary: {mesh.backlash: [true]}\n", "vary.mesh.backlash"),
    ("vary a mapping", M + "vary: {mesh.backlash: {a: 1}}\n", "vary.mesh.backlash"),
    ("linspace to inf", M + "vary: {mesh.backlash: {linspace: [0, .inf], num: 3}}\n",
     "vary.mesh.backlash"),
    ("vary unknown path", M + "vary: {a.b.c.d: [1]}\n", "vary.a.b.c.d"),
    ("vary a reserved name", M + "vary: {status: [1]}\n", "vary.status"),
    ("unknown design", M + "design: sobl\nvary: {mesh.backlash: [0.1 mm]}\n",
     "design.type"),
    ("design a list", M + "design: [grid]\nvary: {mesh.backlash: [0.1 mm]}\n", "design"),
    ("design type a list", M + "design: {type: [lhs]}\nvary: {mesh.c: [1, 2]}\n",
     "design.type"),
    ("lhs n a float", M + "design: {type: lhs, n: 1e12}\nvary: {mesh.c: [1, 2]}\n",
     "design.n"),
    ("lhs n huge", M + "design: {type: lhs, n: 1000000000000}\nvary: {mesh.c: [1, 2]}\n",
     "design.n"),
    ("lhs range nan", M + "design: {type: lhs, n: 3}\nvary: {mesh.c: [.nan, 1]}\n",
     "vary.mesh.c"),
    ("list rows not a list", M + "vary: [mesh.c]\ndesign: {type: list, rows: 5}\n",
     "design.rows"),
    ("list vary a text", M + "vary: mesh.c\ndesign: {type: list, rows: [[1]]}\n", "vary"),
    ("list row too long", M + "vary: [mesh.c]\ndesign: {type: list, rows: [[1, 2]]}\n",
     "design.rows[0]"),
    ("negative ensemble", M + "ensemble: {size: -3, perturb: {path: initial.idler.theta, "
                              "scale: 1e-9}}\n", "ensemble.size"),
    ("ensemble a list", M + "ensemble: [3]\n", "ensemble"),
    ("huge ensemble", M + "ensemble: {size: 1000000000000, perturb: {path: "
                          "initial.idler.theta, scale: 1e-9}}\n", "ensemble.size"),
    ("perturb unknown", M + "ensemble: {size: 2, perturb: {path: idler.nope, scale: 1}}\n",
     "ensemble.perturb.path"),
    ("model missing", "model: nothere.yaml\n", "model"),
    ("model a folder", "model: a_folder\n", "model"),
    ("model a list", "model: [pair.yaml]\n", "model"),
    ("model with an error", "model: bad_model.yaml\n", "blocks.a.J"),
    ("non-string key", M + "vary:\n  ? [a, b]\n  : 1\n", "vary"),
    ("non-string row key", M + "design: {type: list, rows: [{[a]: 1}]}\n", "design.rows"),
    ("name a list", M + "name: [a, b]\n", "name"),
    ("t_end a word", M + "t_end: soon\n", "t_end"),
    ("t_end negative", M + "t_end: -1 s\n", "t_end"),
    ("set a number", M + "set: 5\n", "set"),
    ("set bad value", M + "set: {mesh.backlash: [1, 2]}\n", "set.mesh.backlash"),
    ("metrics a number", M + "metrics: 5\n", "metrics"),
    ("save_series a word", M + "save_series: maybe\n", "save_series"),
    ("unknown key", M + "varry: {mesh.c: [1]}\n", "varry"),
    ("format version", "rattle_study: [1]\n" + M, "rattle_study"),
    ("empty file", "", None),
    ("a scalar", "42\n", None),
    ("a tab", M + "\tvary: 1\n", None),
]


@pytest.mark.parametrize("text, field", [h[1:] for h in HOSTILE],
                         ids=[h[0] for h in HOSTILE])
def test_hostile_study_file_is_bad_input(folder, text, field, capsys):
    path = study_file(folder, text, "hostile.yaml")
    out = folder / "hostile_out.h5"
    rc = main(["sweep", str(path), "-o", str(out), "--no-dask", "--workers", "1", "-q"])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err and err.startswith("rattle: error: ")
    assert f"{path}:" in err  # the study file, with a line
    if field is not None:
        assert f": {field}: " in err
    assert not out.exists() and not Path(f"{out}.part").exists()


@pytest.mark.parametrize("what", ["missing", "a folder", "binary"])
def test_unreadable_study_file_is_bad_input(folder, what, capsys):
    path = {"missing": folder / "no_such_study.yaml", "a folder": folder / "a_folder",
            "binary": folder / "binary.yaml"}[what]
    if what == "binary":
        path.write_bytes(b"\x00\xff\xfe" * 100)
    rc = main(["sweep", str(path), "-o", str(folder / "unread.h5"), "--no-dask"])
    err = capsys.readouterr().err
    assert rc == 2 and str(path) in err and "Traceback" not in err
