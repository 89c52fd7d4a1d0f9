"""rattle export (post/export.py): a real run's result to CSV and MDF4 and back, values,
units and names exact; --signals patterns; a .part; bad input exit 2 with nothing lost."""
import csv
import subprocess
import sys

import h5py
import numpy as np
import pytest

from conftest import model_from
from rattle.cli import main
from rattle.core.results import load_results, udunits
from rattle.core.run import simulate

MODEL = """\
rattle: 1
name: exported
blocks:
  driver: {type: inertia, J: 0.05 kg m^2}
  idler: {type: inertia, J: 6.5e-4 kg m^2}
  mesh:
    type: gear_mesh
    connect: {a: driver, b: idler}
    base_radius_a: 30 mm
    base_radius_b: 40 mm
    k: 2e8 N/m
    c: 500 N s/m
    backlash: 0.1 mm
  drag: {type: torque_source, torque: -0.08 N m, connect: {flange: idler}}
  drive:
    type: torque_source
    mode: time_table
    connect: {flange: driver}
    table: [[0, 0], [0.01 s, 3 N m], [0.02 s, -3 N m]]
initial:
  steady: {body: driver, omega: 1000 rpm}
scenario: {t_end: 0.03 s, sample_rate: 5 kHz}
"""


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    path = tmp_path_factory.mktemp("export") / "run.h5"
    simulate(model_from(MODEL), out=path)
    return path


def read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array([[float(c) for c in r] for r in rows[1:]])


def test_csv_round_trip_values_units_names(result, tmp_path, capsys):
    out = tmp_path / "run.csv"
    assert main(["export", str(result), "--to", "csv", "-o", str(out)]) == 0
    assert "exported:" in capsys.readouterr().out
    res = load_results(result)
    header, data = read_csv(out)
    assert header[0] == "time [s]"
    assert header[1:] == [f"{n} [{udunits(res.units[n])}]" for n in res.signals]
    assert "mesh.force [N]" in header and "drag.torque [N m]" in header
    assert "idler.omega [rad/s]" in header and "mesh.contact [1]" in header
    assert np.array_equal(data[:, 0], res.time)
    for i, name in enumerate(res.signals, start=1):
        assert np.array_equal(data[:, i], res.signals[name]), name
    assert np.abs(res.signals["mesh.force"]).max() > 0  # a run with something in it
    pd = pytest.importorskip("pandas")
    df = pd.read_csv(out)  # pandas as it is: the columns carry the units
    assert np.array_equal(df["mesh.force [N]"].to_numpy(), res.signals["mesh.force"])


def test_mdf4_round_trip_values_units_names(result, tmp_path):
    asammdf = pytest.importorskip("asammdf")
    out = tmp_path / "run.mf4"
    assert main(["export", str(result), "-o", str(out)]) == 0  # --to from the suffix
    res = load_results(result)
    mdf = asammdf.MDF(out)
    try:
        assert mdf.version == "4.10"
        names = [n for n in mdf.channels_db if n != "time"]
        assert sorted(names) == sorted(res.signals)
        for name, values in res.signals.items():
            sig = mdf.get(name)
            assert np.array_equal(sig.samples, values), name
            assert np.array_equal(sig.timestamps, res.time)
            assert sig.unit == udunits(res.units[name])
            assert sig.comment == res.long_names[name]
        assert mdf.get("drag.torque").unit == "N m"
        assert "exported" in mdf.header.comment  # the model's name
    finally:
        mdf.close()


def test_signal_patterns_and_states(result, tmp_path):
    out = tmp_path / "sel.csv"
    assert main(["export", str(result), "--to", "csv", "-o", str(out),
                 "--signals", "mesh*", "driver.omega,drag.*"]) == 0
    header, _ = read_csv(out)
    res = load_results(result)
    want = [n for n in res.signals if n.startswith("mesh") or n in ("driver.omega",
                                                                     "drag.torque")]
    assert [h.rsplit(" [", 1)[0] for h in header] == ["time"] + want
    assert main(["export", str(result), "--to", "csv", "-o", str(out), "--states",
                 "--signals", "*.theta", "*.omega"]) == 0
    header, data = read_csv(out)
    names = [h.rsplit(" [", 1)[0] for h in header]
    assert names == ["time", "driver.omega", "idler.omega", "driver.theta", "idler.theta"]
    assert np.array_equal(data[:, 3], res.states["driver.theta"])
    assert header[3] == "driver.theta [rad]"


def test_a_part_file_exports_what_it_holds(result, tmp_path):
    part = tmp_path / "run.h5.part"
    part.write_bytes(result.read_bytes())
    with h5py.File(part, "r+") as f:  # as a run killed after 40 samples leaves it
        f.attrs["complete"] = np.int8(0)
        f.attrs["samples_written"] = np.int64(40)
    assert main(["export", str(part), "--to", "csv"]) == 0
    header, data = read_csv(tmp_path / "run.csv")  # the default: beside it, .csv
    res = load_results(result)
    assert data.shape == (40, len(res.signals) + 1)
    assert np.array_equal(data[:, 0], res.time[:40])


def test_unknown_signal_lists_near_matches_and_keeps_the_old_file(result, tmp_path,
                                                                   capsys):
    out = tmp_path / "old.csv"
    out.write_text("an earlier export\n")
    assert main(["export", str(result), "--to", "csv", "-o", str(out), "--signals",
                 "mesh.forse"]) == 2
    err = capsys.readouterr().err
    assert "--signals: 'mesh.forse' matches no signal; near: mesh.force" in err
    assert "Traceback" not in err
    assert out.read_text() == "an earlier export\n"
    assert not (tmp_path / "old.csv.part").exists()


@pytest.mark.parametrize("args, message", [
    (["--to", "csv", "-o", "/no/such/folder/x.csv"], "-o: the folder '/no/such/folder' does "
                                                     "not exist"),
    (["-o", "x.txt"], "--to: give the format (csv or mdf)"),
])
def test_bad_options_exit_2(result, capsys, args, message):
    assert main(["export", str(result), *args]) == 2
    assert message in capsys.readouterr().err


def test_bad_result_files_exit_2(tmp_path, capsys):
    assert main(["export", str(tmp_path / "none.h5"), "--to", "csv"]) == 2
    assert "none.h5: RESULT: not found" in capsys.readouterr().err
    (tmp_path / "model.yaml").write_text(MODEL)
    assert main(["export", str(tmp_path / "model.yaml"), "--to", "csv"]) == 2
    assert "cannot read it as a rattle result" in capsys.readouterr().err
    assert not (tmp_path / "model.csv").exists()


def test_mdf_without_asammdf_is_a_clear_error(result, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "asammdf", None)  # import asammdf: ImportError
    assert main(["export", str(result), "--to", "mdf", "-o", str(tmp_path / "x.mf4")]) == 2
    assert "writing MDF4 needs asammdf: pip install 'rattle[mdf]'" in \
        capsys.readouterr().err
    assert not (tmp_path / "x.mf4").exists()


def test_the_core_and_the_export_import_no_asammdf():
    code = ("import sys; import rattle, rattle.cli, rattle.core.model, rattle.post.export, "
            "rattle.core.tablefile; rattle.cli.build_parser(); "
            "print('asammdf' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "False"


def test_the_result_itself_is_never_the_output(result, capsys):
    before = result.read_bytes()
    assert main(["export", str(result), "--to", "csv", "-o", str(result)]) == 2
    assert "is the result itself" in capsys.readouterr().err
    assert result.read_bytes() == before
