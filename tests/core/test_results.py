"""HDF5 results: round trip, layout readable with plain h5py, failures, the CLI run."""
import os
import subprocess
import sys
import textwrap

import h5py
import numpy as np
import pytest

from conftest import run_text
from rattle.cli import main
from rattle.core import load_results

MODEL = """
rattle: 1
name: roundtrip
blocks:
  driver: {type: inertia, J: 0.05}
  idler: {type: inertia, J: 6.5e-4}
  mesh: {type: gear_mesh, connect: {a: driver, b: idler}, base_radius_a: 0.03,
         base_radius_b: 0.04, k: 2.0e8, c: 500, backlash: 0.1 mm}
  drag: {type: torque_source, torque: -0.08, connect: {flange: idler}}
  drive:
    type: torque_source
    mode: time_table
    connect: {flange: driver}
    table: [[0, 0], [0.01, 3], [0.02, -3], [0.03, 3], [0.04, -3], [0.05, 0]]
initial: {steady: {body: driver, omega: 1000 rpm}}
scenario: {t_end: 0.05, sample_rate: 5 kHz}
"""


def test_hdf5_round_trip(tmp_path):
    out = tmp_path / "r.h5"
    res = run_text(MODEL, out=out)
    assert out.exists() and not (tmp_path / "r.h5.part").exists()
    back = load_results(out)
    np.testing.assert_array_equal(back.time, res.time)
    assert len(res.time) == 251
    for name, arr in res.signals.items():
        np.testing.assert_array_equal(back.signals[name], arr)
    for name, arr in res.states.items():
        np.testing.assert_array_equal(back.states[name], arr)
    ev = back.events["mesh"]
    np.testing.assert_array_equal(ev["time"], res.events["mesh"]["time"])
    np.testing.assert_array_equal(ev["velocity"], res.events["mesh"]["velocity"])
    assert ev["impacts_drive"] + ev["impacts_coast"] == len(ev["time"]) > 0
    assert back.attrs["complete"] and back.attrs["format"] == "rattle-result/4"
    assert back.units["mesh.force"] == "N" and back.units["idler.omega"] == "rad/s"
    assert back.solver["steps"] == res.stats["steps"]
    assert "gear_mesh" in back.model_yaml
    assert back.parameters["mesh"]["backlash"] == pytest.approx(1e-4)


def test_plain_h5py_finds_everything(tmp_path):
    out = tmp_path / "r.h5"
    run_text(MODEL, out=out)
    with h5py.File(out, "r") as f:
        assert f["time"].attrs["units"] == "s"
        force = f["signals/mesh/force"]
        assert force.attrs["units"] == "N" and "mesh force" in force.attrs["long_name"]
        assert force.attrs["max"] >= np.max(force[()]) - 1e-9  # step peaks >= sample peaks
        assert f["states/driver/omega"].attrs["units"] == "rad/s"
        assert f["events/mesh/velocity"].attrs["units"] == "m/s"
        assert f["model/parameters/mesh/k"][()] == pytest.approx(2e8)
        assert f["model/parameters/mesh/k"].attrs["units"] == "N/m"
        assert f["solver"].attrs["method"] == "dopri5"
        assert f.attrs["rattle_version"]
        assert f["signals/mesh/force"].compression == "gzip"  # every HDF5 reader has it


def test_solver_failure_exit_code_and_partial_file(tmp_path, capsys):
    # a fixed step 70x the contact period: RK4 is unstable in contact and diverges
    bad = MODEL.replace("initial:", "solver: {method: rk4, step: 2.0e-3}\ninitial:").replace(
        "t_end: 0.05", "t_end: 1.0")
    path = tmp_path / "m.yaml"
    path.write_text(textwrap.dedent(bad))
    out = tmp_path / "r.h5"
    code = main(["run", str(path), "-o", str(out), "-q"])
    err = capsys.readouterr().err
    assert code == 1
    assert "solver failed at t =" in err and "non-finite" in err
    assert not out.exists()
    with h5py.File(str(out) + ".part", "r") as f:
        assert not f.attrs["complete"] and "failed" in f.attrs["status"]


def test_cli_run_override_and_summary(tmp_path, capsys):
    path = tmp_path / "m.yaml"
    path.write_text(textwrap.dedent(MODEL))
    out = tmp_path / "r.h5"
    code = main(["run", str(path), "-o", str(out), "--set", "mesh.backlash=0.2 mm",
                 "--t-end", "20 ms"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "impacts" in captured.out and "rpm" in captured.out and str(out) in captured.out
    back = load_results(out)
    assert back.time[-1] == pytest.approx(0.02)
    assert back.parameters["mesh"]["backlash"] == pytest.approx(2e-4)


def test_second_run_loads_from_cache(tmp_path):
    """A fresh process running the same topology loads the machine code from the cache."""
    path = tmp_path / "m.yaml"
    path.write_text(textwrap.dedent(MODEL))
    env = dict(os.environ)
    code = ("import sys; from rattle.core.model import load_model; "
            "from rattle.core.run import simulate; "
            "r = simulate(load_model(sys.argv[1], overrides=sys.argv[2:])); "
            "print(r.stats['cache'], r.stats['compile_time'])")
    first = subprocess.run([sys.executable, "-c", code, str(path)], env=env,
                           capture_output=True, text=True, check=True)
    second = subprocess.run([sys.executable, "-c", code, str(path), "mesh.k=3e8"], env=env,
                            capture_output=True, text=True, check=True)
    assert second.stdout.split()[0] == "hit", second.stdout + second.stderr
