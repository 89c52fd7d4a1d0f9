"""Every argument in the unit of what it means, bounded (issue 21, item 3): counts with a
limit, speeds in the kind of the body they set, report -o checked first, options that do
not apply refused, a gear outside the box, rtol, a model without a DOF, the crank engine's
burn, study values against the model's bounds, each error on the --set that set it."""
import signal
import textwrap

import pytest

from rattle.cli import main

CAR = """\
rattle: 1
name: car
blocks:
  car: {type: mass, m: 1200 kg}
  push: {type: force_source, force: 100 N, connect: {body: car}}
initial:
  steady: {body: car, omega: 10 m/s}
scenario: {t_end: 0.05 s, sample_rate: 1 kHz}
"""


def _write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return str(path)


def _refused(capsys, argv, *words):
    """``rattle ARGV`` is exit 2 with each of ``words`` in the message, no traceback."""
    assert main(argv) == 2, argv
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    for w in words:
        assert w in err, (argv, w, err)
    return err


BIG = ["inf", "nan", "1e300", "1e12", "-1", "0", "2.5", "many"]


@pytest.mark.parametrize("bad", BIG)
@pytest.mark.parametrize("argv, option", [
    (["response", "reference", "--orders", "2", "--speed", "1000rpm..2000rpm", "--points"],
     "--points"),
    (["campbell", "reference", "--speed", "1000rpm..2000rpm", "--points"], "--points"),
    (["sweep", "models/seed_backlash.yaml", "--max-runs"], "--max-runs"),
    (["sweep", "models/seed_backlash.yaml", "--workers"], "--workers"),
    (["run", "reference", "--max-samples"], "--max-samples"),
    (["validate", "reference", "--max-samples"], "--max-samples"),
])
def test_every_count_has_a_limit_and_a_clear_message(capsys, argv, option, bad):
    """Before: --points 1e8 a MemoryError, --max-runs inf an OverflowError (tracebacks)."""
    if option == "--max-samples" and bad == "1e12":
        bad = "1e13"  # 1e12 samples is the limit itself
    _refused(capsys, [*argv, bad], option, "whole number")


def test_counts_within_their_limits_are_read(tmp_path):
    from rattle.cli import build_parser

    ap = build_parser()
    assert ap.parse_args(["campbell", "m", "--speed", "0..1", "--points", "1e4"]).points == 10_000
    assert ap.parse_args(["response", "m", "--orders", "2", "--speed", "1..2"]).points == 100
    assert ap.parse_args(["sweep", "s.yaml", "--max-runs", "1e7"]).max_runs == 10_000_000
    assert ap.parse_args(["run", "--max-samples", "2e8"]).max_samples == 200_000_000


def test_at_is_a_speed_of_the_steady_body_kind(tmp_path, capsys):
    """Before: --at 2000rpm on a model whose steady body is the car linearised it at
    209 m/s, and --at 36km/h was refused."""
    car = _write(tmp_path, "car.yaml", CAR)
    _refused(capsys, ["modes", car, "--at", "2000rpm"], "--at", "translational body 'car'",
             "km/h or m/s")
    assert main(["modes", car, "--at", "36km/h"]) == 0
    out = capsys.readouterr().out
    assert "car at 10 m/s (36.0 km/h)" in out
    assert main(["modes", car, "--at", "5"]) == 0  # a bare number: m/s
    assert "car at 5 m/s (18.0 km/h)" in capsys.readouterr().out
    _refused(capsys, ["modes", "reference", "--at", "36km/h"], "--at",
             "rotational body 'flywheel'", "rpm or rad/s")


def test_speed_ranges_are_speeds_of_the_body_they_set(tmp_path, capsys):
    car = _write(tmp_path, "car.yaml", CAR)
    _refused(capsys, ["response", "reference", "--orders", "2", "--speed", "10km/h..50km/h"],
             "--speed", "rotational body 'flywheel'")
    _refused(capsys, ["campbell", "reference", "--speed", "10km/h..50km/h"], "--speed",
             "rotational body 'flywheel'")
    # a Campbell diagram's order lines count per revolution: a translational steady body
    # is refused on initial.steady.body, whatever the speeds
    _refused(capsys, ["campbell", car, "--speed", "10km/h..50km/h"], "initial.steady.body",
             "per revolution")


def test_report_output_folder_is_checked_before_any_work(tmp_path, capsys):
    """Before: -o onto an existing file was a FileExistsError traceback."""
    import h5py

    result = tmp_path / "r.h5"
    with h5py.File(result, "w") as f:  # checked before the file is even read
        f.attrs["format"] = "rattle-result/3"
    afile = tmp_path / "taken"
    afile.write_text("keep me")
    _refused(capsys, ["report", str(result), "-o", str(afile)], "-o", "not a folder")
    assert afile.read_text() == "keep me"
    _refused(capsys, ["report", str(result), "-o", str(afile / "sub")], "-o")
    _refused(capsys, ["report", str(tmp_path / "missing.h5"), "-o", str(afile)], "not found")


def test_report_options_that_do_not_apply_to_a_study_archive(tmp_path, capsys):
    import h5py

    archive = tmp_path / "study.h5"
    with h5py.File(archive, "w") as f:
        f.attrs["format"] = "rattle-study/1"
    for option, value in (("--window", "0.05"), ("--per-revolution", "flywheel"),
                          ("--engine", "flywheel"), ("--impact-energy", "1e-6 J")):
        _refused(capsys, ["report", str(archive), option, value], option, "study archive")
    assert not (tmp_path / "study_report").exists()


def test_report_of_a_vehicle_only_or_a_sampleless_result_is_bad_input(tmp_path, capsys):
    """Before: a vehicle-only result blamed an --engine nobody gave; a result with fewer
    than two samples exited 1."""
    pytest.importorskip("matplotlib")
    car = _write(tmp_path, "car.yaml", CAR)
    out = tmp_path / "car.h5"
    assert main(["run", car, "-o", str(out), "-q"]) == 0
    err = _refused(capsys, ["report", str(out)], str(out), "no rotational body")
    assert "--engine" not in err
    assert not (tmp_path / "car_report").exists()
    one = tmp_path / "one.h5"
    assert main(["run", car, "-o", str(one), "-q", "--t-end", "0.5 ms"]) == 0
    _refused(capsys, ["report", str(one)], str(one), "fewer than two samples")


def test_a_gear_outside_the_box_is_refused_with_the_gears_it_has(tmp_path, capsys):
    """Before: --set gear=7 on the five-speed reference ran in neutral."""
    _refused(capsys, ["validate", "reference", "--set", "gear=7"], "--set gear=7",
             "parameters.gear", "gear_numbers are 1, 2, 3, 4, 5", "0 selects none")
    from rattle.models import builtin

    text = builtin("reference").read_text()
    assert "  gear: 1 " in text
    path = _write(tmp_path, "g8.yaml", text.replace("  gear: 1 ", "  gear: 8 "))
    line = next(i for i, ln in enumerate(text.splitlines(), 1) if ln.startswith("  gear: 1 "))
    _refused(capsys, ["validate", path], f"g8.yaml:{line}: parameters.gear: 8 selects no")
    for gear in ("0", "5"):
        assert main(["validate", "reference", "--set", f"gear={gear}"]) == 0


def test_rtol_is_within_0_and_0_1(tmp_path, capsys):
    _refused(capsys, ["validate", "reference", "--set", "solver.rtol=1"], "solver.rtol",
             "<= 0.1", "--set solver.rtol=1")
    _refused(capsys, ["validate", "reference", "--set", "solver.rtol=0"], "solver.rtol", "> 0")
    car = _write(tmp_path, "car.yaml", CAR + "solver: {rtol: 0.5}\n")
    _refused(capsys, ["validate", car], "car.yaml:9: solver.rtol", "<= 0.1")
    assert main(["validate", "reference", "--set", "solver.rtol=0.1"]) == 0


@pytest.mark.parametrize("blocks", [
    "  g: {type: ground}\n",
    "  g: {type: ground}\n  w: {type: inertia, J: 0.1}\n"
    "  fix: {type: rigid, connect: {a: g, b: w}}\n",
])
def test_a_model_without_a_degree_of_freedom_is_refused(tmp_path, capsys, blocks):
    path = _write(tmp_path, "still.yaml", "rattle: 1\nblocks:\n" + blocks)
    for command in ("validate", "run"):
        _refused(capsys, [command, path, "-o", str(tmp_path / "x.h5")] if command == "run"
                 else [command, path], "still.yaml:3: blocks.g", "no degree of freedom")
    assert not list(tmp_path.glob("x.h5*"))


def test_the_crank_engine_burn_lies_between_ivc_and_evo(capsys):
    """Before: a burn_start after EVO was blamed on imep (and its --set not named), and
    burn_duration: 1000 deg was accepted (206 kJ of heat per cycle)."""
    _refused(capsys, ["validate", "reference_crank", "--set", "engine.burn_start=200deg"],
             "blocks.engine.burn_start", "--set engine.burn_start=200deg")
    err = _refused(capsys, ["validate", "reference_crank", "--set",
                            "engine.burn_start=170deg"],
                   "blocks.engine.burn_duration", "after the exhaust opens",
                   "--set engine.burn_start=170deg")
    assert "imep" not in err
    _refused(capsys, ["validate", "reference_crank", "--set", "engine.burn_duration=1000deg"],
             "blocks.engine.burn_duration", "--set engine.burn_duration=1000deg")
    assert main(["validate", "reference_crank", "--set", "engine.burn_start=-180deg",
                 "--set", "engine.burn_duration=360deg"]) == 0


STUDY = """\
rattle_study: 1
model: {model}
t_end: 0.01 s
vary:
  {vary}
"""


@pytest.mark.parametrize("model, vary, words", [
    ("demo", "idler.J: {linspace: [-0.1 kg m^2, 0.1 kg m^2], num: 4}",
     ["vary.idler.J", "-0.1", "its lowest value", ">= 0"]),
    ("reference", "gear: [1, 2, 7]", ["vary.gear", "its highest value",
                                      "gear_numbers are 1, 2, 3, 4, 5"]),
    ("reference", "solver.rtol: [1e-7, 1e-6, 0.5]", ["vary.solver.rtol", "<= 0.1"]),
])
def test_study_values_are_checked_against_the_bounds_before_any_run(tmp_path, capsys, model,
                                                                     vary, words):
    """Before: a range of J from -0.1 started, and half its runs failed."""
    study = _write(tmp_path, "s.yaml", STUDY.format(model=model, vary=vary))
    out = tmp_path / "a.h5"
    _refused(capsys, ["sweep", study, "-o", str(out), "--no-dask"], "s.yaml:5:", *words,
             "no run was started")
    assert not list(tmp_path.glob("a.h5*"))


HELD = r"""
import multiprocessing as mp, os, signal, sys, threading, time

from rattle.studies.execution import StopSignals, _sigint_held


def blocked(pid, tid=None):
    path = f"/proc/{pid}/task/{tid}/status" if tid else f"/proc/{pid}/status"
    mask = next(ln for ln in open(path) if ln.startswith("SigBlk"))
    return bool(int(mask.split()[1], 16) & (1 << (signal.SIGINT - 1)))


def sleep():
    time.sleep(30)


if __name__ == "__main__":
    with StopSignals() as guard, guard.defer():
        with _sigint_held():
            seen = {}
            t = threading.Thread(target=lambda: seen.update(tid=threading.get_native_id()))
            t.start()
            t.join()
            proc = mp.get_context("spawn").Process(target=sleep)
            proc.start()
            os.kill(os.getpid(), signal.SIGINT)
            assert not guard.stop, "not held"
            child_blocked = blocked(proc.pid)
            proc.terminate()
            proc.join()
        assert guard.stop and guard.signum == signal.SIGINT, "not delivered after the start"
    assert child_blocked, "the worker process would see Ctrl-C"
    assert not blocked(os.getpid(), threading.get_native_id()), "still blocked"
    print("ok")
"""


def test_sigint_while_the_workers_start_is_held_not_lost(tmp_path):
    """Before: SIGINT was ignored (SIG_IGN) while the dask cluster started, so a Ctrl-C in
    that second was lost and the whole study ran. Now it is blocked: pending, it reaches
    the study's handler when the start is over, and the threads and processes started
    meanwhile inherit it blocked (the workers never see Ctrl-C). In a fresh interpreter,
    as the command line runs it: a process-directed signal goes to any thread that does
    not block it, and the test process has threads other tests started."""
    import os
    import subprocess
    import sys

    if not os.path.exists(f"/proc/{os.getpid()}/status"):
        pytest.skip("needs /proc")
    script = tmp_path / "held.py"
    script.write_text(HELD)
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr


def test_a_cluster_start_that_a_stop_signal_broke_is_the_signal_not_a_failure(monkeypatch):
    """Before: SIGTERM to the process group while the cluster started killed its workers
    and the study ended with exit 1 "the dask cluster could not start"."""
    pytest.importorskip("distributed")
    import distributed

    from rattle.studies.execution import Interrupted, _DaskRunner

    def nanny_failed(*a, **k):
        raise RuntimeError("Nanny failed to start")

    monkeypatch.setattr(distributed, "LocalCluster", nanny_failed)
    with pytest.raises(Interrupted) as exc:
        _DaskRunner(2, None, {}, should_stop=lambda: signal.SIGTERM)
    assert exc.value.signum == signal.SIGTERM
    from rattle.core.errors import RattleError

    with pytest.raises(RattleError, match="could not start"):
        _DaskRunner(2, None, {}, should_stop=lambda: 0)


def test_workers_do_not_apply_to_an_existing_scheduler(tmp_path, capsys):
    pytest.importorskip("distributed")
    study = _write(tmp_path, "s.yaml", STUDY.format(model="demo",
                                                     vary="idler.J: [5e-4 kg m^2]"))
    _refused(capsys, ["sweep", study, "-o", str(tmp_path / "a.h5"), "--workers", "2",
                      "--scheduler", "tcp://127.0.0.1:1"], "--workers", "--scheduler")
    assert not list(tmp_path.glob("a.h5*"))


def test_sigterm_stops_a_run_as_ctrl_c_does_and_keeps_its_samples(tmp_path):
    """Before: SIGTERM killed `rattle run` at once, without a word (the .part was kept by
    the writer's chunks, but nobody said so). Now: exit 143 and where the samples are."""
    import os
    import subprocess
    import sys
    import time

    import rattle

    out = tmp_path / "long.h5"
    part = tmp_path / "long.h5.part"
    proc = subprocess.Popen([sys.executable, "-m", "rattle", "run", "demo", "-o", str(out),
                             "--t-end", "200", "-q"], stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while not part.exists() and proc.poll() is None and time.monotonic() - t0 < 120:
        time.sleep(0.05)
    time.sleep(0.3)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert "stopped by SIGTERM" in err and str(part) in err and "Traceback" not in err
    r = rattle.load(part)
    assert r.time.size > 0 and r.attrs["status"].startswith("interrupted")
    assert not out.exists() and not os.path.exists(f"{out}.lock")
