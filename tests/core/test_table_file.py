"""Table sources read from a measured CSV or MDF4 trace (core/tablefile.py, core/mdfread.py):
the same table as given inline, bit for bit; units from the file or the model; every bad
input a ModelError naming the model file, the line and the field."""
import hashlib
import math
import sys
import textwrap

import numpy as np
import pytest

from rattle.cli import main
from rattle.core.errors import ModelError
from rattle.core.model import load_model
from rattle.core.results import load_results
from rattle.core.run import simulate

TIMES = [0.0, 0.003, 0.0071, 0.012, 0.02]
TORQUES = [0.0, 2.5, -1.25, 3.1e-3, -3.0]

MODEL = """\
rattle: 1
name: traced
blocks:
  driver: {{type: inertia, J: 0.05 kg m^2}}
  load: {{type: inertia, J: 0.02 kg m^2}}
  shaft: {{type: spring_damper, k: 3e3, c: 0.5, connect: {{a: driver, b: load}}}}
  drive:
    type: torque_source
    mode: time_table
    connect: {{flange: driver}}
    table: {table}
scenario: {{t_end: 0.025 s, sample_rate: 4 kHz}}
"""


def write_model(folder, table, name="m.yaml"):
    path = folder / name
    path.write_text(MODEL.format(table=table))
    return path


def write_csv(path, header, rows, delim=","):
    path.write_text(delim.join(header) + "\n"
                    + "".join(delim.join(map(repr, r)) + "\n" for r in rows))
    return path


def inline_rows():
    return "[" + ", ".join(f"[{t!r}, {T!r}]" for t, T in zip(TIMES, TORQUES)) + "]"


def test_a_csv_trace_runs_as_the_same_table_inline_bit_for_bit(tmp_path):
    write_csv(tmp_path / "bench.csv", ["time [s]", "speed [rpm]", "torque [N m]"],
              [(t, 1000.0 + i, T) for i, (t, T) in enumerate(zip(TIMES, TORQUES))])
    inline = load_model(write_model(tmp_path, inline_rows(), "inline.yaml"))
    traced = load_model(write_model(tmp_path, "{file: bench.csv, x: time, y: torque}"))
    a, b = inline.blocks["drive"], traced.blocks["drive"]
    assert np.array_equal(a.values["_x"], b.values["_x"])
    assert np.array_equal(a.values["_y"], b.values["_y"])
    assert np.array_equal(a.cls.pack(a.values), b.cls.pack(b.values))
    ra = simulate(inline)
    rb = simulate(traced, out=tmp_path / "traced.h5")
    for name in ("drive.torque", "driver.omega", "load.omega", "shaft.torque"):
        assert np.array_equal(ra.signals[name], rb.signals[name]), name
    assert ra.signals["drive.torque"].max() > 2.0  # the trace did drive it
    # the result keeps the file's content hash with the table's parameters
    stored = load_results(tmp_path / "traced.h5").parameters["drive"]["table"]
    digest = hashlib.sha256((tmp_path / "bench.csv").read_bytes()).hexdigest()
    assert digest in str(stored) and "bench.csv" in str(stored)


def test_an_mdf4_trace_is_the_same_table_inline(tmp_path):
    asammdf = pytest.importorskip("asammdf")
    t = np.array(TIMES)
    mdf = asammdf.MDF(version="4.10")
    mdf.append([asammdf.Signal(np.array(TORQUES), t, name="EngineTorque", unit="N m"),
                asammdf.Signal(np.array(TORQUES) * 2, t, name="Other", unit="N m")])
    mdf.save(tmp_path / "trace.mf4", overwrite=True)
    mdf.close()
    inline = load_model(write_model(tmp_path, inline_rows(), "inline.yaml"))
    traced = load_model(write_model(tmp_path, "{file: trace.mf4, y: EngineTorque}"))
    a, b = inline.blocks["drive"], traced.blocks["drive"]
    assert np.array_equal(a.cls.pack(a.values), b.cls.pack(b.values))
    ra, rb = simulate(inline), simulate(traced)
    assert np.array_equal(ra.signals["driver.omega"], rb.signals["driver.omega"])


def test_units_from_the_file_are_converted_as_inline_quantities(tmp_path):
    """A speed trace in rpm (a bench tool's 1/min too) for a speed_source, a torque in
    Nm: the same SI values as the inline quantity strings."""
    rpm = [800.0, 1234.567, 2000.0, 5999.5]
    write_csv(tmp_path / "speed.csv", ["t [ms]", "n [1/min]", "T [Nm]"],
              [(1e3 * t, n, 3.0 * n) for t, n in zip(TIMES, rpm)])
    inline = [[f"{t!r} s", f"{n!r} rpm"] for t, n in zip(TIMES, rpm)]
    from rattle.blocks.engine import SpeedSource
    from rattle.core.tablefile import load
    from rattle.core.units import to_si

    table = load({"file": "speed.csv", "x": "t", "y": "n"}, tmp_path)
    xs, ys = table.in_si("s", "rad/s")
    want = SpeedSource.resolve({"mode": "time_table", "table": inline})
    assert np.array_equal(ys, want["_y"])
    assert np.allclose(xs, TIMES[:4], rtol=1e-15, atol=0)  # ms -> s: x 1e-3
    torque = load({"file": "speed.csv", "x": "t", "y": "T"}, tmp_path)
    assert np.array_equal(torque.in_si("s", "N*m")[1],
                          [to_si(f"{3.0 * n!r} N m", "N*m") for n in rpm])
    assert math.isclose(ys[0], 800 * 2 * math.pi / 60, rel_tol=1e-15)


def test_units_from_the_model_where_the_file_has_none(tmp_path):
    write_csv(tmp_path / "raw.csv", ["time", "torque"], list(zip(TIMES, TORQUES)))
    model = load_model(write_model(tmp_path, "{file: raw.csv, x_unit: ms, y_unit: N m}"))
    v = model.blocks["drive"].values
    assert np.array_equal(v["_y"], TORQUES)
    assert np.allclose(v["_x"], np.array(TIMES) * 1e-3, rtol=1e-15, atol=0)
    # two columns: x and y need no names; without any unit it is refused
    with pytest.raises(ModelError) as exc:
        load_model(write_model(tmp_path, "{file: raw.csv}"))
    assert "has no unit" in str(exc.value) and "x_unit" in str(exc.value)


@pytest.mark.parametrize("suffix", [".csv", ".mf4"])
def test_a_rattle_export_reads_back_as_a_table(tmp_path, suffix):
    """What rattle export writes is a measured trace: its drive.torque column (channel)
    reads back as the first run's samples, on its time, exactly."""
    if suffix == ".mf4":
        pytest.importorskip("asammdf")
    first = write_model(tmp_path, inline_rows(), "first.yaml")
    simulate(load_model(first), out=tmp_path / "first.h5")
    assert main(["export", str(tmp_path / "first.h5"), "-o",
                 str(tmp_path / f"first{suffix}")]) == 0
    res = load_results(tmp_path / "first.h5")
    model = load_model(write_model(tmp_path, f"{{file: first{suffix}, y: drive.torque}}"))
    v = model.blocks["drive"].values
    assert np.array_equal(v["_x"], res.time)
    assert np.array_equal(v["_y"], res.signals["drive.torque"])


def test_paths_are_relative_to_the_model_file(tmp_path, monkeypatch):
    sub = tmp_path / "models"
    (sub / "data").mkdir(parents=True)
    write_csv(sub / "data" / "bench.csv", ["time [s]", "torque [N m]"],
              list(zip(TIMES, TORQUES)))
    path = write_model(sub, "{file: data/bench.csv}")
    monkeypatch.chdir(tmp_path)
    assert np.array_equal(load_model(path).blocks["drive"].values["_y"], TORQUES)


def test_a_changed_file_is_read_again(tmp_path):
    csv = write_csv(tmp_path / "bench.csv", ["time [s]", "torque [N m]"],
                    list(zip(TIMES, TORQUES)))
    path = write_model(tmp_path, "{file: bench.csv}")
    assert np.array_equal(load_model(path).blocks["drive"].values["_y"], TORQUES)
    write_csv(csv, ["time [s]", "torque [N m]"], [(t, 10.0 + T) for t, T in
                                                  zip(TIMES, TORQUES)])
    assert np.array_equal(load_model(path).blocks["drive"].values["_y"],
                          np.array(TORQUES) + 10.0)


def test_semicolons_comments_and_blank_lines(tmp_path):
    (tmp_path / "bench.csv").write_text(
        "# exported by a test bench\n\ntime [s];torque [N m]\n"
        + "".join(f"{t!r};{T!r}\n" + ("\n# a note\n" if i == 1 else "")
                  for i, (t, T) in enumerate(zip(TIMES, TORQUES))))
    v = load_model(write_model(tmp_path, "{file: bench.csv}")).blocks["drive"].values
    assert np.array_equal(v["_x"], TIMES) and np.array_equal(v["_y"], TORQUES)


# --- bad input: the model file, the line and the field --------------------------------
BAD = [
    ("{file: nope.csv}", "table.file", "nope.csv: cannot read it"),
    ("{file: bench.csv, y: torq}", "table.y", "no column 'torq' (did you mean 'torque'"),
    ("{file: bench.csv, y: speed}", "table.y", "'speed' is in 'rad/s', expected [N*m]"),
    ("{file: bench.csv, y: torque, y_unit: N}", "table.y_unit",
     "the file gives 'torque' in 'N m', the model says 'N'"),
    ("{file: bench.csv, y: torque, colum: 2}", "table.colum", "unknown key 'colum'"),
    ("{file: bench.csv}", "table.y", "name the y column"),
    ("{file: back.csv}", "table.x", "x values must increase strictly: time = 0.01 at line 4 "
                                    "follows 0.01 at line 3"),
    ("{file: text.csv}", "table.file", "text.csv:3: column 'torque': cannot read '1,5' as "
                                       "a number (a decimal comma?"),
    ("{file: bench.csv, y: torque, group: 1}", "table.group", "group is for MDF4 files"),
]


@pytest.mark.parametrize("table, field, message", BAD)
def test_bad_tables_name_the_model_file_line_and_field(tmp_path, capsys, table, field,
                                                        message):
    write_csv(tmp_path / "bench.csv", ["time [s]", "torque [N m]", "speed [rad/s]"],
              [(t, T, 100.0) for t, T in zip(TIMES, TORQUES)])
    write_csv(tmp_path / "back.csv", ["time [s]", "torque [N m]"],
              [(0.0, 1.0), (0.01, 2.0), (0.01, 3.0)])
    (tmp_path / "text.csv").write_text("time [s];torque [N m]\n0;1\n0.1;1,5\n")
    path = write_model(tmp_path, table)
    with pytest.raises(ModelError) as exc:
        load_model(path)
    err = exc.value
    assert err.file == str(path) and err.field == f"blocks.drive.{field}"
    key = field.split(".")[1]
    lines = path.read_text().splitlines()
    assert err.line is not None and "table:" in lines[err.line - 1]
    assert message in err.message, err.message
    if f"{key}:" in table:  # the key's own line (here the table's)
        assert f"{key}:" in lines[err.line - 1]
    assert main(["validate", str(path)]) == 2  # the command: exit 2, no traceback
    out = capsys.readouterr().err
    assert f"{path}:{err.line}: blocks.drive.{field}: " in out and "Traceback" not in out


def test_the_line_of_a_key_in_a_block_mapping(tmp_path):
    write_csv(tmp_path / "bench.csv", ["time [s]", "torque [N m]"], list(zip(TIMES,
                                                                             TORQUES)))
    path = write_model(tmp_path, "\n      file: bench.csv\n      y: torqe")
    with pytest.raises(ModelError) as exc:
        load_model(path)
    assert path.read_text().splitlines()[exc.value.line - 1].strip() == "y: torqe"


def test_a_file_for_a_table_that_cannot_take_one(tmp_path):
    write_csv(tmp_path / "curve.csv", ["angle [rad]", "torque [N m]"], [(0.0, 0.0),
                                                                        (0.1, 50.0)])
    text = textwrap.dedent("""\
        rattle: 1
        blocks:
          a: {type: inertia, J: 0.1}
          b: {type: inertia, J: 0.1}
          damper:
            type: clutch_damper
            connect: {a: a, b: b}
            loading_curve: {file: curve.csv}
        """)
    (tmp_path / "d.yaml").write_text(text)
    with pytest.raises(ModelError) as exc:
        load_model(tmp_path / "d.yaml")
    assert "a table from a file is not supported for this parameter" in str(exc.value)
    assert exc.value.line == 8


def test_a_file_from_set_is_reported_as_from_set(tmp_path):
    write_csv(tmp_path / "bench.csv", ["time [s]", "torque [N m]"], list(zip(TIMES,
                                                                             TORQUES)))
    path = write_model(tmp_path, "{file: bench.csv}")
    with pytest.raises(ModelError) as exc:
        load_model(path, overrides=["drive.table={file: bench.csv, y: nope}"])
    assert exc.value.file == "--set" and "no column 'nope'" in str(exc.value)
    v = load_model(path, overrides=["drive.table={file: bench.csv, y: torque}"])
    assert np.array_equal(v.blocks["drive"].values["_y"], TORQUES)


def test_mdf_errors_name_the_channel(tmp_path):
    asammdf = pytest.importorskip("asammdf")
    t = np.array(TIMES)
    mdf = asammdf.MDF(version="4.10")
    mdf.append([asammdf.Signal(np.array(TORQUES), t, name="Torque", unit="N m"),
                asammdf.Signal(np.array(TORQUES), t, name="Bare", unit="")])
    mdf.append([asammdf.Signal(np.array(TORQUES), t + 1.0, name="Torque", unit="N m")])
    mdf.save(tmp_path / "trace.mf4", overwrite=True)
    mdf.close()
    for table, field, message in (
            ("{file: trace.mf4}", "table.y", "name the channel (y: NAME)"),
            ("{file: trace.mf4, y: Torqe}", "table.y", "no channel 'Torqe'"),
            ("{file: trace.mf4, y: Torque}", "table.group", "is in groups 0, 1"),
            ("{file: trace.mf4, y: Bare}", "table.y", "'Bare' has no unit")):
        with pytest.raises(ModelError) as exc:
            load_model(write_model(tmp_path, table))
        assert exc.value.field == f"blocks.drive.{field}" and message in str(exc.value)
    v = load_model(write_model(tmp_path, "{file: trace.mf4, y: Torque, group: 1}"))
    assert np.array_equal(v.blocks["drive"].values["_x"], t + 1.0)
    v = load_model(write_model(tmp_path, "{file: trace.mf4, y: Bare, y_unit: N m}"))
    assert np.array_equal(v.blocks["drive"].values["_y"], TORQUES)


def test_an_mdf_file_without_asammdf_is_a_clear_error(tmp_path, monkeypatch):
    (tmp_path / "trace.mf4").write_bytes(b"MDF     4.10    " + bytes(64))
    monkeypatch.setitem(sys.modules, "asammdf", None)  # import asammdf: ImportError
    with pytest.raises(ModelError) as exc:
        load_model(write_model(tmp_path, "{file: trace.mf4, y: Torque}"))
    assert "pip install 'rattle[mdf]'" in str(exc.value)
    assert exc.value.field == "blocks.drive.table.file"


def test_an_engine_full_load_curve_from_a_file(tmp_path):
    table = [[1000, 90.0], [2000, 130.0], [4000, 150.0], [6000, 120.0]]  # rpm, N m
    write_csv(tmp_path / "full_load.csv", ["n [U/min]", "T [Nm]"], table)
    text = """\
rattle: 1
blocks:
  flywheel: {{type: inertia, J: 0.12}}
  engine: {{type: engine, mode: full_load, connect: {{flange: flywheel}}, full_load: {t}}}
"""
    rows = "[" + ", ".join(f"['{n} rpm', '{T!r} N m']" for n, T in table) + "]"
    (tmp_path / "a.yaml").write_text(text.format(t=rows))
    (tmp_path / "b.yaml").write_text(text.format(t="{file: full_load.csv}"))
    a = load_model(tmp_path / "a.yaml").blocks["engine"]
    b = load_model(tmp_path / "b.yaml").blocks["engine"]
    assert np.array_equal(a.cls.pack(a.values), b.cls.pack(b.values))
    assert np.array_equal(b.values["_full_y"], [r[1] for r in table])


def test_a_dimensionless_column_is_no_torque_and_a_header_is_required(tmp_path):
    write_csv(tmp_path / "bench.csv", ["time [s]", "torque [1]", "pedal [%]"],
              [(t, T, 50.0) for t, T in zip(TIMES, TORQUES)])
    with pytest.raises(ModelError) as exc:
        load_model(write_model(tmp_path, "{file: bench.csv, y: torque}"))
    assert "'torque' is dimensionless [1], expected [N*m]" in str(exc.value)
    write_csv(tmp_path / "bare.csv", ["0.0", "1.0"], [(0.1, 2.0)])
    with pytest.raises(ModelError) as exc:
        load_model(write_model(tmp_path, "{file: bare.csv}"))
    assert "bare.csv:1: the first row holds numbers" in str(exc.value)
    from rattle.blocks.sources import SignalTable
    from rattle.core.tablefile import load

    pedal = load({"file": "bench.csv", "y": "pedal"}, tmp_path)  # % of a signal_table
    xs, ys = SignalTable.resolve({"table": pedal})["_x"], \
        SignalTable.resolve({"table": pedal})["_y"]
    assert np.array_equal(xs, TIMES) and np.array_equal(ys, [0.5] * len(TIMES))
