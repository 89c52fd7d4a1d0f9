"""Parameter studies (rattle.studies.sweep): designs, the dask and process-pool executors, the
archive, failed runs and --resume. Every run uses ONE small topology (two gears, 0.02 s), so
numba compiles it at most once and every worker loads it from the on-disk cache."""
import argparse
import itertools
import os
import sys
import textwrap

import h5py
import numpy as np
import pytest
from pair_model import pair_model

from rattle.core.errors import ModelError
from rattle.core.model import load_model
from rattle.core.run import simulate
from rattle.core.units import to_si
from rattle.studies import sweep
from rattle.studies.sweep import lhs_design, load_study, load_summary, run_study

PAIR = pair_model("sweep_pair")

# three valid rows and one with a negative inertia (bad input of that run only)
EXEC = """\
name: exec
model: pair.yaml
t_end: 0.02 s
vary: [mesh.backlash, idler.J]
design:
  type: list
  rows:
    - [0.06 mm, 6.5e-4 kg m^2]
    - [0.1 mm, 5.0e-4]
    - [0.14 mm, 8.0e-4 kg m^2]
    - [0.1 mm, 0.0]
"""
EXEC_BACKLASH = [6e-5, 1e-4, 1.4e-4, 1e-4]
EXEC_J = [6.5e-4, 5e-4, 8e-4, 0.0]  # J = 0: within its bound, a body without inertia

RESUME = """\
name: resume
model: pair.yaml
vary:
  mesh.backlash: [0.08 mm, 0.1 mm, 0.12 mm]
ensemble: {size: 2, seed: 5, perturb: {path: initial.idler.theta, scale: 1e-9 rad}}
metrics: [mesh.*, final.*]
save_series: true
"""


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    (d / "pair.yaml").write_text(PAIR)
    return d


def study_file(folder, text, name="study.yaml"):
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


def same(a, b):
    """Equal values, NaN equal to NaN (numbers) or plain equality (text)."""
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype.kind in "fc":
        return np.array_equal(a, b, equal_nan=True)
    return np.array_equal(a, b)


def metric_columns(summary):
    return sorted(k for k in summary if k.startswith(("mesh.", "final.")))


@pytest.fixture(scope="module")
def dask_run(folder):
    pytest.importorskip("distributed")
    path = study_file(folder, EXEC, "exec.yaml")
    out = folder / "exec_dask.h5"
    outcome = run_study(load_study(path), out, workers=2, use_dask=True)
    return outcome, load_summary(out), out


@pytest.fixture(scope="module")
def pool_run(folder):
    """The same study through the command-line entry point, on the process pool."""
    path = study_file(folder, EXEC, "exec.yaml")
    out = folder / "exec_pool.h5"
    ap = argparse.ArgumentParser()
    sweep.add_parser(ap.add_subparsers())
    args = ap.parse_args(["sweep", str(path), "-o", str(out), "--no-dask", "--workers", "2",
                          "--quiet"])
    rc = args.func(args)
    return rc, load_summary(out), out


def test_dask_cluster_summary_has_one_row_per_run_matching_the_design(dask_run, folder):
    outcome, s, out = dask_run
    assert "dask LocalCluster" in outcome.runner and "2 worker" in outcome.runner
    assert sorted(outcome.executed) == [0, 1, 2, 3] and not outcome.interrupted
    assert list(s["run_id"]) == [0, 1, 2, 3] and list(s["point"]) == [0, 1, 2, 3]
    assert list(s["member"]) == [0, 0, 0, 0]
    assert np.allclose(s["mesh.backlash"], EXEC_BACKLASH, rtol=1e-12, atol=0)  # SI, from mm
    assert np.array_equal(s["idler.J"], EXEC_J)
    assert s.units["mesh.backlash"] == "m" and s.units["idler.J"] == "kg m^2"
    assert s.units["mesh.impacts"] == "1" and s.units["mesh.v_impact_max"] == "m/s"
    assert s.units["final.idler.omega"] == "rad/s"
    ok = s["status"] == "ok"
    assert np.all(s["wall_time"][ok] > s["solve_time"][ok]) and np.all(s["solve_time"][ok] > 0)
    # compiled once in the client: every worker loaded the machine code from the cache
    assert list(s["cache"]) == ["hit", "hit", "hit", ""]
    with h5py.File(out) as f:
        assert f.attrs["complete"] and f.attrs["status"] == "complete"
        assert f.attrs["n_runs"] == 4 and f.attrs["n_done"] == 4
        assert f["study/yaml"][()].decode() == EXEC
        assert f["study/model_yaml"][()].decode() == PAIR
        assert list(f["study/model_yaml"].attrs["overrides"]) == ["scenario.t_end=0.02"]
        assert np.array_equal(f["study/points/idler.J"][()], EXEC_J)
    assert not (folder / "exec_dask.h5.part").exists()
    # the row of run 2 holds exactly what an in-process run of its parameters gives
    model = load_model(folder / "pair.yaml", overrides=[
        "scenario.t_end=0.02", "mesh.backlash=0.14 mm", "idler.J=8e-4"])
    expect = sweep.run_metrics(simulate(model))
    assert expect["mesh.impacts"] > 0
    assert {k: s[k][2] for k in expect} == expect


def test_a_failing_run_is_recorded_and_the_others_succeed(dask_run, pool_run):
    for s in (dask_run[1], pool_run[1]):
        assert list(s["status"]) == ["ok", "ok", "ok", "failed"]
        assert "body without inertia" in s["error"][3] and "idler" in s["error"][3]
        assert list(s["error"][:3]) == ["", "", ""]
        assert np.isnan(s["mesh.impacts"][3]) and s["steps"][3] == -1
        assert np.all(np.isfinite(s["mesh.impacts"][:3])) and np.all(s["steps"][:3] > 0)
    assert pool_run[0] == 1  # some runs failed: exit code 1, the archive is complete
    with h5py.File(pool_run[2]) as f:
        assert f.attrs["complete"]


def test_process_pool_gives_the_same_metrics_as_dask(dask_run, pool_run):
    """The same inputs run the same cached machine code: every metric is bitwise equal,
    the impact counts and the final speeds included (not only the statistics)."""
    d, p = dask_run[1], pool_run[1]
    assert metric_columns(d) == metric_columns(p) and len(metric_columns(d)) > 10
    for k in metric_columns(d) + ["steps", "mesh.backlash", "idler.J"]:
        assert np.array_equal(d[k], p[k], equal_nan=True), k
    for s in (d, p):  # the runs ran in worker processes, not in this (client) process
        assert os.getpid() not in set(s["worker"]) and np.all(s["worker_rss"][:3] > 2 ** 20)


def test_grid_is_the_full_factorial(folder):
    s = load_study(study_file(folder, """\
        model: pair.yaml
        vary:
          mesh.backlash: [0.06 mm, 0.1 mm, 0.14 mm]
          idler.J: {linspace: [4e-4 kg m^2, 8e-4 kg m^2], num: 3}
          drag.torque: -0.08 N m
        """))
    b = [to_si(v, "m") for v in ("0.06 mm", "0.1 mm", "0.14 mm")]
    J = [float(v) for v in np.linspace(4e-4, 8e-4, 3)]
    assert s.design == "grid" and s.n_points == 9 == s.n_runs
    assert s.points == list(itertools.product(b, J, [-0.08]))  # the last varies fastest
    assert len(set(s.points)) == 9
    runs = s.runs()
    assert [r.run_id for r in runs] == list(range(9))
    assert runs[4].overrides[-3:] == [f"mesh.backlash={b[1]!r}", f"idler.J={J[1]!r}",
                                      "drag.torque=-0.08"]


def test_latin_hypercube_strata_ranges_and_seed(folder):
    text = """\
        model: pair.yaml
        design: {type: lhs, n: 12, seed: SEED}
        vary:
          mesh.backlash: [0.06 mm, 0.12 mm]
          idler.J: [4e-4, 9e-4]
          mesh.c: [300 N s/m, 900 N s/m]
        """
    s = load_study(study_file(folder, text.replace("SEED", "3")))
    pts = np.array(s.points)
    assert pts.shape == (12, 3)
    lo = np.array([6e-5, 4e-4, 300.0])
    hi = np.array([1.2e-4, 9e-4, 900.0])
    assert np.all(pts >= lo) and np.all(pts <= hi)
    strata = np.floor((pts - lo) / (hi - lo) * 12).astype(int)
    for j in range(3):  # each of the 12 strata of every dimension exactly once
        assert sorted(strata[:, j]) == list(range(12))
    again = load_study(study_file(folder, text.replace("SEED", "3")))
    other = load_study(study_file(folder, text.replace("SEED", "4")))
    assert again.points == s.points and other.points != s.points
    assert np.array_equal(lhs_design([(0, 1)], 5, 0), lhs_design([(0, 1)], 5, 0))
    assert np.allclose(np.sort(np.floor(lhs_design([(0, 1)] * 2, 50, 1) * 50), axis=0),
                       np.arange(50)[:, None])


def test_ensemble_members_get_seeded_perturbations(folder):
    s = load_study(study_file(folder, RESUME))
    runs = s.runs()
    assert s.n_points == 3 and s.ensemble.size == 2 and len(runs) == 6
    assert [(r.point, r.member) for r in runs] == [(i // 2, i % 2) for i in range(6)]
    d = np.array([r.perturbation for r in runs])
    assert np.all(np.abs(d) <= 1e-9) and np.all(d != 0) and len(set(d)) == 6
    assert [r.perturbation for r in load_study(study_file(folder, RESUME)).runs()] == list(d)
    model = load_model(folder / "pair.yaml", overrides=runs[3].overrides)
    assert model.initial["idler"]["theta"] == runs[3].perturbation  # base angle 0
    assert model.blocks["mesh"].values["backlash"] == pytest.approx(1e-4)
    # nothing varied: an ensemble of the base model alone
    alone = load_study(study_file(folder, "model: pair.yaml\nensemble: {size: 4, perturb: "
                                          "{path: initial.idler.theta, scale: 1e-9}}\n"))
    assert alone.n_points == 1 and alone.n_runs == 4 and alone.params == []


@pytest.mark.parametrize("text, line, field, words", [
    ("model: pair.yaml\nvarry: {mesh.backlash: [1e-4]}\n", 2, "varry", ["'vary'"]),
    ("model: pair.yaml\nvary:\n  mesh.backlsh: [1e-4]\n", 3, "vary.mesh.backlsh",
     ["backlash"]),
    ("model: pair.yaml\nvary:\n  mesh.backlash: [0.1 mm, 0.06 kg]\n", 3,
     "vary.mesh.backlash", ["unit mismatch"]),
    ("model: pair.yaml\ndesign: {type: lhs, n: 4}\nvary:\n  idler.J: [9e-4, 4e-4]\n", 4,
     "vary.idler.J", ["empty range"]),
    ("model: pair.yaml\ndesign: {type: lhs, n: 0}\nvary: {idler.J: [4e-4, 9e-4]}\n", 2,
     "design.n", ["n"]),
    ("model: pair.yaml\ndesign: gird\nvary: {idler.J: [4e-4]}\n", 2, "design.type",
     ["'grid'"]),
    ("model: nosuch.yaml\nvary: {idler.J: [4e-4]}\n", 1, "model", ["not found", "demo"]),
    ("model: pair.yaml\nset:\n  scenario.t_end: 0.02\n  idler.J: -1\nvary: {mesh.c: [1]}\n",
     4, "set.idler.J", [">= 0"]),
    ("model: pair.yaml\nvary: {idler.J: [4e-4]}\nensemble: {size: 3}\n", 3,
     "ensemble.perturb", ["perturb"]),
    ("model: pair.yaml\nvary: [idler.J]\ndesign:\n  type: list\n  rows:\n    - [4e-4, 1]\n",
     6, "design.rows[0]", ["1 values"]),
])
def test_bad_study_input_names_file_line_and_field(folder, text, line, field, words):
    path = study_file(folder, text, "bad.yaml")
    with pytest.raises(ModelError) as info:
        load_study(path)
    err = info.value
    assert err.file == str(path) and err.line == line and err.field == field
    for w in words:
        assert w in err.message


def test_unknown_metric_pattern_is_bad_input(folder):
    path = study_file(folder, "model: pair.yaml\nvary: {idler.J: [4e-4]}\n"
                              "metrics: [mesh.impact]\n", "badmetric.yaml")
    with pytest.raises(ModelError) as info:
        run_study(load_study(path), folder / "never.h5", use_dask=False, workers=1)
    assert info.value.line == 3 and "mesh.impacts" in info.value.message
    assert not (folder / "never.h5.part").exists()


def test_resume_runs_only_the_missing_runs_and_keeps_the_finished_rows(folder):
    path = study_file(folder, RESUME, "resume.yaml")
    out = folder / "resume.h5"
    part = folder / "resume.h5.part"
    first = run_study(load_study(path), out, workers=2, use_dask=False, stop_after=2)
    assert first.interrupted and first.path == str(part) and first.n_done == 2
    assert not out.exists()
    with h5py.File(part) as f:
        assert f.attrs["status"] == "interrupted" and not f.attrs["complete"]
    before = load_summary(part)
    done = set(before["run_id"])
    assert len(done) == 2
    # without --resume the interrupted study is protected
    with pytest.raises(ModelError, match="--resume"):
        run_study(load_study(path), out, use_dask=False)
    # what a process killed in the middle of writing leaves: a torn row (some columns one
    # longer) and the series group of a run that has no summary row
    missing = sorted(set(range(6)) - done)
    with h5py.File(part, "a") as f:
        for name in ("run_id", "status", "mesh.impacts"):
            ds = f["summary"][name]
            ds.resize((ds.shape[0] + 1,))
            ds[-1] = missing[0] if name == "run_id" else ("ok" if name == "status" else 7.0)
        f.create_group(f"runs/{missing[0]:04d}").create_dataset("time", data=[0.0])
    again = run_study(load_study(path), out, workers=2, use_dask=False, resume=True)
    assert sorted(again.executed) == missing and again.skipped == 2
    assert not again.interrupted and again.path == str(out) and not part.exists()
    after = load_summary(out)
    assert list(after["run_id"]) == list(range(6))
    for rid in done:  # finished rows unchanged: same worker pid, same wall time, same values
        i = list(before["run_id"]).index(rid)
        for k in before:
            assert same(before[k][i], after[k][rid]), k
    assert np.all(after["status"] == "ok")
    assert np.array_equal(after["perturbation"],
                          [r.perturbation for r in load_study(path).runs()])
    with h5py.File(out) as f:
        assert sorted(f["runs"]) == [f"{i:04d}" for i in range(6)]
        g = f[f"runs/{missing[0]:04d}"]
        assert g["time"].shape == (201,) and g.attrs["run_id"] == missing[0]
        assert g["signals/mesh/force"].shape == (201,)
        assert g["events/mesh/entry_time"].shape[0] == after["mesh.impacts"][missing[0]]
    # resuming a complete archive runs nothing; a changed study is refused
    assert run_study(load_study(path), out, use_dask=False, resume=True).executed == []
    with h5py.File(out) as f:
        assert f.attrs["status"] == "complete" and f.attrs["complete"]
    changed = study_file(folder, RESUME + "t_end: 0.01 s\n", "resume.yaml")
    with pytest.raises(ModelError, match="different study"):
        run_study(load_study(changed), out, use_dask=False, resume=True)


def test_parser_has_the_sweep_options(monkeypatch):
    ap = argparse.ArgumentParser()
    sweep.add_parser(ap.add_subparsers(dest="command"))
    a = ap.parse_args(["sweep", "s.yaml"])
    assert (a.study, a.output, a.workers, a.scheduler, a.resume, a.quiet, a.no_dask) == (
        "s.yaml", None, None, None, False, False, False)
    # the parser's command imports the sweep only when it runs, then calls cmd_sweep
    monkeypatch.setattr(sweep, "cmd_sweep", lambda args: ("ran", args.study))
    assert a.func(a) == ("ran", "s.yaml")
    a = ap.parse_args(["sweep", "s.yaml", "-o", "a.h5", "--workers", "3", "--scheduler",
                       "tcp://h:8786", "--resume", "--quiet", "--no-dask"])
    assert (a.output, a.workers, a.scheduler, a.resume, a.quiet, a.no_dask) == (
        "a.h5", 3, "tcp://h:8786", True, True, True)


def test_the_shipped_demo_study_reads():
    from rattle.models import builtin

    s = load_study(builtin("demo_sweep"))
    assert s.model_name == "demo" and s.n_points == 12 and s.n_runs == 36
    assert [p.path for p in s.params] == ["rattle2.backlash", "idler.J"]
    assert s.points[0] == pytest.approx((6e-5, 4e-4), rel=1e-12)
    assert s.ensemble.path == "initial.idler.theta" and s.ensemble.scale == 1e-9


def test_summary_as_a_pandas_frame(dask_run):
    pd = pytest.importorskip("pandas")
    df = load_summary(dask_run[2], frame=True)
    assert isinstance(df, pd.DataFrame) and len(df) == 4 and "mesh.impacts" in df


def test_resume_after_the_process_was_killed(folder):
    """SIGKILL the whole study (client and workers) while rows arrive; --resume runs the
    rest and keeps every row that had been written."""
    import signal
    import subprocess
    import time

    # runs long enough (5 s each) that the study is still going when it is killed
    path = study_file(folder, """\
        model: pair.yaml
        t_end: 5 s
        vary:
          mesh.backlash: {linspace: [0.06 mm, 0.14 mm], num: 60}
        metrics: [mesh.impacts, final.*]
        """, "killed.yaml")
    out = folder / "killed.h5"
    part = folder / "killed.h5.part"
    proc = subprocess.Popen([sys.executable, "-m", "rattle", "sweep", str(path), "-o",
                             str(out), "--no-dask", "--workers", "2", "--quiet"],
                            start_new_session=True)
    n = 0
    t_give_up = time.monotonic() + 60
    try:
        while n < 4 and time.monotonic() < t_give_up and proc.poll() is None:
            time.sleep(0.05)
            try:
                with h5py.File(part, "r", locking=False) as f:
                    n = int(f.attrs["n_done"])
            except (OSError, KeyError):
                pass  # not created yet, or caught between two writes
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert n >= 4 and part.exists() and not out.exists()
    before = load_summary(part)
    assert 4 <= len(before["run_id"]) < 60
    res = run_study(load_study(path), out, workers=2, use_dask=False, resume=True)
    after = load_summary(out)
    assert list(after["run_id"]) == list(range(60)) and np.all(after["status"] == "ok")
    assert sorted(res.executed) == sorted(set(range(60)) - set(before["run_id"]))
    for i, rid in enumerate(before["run_id"]):
        for k in before:
            assert same(before[k][i], after[k][rid]), k


def test_without_dask_a_process_pool_runs_the_study(folder, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    assert not sweep.have_dask()
    path = study_file(folder, "model: pair.yaml\nvary: {mesh.backlash: [0.08 mm, 0.1 mm]}\n",
                      "nodask.yaml")
    with pytest.raises(ModelError, match="not installed"):
        run_study(load_study(path), folder / "nodask.h5", use_dask=True)
    res = run_study(load_study(path), folder / "nodask.h5", workers=1)
    assert res.runner == "process pool, 1 worker" and sorted(res.executed) == [0, 1]
    assert list(load_summary(folder / "nodask.h5")["status"]) == ["ok", "ok"]


def test_metric_units_of_an_angular_backlash_pair():
    """A backlash block's clearance is an angle: its impact velocities are rad/s."""
    from conftest import run_text
    from rattle.studies.execution import metric_units

    res = run_text("""
    rattle: 1
    blocks:
      a: {type: inertia, J: 0.01}
      b: {type: inertia, J: 0.002}
      gap: {type: backlash, c: 1e4, d: 0.1, b: 0.01, connect: {a: a, b: b}}
      drive: {type: torque_source, torque: 1, connect: {flange: a}}
    scenario: {t_end: 0.05}
    """)
    units = metric_units(res)
    assert units["gap.v_impact_max"] == "rad/s" and units["gap.impact_rate"] == "1/s"
