"""Every file rattle writes opens with ``xarray.open_datatree`` under both netCDF engines,
with no anonymous dimension and no warning; the groups see their ancestors' dimensions.

The kinds: a run's result, the ``.part`` of a run killed in the middle, the groups that
``rattle modes``, ``response``, ``campbell`` (into a file of their own and into a result)
and ``rattle report`` (``/orders``) add, a study archive with saved series; and a result of
a generated model of a few hundred degrees of freedom."""
import signal
import subprocess
import sys
import textwrap
import time
import warnings

import h5py
import numpy as np
import pytest

import rattle
from rattle.cli import main
from rattle.core import ncdim
from rattle.models import builtin

xr = pytest.importorskip("xarray")
ENGINES = ["h5netcdf", "netcdf4"]


def _anonymous(path):
    """Datasets with an axis that has no dimension scale (netCDF's phony dimensions)."""
    bad = []

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset) and obj.ndim and not obj.is_scale:
            if any(len(obj.dims[k]) == 0 for k in range(obj.ndim)):
                bad.append(name)
    with h5py.File(path, "r") as f:
        f.visititems(visit)
    return bad


def open_tree(path, engine):
    """The file as a DataTree, every node loaded; any warning is an error."""
    pytest.importorskip("netCDF4" if engine == "netcdf4" else "h5netcdf")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with xr.open_datatree(path, engine=engine) as dt:
            return dt.load()


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """One file of each kind, written by the commands a user runs."""
    tmp = tmp_path_factory.mktemp("netcdf")
    run = tmp / "demo.h5"
    assert main(["run", "demo", "-o", str(run), "--quiet"]) == 0
    modes, campbell, response = tmp / "modes.h5", tmp / "campbell.h5", tmp / "response.h5"
    assert main(["modes", "demo", "-o", str(modes)]) == 0
    assert main(["campbell", "demo", "--speed", "800rpm..3000rpm", "--points", "4",
                 "-o", str(campbell)]) == 0
    assert main(["response", "reference", "--orders", "2,4", "--speed", "800rpm..3000rpm",
                 "--points", "4", "-o", str(response)]) == 0
    # the analyses and the report's order map into the run's own file
    assert main(["modes", "demo", "-o", str(run)]) == 0
    assert main(["campbell", "demo", "--speed", "800rpm..3000rpm", "--points", "4",
                 "-o", str(run)]) == 0
    pytest.importorskip("matplotlib")
    assert main(["report", str(run), "-o", str(tmp / "report")]) == 0
    return {"run": run, "modes": modes, "campbell": campbell, "response": response}


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("kind", ["run", "modes", "campbell", "response"])
def test_every_file_opens_as_a_datatree(files, kind, engine):
    path = files[kind]
    assert _anonymous(path) == []
    dt = open_tree(path, engine)
    assert dt is not None


@pytest.mark.parametrize("engine", ENGINES)
def test_a_run_as_a_datatree(files, engine):
    dt = open_tree(files["run"], engine)
    r = rattle.load(files["run"])
    force = dt["signals/rattle2"].sel(time=slice(0.01, 0.02))["force"]  # the root's time
    keep = (r.time >= 0.01) & (r.time <= 0.02)
    np.testing.assert_array_equal(force.values, r.signals["rattle2.force"][keep])
    assert force.attrs["units"] == "N"
    ev = dt["events/rattle2"]
    np.testing.assert_array_equal(ev["entry_time"].values, r.events["rattle2"]["time"])
    np.testing.assert_array_equal(ev["contact_record"].values,
                                  np.arange(len(r.events["rattle2"]["time"])))
    metrics = dt["metrics/rattle2"]
    assert metrics["impacts"].dims == ("window",) and metrics.sizes["window"] == 20
    np.testing.assert_array_equal(dt["metrics"]["t_mid"].values, r.metrics["window"]["t_mid"])
    orders = dt["orders"]
    assert orders["amplitude"].dims == ("window", "order")
    np.testing.assert_array_equal(orders["order"].values, r.orders["order"])
    modes = dt["modes"]
    assert modes["shapes_real"].dims == ("mode", "dof")
    np.testing.assert_array_equal(modes["f_n"].values, r.analyses["modes"]["f_n"])
    assert list(modes["dof"].values) == [d for d in r.analyses["modes"]["dof"]]
    assert dt["campbell/crossings"]["crossing_speed"].dims == ("crossing",)


def test_analysis_files_load_with_the_one_loader(files):
    a = rattle.load(files["campbell"])
    assert "campbell" in repr(a) and a["campbell"]["f_n"].ndim == 2
    assert a["campbell"]["units"]["f_n"] == "Hz"
    r = rattle.load(files["run"])
    text = repr(r)
    assert len(text.splitlines()) == 1 and "model 'demo'" in text and "complete" in text


def test_a_part_of_a_killed_run_opens_as_a_datatree(tmp_path):
    out = tmp_path / "long.h5"
    code = ("import sys; from rattle.cli import console; sys.argv = ['rattle', 'run', "
            f"'demo', '-o', {str(out)!r}, '--quiet', '--t-end', '30']; console()")
    proc = subprocess.Popen([sys.executable, "-c", code], stderr=subprocess.PIPE)
    part = tmp_path / "long.h5.part"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if part.exists():
            try:
                with h5py.File(part, "r", locking=False) as f:
                    if f.attrs.get("samples_written", 0) > 0:
                        break
            except (OSError, KeyError):  # read while HDF5 writes it: not consistent yet
                pass
        time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    r = rattle.load(part)
    n = len(r.time)
    assert n > 0 and not r.attrs["complete"] and np.all(np.isfinite(r.time))
    for engine in ENGINES:
        dt = open_tree(part, engine)
        t = dt["time"].values  # as long as foreseen: NaN where nothing was written yet
        np.testing.assert_array_equal(t[:n], r.time)
        # past the mark: chunks written since the last mark (not yet counted safe), then NaN
        written = np.isfinite(t)
        k = int(np.argmin(written)) if not written.all() else len(t)
        assert k >= n and not written[k:].any()
        assert np.all(np.diff(t[:k]) > 0)
        assert dt["signals/rattle2"].sizes["time"] == len(t)


SWEEP = """\
rattle_study: 1
name: tiny_sweep
model: {model}
t_end: 0.01 s
vary:
  rattle2.backlash: [0.08 mm, 0.12 mm]
design: grid
save_series: [rattle2.force]
"""


@pytest.mark.parametrize("engine", ENGINES)
def test_a_study_archive_opens_as_a_datatree_and_loads(tmp_path, engine):
    study = tmp_path / "s.yaml"
    study.write_text(SWEEP.format(model=builtin("demo")))
    out = tmp_path / "s.h5"
    assert main(["sweep", str(study), "-o", str(out), "--no-dask"]) == 0
    assert _anonymous(out) == []
    dt = open_tree(out, engine)
    assert dt["summary"]["run_id"].dims == ("run",)
    assert dt["study/points"]["rattle2.backlash"].dims == ("point",)
    s = rattle.load(out)
    assert type(s).__name__ == "StudyResults" and "2 of 2 runs (2 ok" in repr(s)
    df = s.summary
    assert list(df["run_id"]) == [0, 1] and df.attrs["units"]["rattle2.backlash"] == "m"
    np.testing.assert_allclose(s.parameters["rattle2.backlash"], [0.08e-3, 0.12e-3])
    assert len(s.failed["run_id"]) == 0 and s.saved_runs == [0, 1]
    one = s.series(1)
    series = dt[f"runs/{1:04d}/signals/rattle2"]["force"]
    np.testing.assert_array_equal(series.values, one.signals["rattle2.force"])
    np.testing.assert_array_equal(dt[f"runs/{1:04d}"]["time"].values, one.time)


def test_the_loader_names_a_file_it_cannot_read(tmp_path):
    bad = tmp_path / "notes.h5"
    bad.write_text("not HDF5")
    with pytest.raises(rattle.core.errors.ModelError, match="notes.h5"):
        rattle.load(bad)


def test_thousands_of_datasets_attach_to_one_dimension(tmp_path):
    """Past 4000 datasets HDF5's own attachment failed ("Unspecified error in
    H5DSattach_scale") and took quadratic time; the bulk path writes the same attributes."""
    path = tmp_path / "many.h5"
    n = 5000
    with h5py.File(path, "w", libver=ncdim.LIBVER) as f:
        t = ncdim.coordinate(f, "time", np.linspace(0.0, 1.0, 3), "s", "time")
        ds = [f.create_dataset(f"signals/b{i}/x", data=np.full(3, float(i)))
              for i in range(n)]
        ncdim.attach(t, ds)
    with h5py.File(path, "r") as f:
        last = f[f"signals/b{n - 1}/x"]
        assert last.dims[0][0].name == "/time"
        assert h5py.h5ds.is_attached(last.id, f["time"].id, 0)
        assert len(f["time"].attrs["REFERENCE_LIST"]) == n
    for engine in ENGINES:
        pytest.importorskip("netCDF4" if engine == "netcdf4" else "h5netcdf")
        with xr.open_dataset(path, engine=engine, group=f"signals/b{n - 1}") as one:
            assert one["x"].dims == ("time",) and float(one["x"][0]) == n - 1


def test_a_generated_driveline_of_hundreds_of_dofs_writes_and_reads(tmp_path):
    """258 degrees of freedom, 128 rattling pairs: the file holds every state and signal,
    equal to the run in memory, and its groups open in xarray (the whole tree, 4763
    variables, takes xarray a minute: the small files above check it whole)."""
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).parents[1] / "system"))
    from scale_model import scale_model

    path = tmp_path / "chain.yaml"
    path.write_text(textwrap.dedent(scale_model(128, t_end=0.004)))
    model = rattle.load_model(path)
    out = tmp_path / "chain.h5"
    res = rattle.simulate(model, out=out)
    assert res.layout.ndof == 258
    back = rattle.load(out)
    assert len(back.states) == res.layout.n_states >= 2 * 258 and len(back.events) == 128
    assert len(back.signals) == len(res.signals) > 1000
    for name in ("s127.omega", "idler64.theta"):
        np.testing.assert_array_equal(back.states[name], res.states[name])
    np.testing.assert_array_equal(back.signals["mesh100.force"], res.signals["mesh100.force"])
    assert _anonymous(out) == []
    for engine in ENGINES:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            with xr.open_dataset(out, engine=engine, group="states/idler127") as one:
                assert one.sizes["time"] == len(res.time)
                np.testing.assert_array_equal(one["omega"].values,
                                              res.states["idler127.omega"])
            with xr.open_dataset(out, engine=engine, group="events/mesh127") as ev:
                assert ev["entry_time"].dims == ("contact_record",)


def test_a_file_of_format_3_still_reads(files, tmp_path):
    """Format 3 named the entry time ``time`` on a dimension ``time`` of the pair's own, and
    kept the windows' times in the group ``/metrics/window``: made here from a format-4
    file by moving its datasets back, it reads to the same arrays."""
    old = tmp_path / "old.h5"
    old.write_bytes(files["run"].read_bytes())
    with h5py.File(old, "a") as f:
        f.attrs["format"] = "rattle-result/3"
        for g in f["events"].values():
            g.move("entry_time", "time")
            del g["contact_record"]
        m = f["metrics"]
        w = m.create_group("window_times")
        for k in ("t_start", "t_mid", "t_end", "engine_speed"):
            m.move(k, f"window_times/{k}")
        del m["window"]
        m.move("window_times", "window")
    new, back = rattle.load(files["run"]), rattle.load(old)
    for pair, ev in new.events.items():
        for k in ("time", "velocity", "flank", "exit_time"):
            np.testing.assert_array_equal(back.events[pair][k], ev[k])
    for k, v in new.metrics["window"].items():
        np.testing.assert_array_equal(back.metrics["window"][k], v)
    np.testing.assert_array_equal(back.metrics["rattle2"]["impacts"],
                                  new.metrics["rattle2"]["impacts"])
