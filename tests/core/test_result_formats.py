"""Result files for the scientific-Python stack: netCDF4/CF as xarray (h5netcdf and
netCDF4 engines) and pandas read them, the public API, and what shaped a run recorded."""
import hashlib
import inspect
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

import rattle
from rattle.cli import main

DATA = Path(__file__).parent.parent / "data"

MODEL = f"""\
rattle: 1
name: formats
plugins: [{DATA / 'viscous_brake.py'}]
blocks:
  driver: {{type: inertia, J: 0.05 kg m^2}}
  idler:  {{type: inertia, J: 6.5e-4 kg m^2}}
  mesh:
    type: gear_mesh
    connect: {{a: driver, b: idler}}
    base_radius_a: 30 mm
    base_radius_b: 40 mm
    k: 2e8 N/m
    c: 500 N s/m
    backlash: 0.1 mm
    law: no_pull
  brake: {{type: viscous_brake, c: 1e-4, connect: {{flange: idler}}}}
  drive:
    type: torque_source
    mode: time_table
    connect: {{flange: driver}}
    table: [[0, 0], [0.01 s, 3 N m], [0.02 s, -3 N m]]
initial:
  steady: {{body: driver, omega: 1000 rpm}}
scenario: {{t_end: 0.5 s, sample_rate: 10 kHz}}
"""


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("formats")
    path = tmp / "m.yaml"
    path.write_text(MODEL)
    out = tmp / "r.h5"
    assert main(["run", str(path), "-o", str(out), "--quiet", "--t-end", "0.03"]) == 0
    return out


@pytest.mark.parametrize("engine", ["h5netcdf", "netcdf4"])
def test_xarray_opens_the_file_as_it_is(result, engine):
    xr = pytest.importorskip("xarray")
    pytest.importorskip("netCDF4" if engine == "netcdf4" else "h5netcdf")
    root = xr.open_dataset(result, engine=engine)
    assert list(root.sizes) == ["time"] and root.sizes["time"] == 301  # 0.03 s at 10 kHz
    assert root.attrs["Conventions"] == "CF-1.8" and root.attrs["complete"] == 1
    assert root.attrs["t_end"] == pytest.approx(0.03)  # the effective end, --t-end
    mesh = xr.open_dataset(result, engine=engine, group="signals/mesh")
    assert mesh["force"].dims == ("time",) and mesh["force"].attrs["units"] == "N"
    assert "mesh force" in mesh["force"].attrs["long_name"]
    assert mesh.sizes["time"] == root.sizes["time"]  # the root's dimension, shared
    events = xr.open_dataset(result, engine=engine, group="events/mesh")
    assert events["velocity"].dims == ("contact_record",)
    assert events["velocity"].attrs["units"] == "m/s"
    with h5py.File(result, "r") as f:
        m = f["events/mesh/entry_time"].shape[0]
        assert events.sizes["contact_record"] == m > 0
    np.testing.assert_array_equal(events["contact_record"].values, np.arange(m))


def test_units_in_udunits_spelling_and_no_boolean_attribute(result):
    bad = []

    def visit(name, obj):
        for key, value in obj.attrs.items():
            if np.asarray(value).dtype == bool:
                bad.append(f"{name}@{key}")
            if key == "units":
                assert "*" not in str(value), (name, value)
    with h5py.File(result, "r") as f:
        visit("/", f)
        f.visititems(visit)
        assert f["states/driver/omega"].attrs["units"] == "rad/s"
        assert f["model/parameters/mesh/k"].attrs["units"] == "N/m"
        assert f["signals/drive/torque"].attrs["units"] == "N m"
    assert not bad, bad


def test_what_shaped_the_run_is_recorded(result):
    plugin = DATA / "viscous_brake.py"
    with h5py.File(result, "r") as f:
        assert f.attrs["t_end"] == pytest.approx(0.03)
        for lib in ("numpy", "numba", "h5py"):
            assert f.attrs[f"{lib}_version"] not in ("", "?")
        m = f["model"]
        assert list(m.attrs["plugin_sha1"]) == [hashlib.sha1(plugin.read_bytes()).hexdigest()]
        assert Path(m.attrs["plugin_files"][0]) == plugin.resolve()
        mesh = f["model/parameters/mesh"]
        assert mesh.attrs["law"] == "no_pull"  # a choice parameter
        # a table parameter: as numbers where it is numbers, else as its text
        assert "0.01 s" in f["model/parameters/drive"].attrs["table"]
        assert f["model/parameters/drive"].attrs["mode"] == "time_table"


def test_load_to_xarray_and_dataframe(result):
    pytest.importorskip("xarray")
    r = rattle.load(result)
    ds = r.to_xarray()
    np.testing.assert_array_equal(ds["mesh.force"].values, r.signals["mesh.force"])
    assert ds["mesh.force"].attrs["units"] == "N"
    assert ds["mesh.entry_time"].dims == ("mesh.contact_record",)
    np.testing.assert_array_equal(ds["mesh.entry_time"].values, r.events["mesh"]["time"])
    assert ds["mesh.contact"].dims == ("time",)  # the contact-state signal: no clash
    np.testing.assert_array_equal(ds["mesh.velocity"].values, r.events["mesh"]["velocity"])
    df = r.to_dataframe(states=True)
    assert df.index.name == "time" and len(df) == len(r.time)
    np.testing.assert_array_equal(df["idler.omega"].to_numpy(), r["idler.omega"])
    assert df.attrs["units"]["mesh.force"] == "N"


def test_public_api_has_real_signatures_and_a_light_import():
    assert "model" in inspect.signature(rattle.simulate).parameters
    assert "overrides" in inspect.signature(rattle.load_model).parameters
    assert rattle.load.__doc__ and "to_xarray" in rattle.load.__doc__
    assert {"load_model", "simulate", "load"} <= set(dir(rattle))
    code = ("import sys, rattle; assert callable(rattle.load_model); "
            "print(sorted(m for m in ('numba', 'h5py', 'pint') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_the_api_runs_a_model(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text(MODEL)
    model = rattle.load_model(path, overrides=["mesh.backlash=0.2 mm"])
    assert model.blocks["mesh"].values["backlash"] == pytest.approx(2e-4)
    res = rattle.simulate(model, t_end=0.005)
    assert res.time[-1] == pytest.approx(0.005)
