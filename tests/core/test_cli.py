"""The other commands: blocks, graph, the built-in model."""
from pathlib import Path

import pytest

from rattle.cli import main


def test_blocks_list_and_doc(capsys):
    assert main(["blocks"]) == 0
    out = capsys.readouterr().out
    assert "gear_mesh" in out and "spring_damper" in out
    assert main(["blocks", "gear_mesh"]) == 0
    out = capsys.readouterr().out
    for word in ("backlash", "[m]", "base_radius_a", "law", "no_pull", "X = R_a theta_a"):
        assert word in out
    assert main(["blocks", "gear_mesj"]) == 2
    assert "gear_mesh" in capsys.readouterr().err


def test_graph_and_dot(tmp_path, capsys):
    from rattle.models import builtin

    dot = tmp_path / "g.dot"
    assert main(["graph", str(builtin("demo")), "--dot", str(dot)]) == 0
    out = capsys.readouterr().out
    assert "degrees of freedom" in out and "mesh1" in out
    text = dot.read_text()
    assert text.startswith("digraph rattle") and "rankdir=LR" in text
    # along the driveline, from the engine's flywheel to the car
    for edge in ('"flywheel" -> "clutch"', '"clutch" -> "input"', '"input" -> "mesh1"',
                 '"mesh1" -> "output"', '"output" -> "halfshaft"', '"halfshaft" -> "car"'):
        assert edge in text, edge
    assert '"idler" -> "drag2" [label="flange", constraint=false]' in text  # beside its body


def test_python_m_rattle():
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "rattle", "--version"], capture_output=True,
                       text=True)
    assert r.returncode == 0 and "rattle" in r.stdout


def test_the_parser_imports_no_numerics():
    """``rattle --help`` builds every subcommand's parser: none may pull in numpy, numba,
    h5py or networkx (the help took 0.35 s instead of 0.08 s when one did), nor the sweep
    machinery (20 ms of every command)."""
    import subprocess
    import sys

    code = ("import sys; from rattle.cli import build_parser; build_parser(); "
            "print(sorted(m for m in ('numpy', 'numba', 'h5py', 'networkx', "
            "'rattle.studies.sweep', 'rattle.studies.archive') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_a_shipped_model_runs_by_its_name(tmp_path, monkeypatch, capsys):
    """``rattle validate creep_1st`` (no such file here) takes the model shipped with rattle;
    a file of that name in the working directory comes first."""
    from rattle.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["validate", "creep_1st"]) == 0
    assert "creep_1st" in capsys.readouterr().out
    (tmp_path / "creep_1st.yaml").write_text("rattle: 1\nname: mine\nblocks: {}\n")
    assert main(["validate", "creep_1st.yaml"]) == 2  # the local file, which is no model
    assert main(["validate", "no_such_model"]) == 2


def test_the_collector_is_off_for_the_start_up_only(monkeypatch):
    """``console`` (the ``rattle`` command) turns the garbage collector off until the command
    says its start-up is done, then on with what exists frozen; ``main``, which programs
    and these tests call, leaves the collector alone."""
    import gc

    from rattle import cli

    seen = []

    def fake_main():
        seen.append(gc.isenabled())
        cli.startup_done()
        seen.append(gc.isenabled())
        return 0

    monkeypatch.setattr(cli, "main", fake_main)
    frozen = gc.get_freeze_count()
    try:
        assert cli.console() == 0
        assert seen == [False, True]
        assert gc.isenabled() and gc.get_freeze_count() > frozen
    finally:
        gc.unfreeze()
        gc.enable()
    frozen = gc.get_freeze_count()
    assert main(["blocks"]) == 0 and gc.isenabled()
    cli.startup_done()  # outside console: a no-op
    assert gc.isenabled() and gc.get_freeze_count() == frozen


def test_rattle_run_ends_its_start_up_before_the_simulation(monkeypatch, tmp_path):
    """A command that goes on to compute turns the collector back on before it does:
    ``rattle run`` before its simulation (a run's writer and chunks are garbage to collect)."""
    import gc

    from rattle import cli
    from rattle.core import run as run_module

    state = []
    real = run_module.simulate

    def watched(*a, **k):
        state.append(gc.isenabled())
        return real(*a, **k)

    monkeypatch.setattr(run_module, "simulate", watched)
    run_demo = ["run", "demo", "--t-end", "0.01", "-q", "-o", str(tmp_path / "d.h5")]
    monkeypatch.setattr(cli, "main", lambda: main(run_demo))  # this module's: the real one
    try:
        assert cli.console() == 0
    finally:
        gc.unfreeze()
        gc.enable()
    assert state == [True]



class _Computing(Exception):
    """Raised by a command's stand-in computation: the test has seen what it needed."""


@pytest.mark.parametrize("argv, module, name", [
    (["modes", "demo"], "rattle.post.modes", "analyse"),
    # reference: demo has no engine block, which the speed grid of --speed refers to
    (["response", "reference", "--orders", "2", "--speed", "100..200"], "rattle.post.response",
     "forced_response"),
    (["campbell", "demo", "--speed", "100..200"], "rattle.post.campbell", "campbell"),
    (["report", "missing.h5"], "rattle.post.report", "make_report"),
    (["sweep", "study.yaml"], "rattle.studies.sweep", "cmd_sweep"),
])
def test_every_computing_command_ends_its_start_up(monkeypatch, argv, module, name):
    """modes, response, campbell, report and sweep turn the collector back on before they
    compute (here: before the function that computes, replaced by a stand-in)."""
    import gc
    import importlib

    from rattle import cli

    state = []

    def computing(*a, **k):
        state.append(gc.isenabled())
        raise _Computing

    monkeypatch.setattr(importlib.import_module(module), name, computing)
    monkeypatch.setattr(cli, "main", lambda: main(argv))
    try:
        with pytest.raises(_Computing):
            cli.console()
    finally:
        gc.unfreeze()
        gc.enable()
    assert state == [True]
