"""``rattle report``: figures and summary from a result file; metrics from a file agree with
the in-memory analysis."""
import shutil
import sys
import textwrap

import h5py
import numpy as np
import pytest

from rattle.post import metrics as analysis, report
from rattle.core.errors import ModelError, RattleError
from rattle.core.results import Results, load_results

pytest.importorskip("matplotlib")

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
CORE_FIGURES = ("engine_speed", "rattle_force", "metrics_vs_speed", "impact_velocity")


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """The demo model shortened to 50 ms: (in-memory RunResult, path of its HDF5 file)."""
    from rattle.core.model import load_model
    from rattle.core.run import simulate
    from rattle.models import builtin

    path = tmp_path_factory.mktemp("report") / "demo.h5"
    model = load_model(builtin("demo"), overrides=["scenario.t_end=0.05"])
    return simulate(model, out=path), path


def _parse(argv):
    from rattle.cli import build_parser

    return build_parser().parse_args(argv)


def _assert_png(path):
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE, path
    assert len(data) > 10_000, f"{path} is suspiciously small ({len(data)} bytes)"
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert width >= 400 and height >= 300


def _table_row(text, pair):
    rows = [l for l in text.splitlines() if l.startswith(f"| {pair} |")]
    assert len(rows) == 1, f"no table row for {pair}"
    return [c.strip() for c in rows[0].strip("|").split("|")]


def test_cmd_report_writes_figures_and_summary(demo, tmp_path, capsys):
    _, path = demo
    out = tmp_path / "rep"
    args = _parse(["report", str(path), "-o", str(out), "--window", "5 ms"])
    assert args.func(args) == 0
    printed = capsys.readouterr().out
    for name in CORE_FIGURES:
        _assert_png(out / f"{name}.png")
    assert not (out / "vehicle_speed.png").exists()  # the demo has no translational body
    text = (out / "summary.md").read_text()
    assert text not in printed and "report written:" in printed  # the page is a file
    assert str(out / "summary.md") in printed
    assert "# rattle report: demo" in text and "dopri5" in text
    assert "fixed, 0.005 s each, 10 windows" in text
    with h5py.File(path, "r") as f:
        pairs = list(f["events"])
        assert pairs == ["mesh1", "rattle2"]
        for pair in pairs:
            row = _table_row(text, pair)
            g = f["events"][pair]
            assert int(row[2]) == g.attrs["entries_drive"] + g.attrs["entries_coast"]
            assert int(row[3]) == g.attrs["impacts_drive"]
            assert int(row[4]) == g.attrs["impacts_coast"]
    for name in CORE_FIGURES:
        assert f"({name}.png)" in text
    # the idle pair rattles: in contact a few % of the time at most
    assert _table_row(text, "rattle2")[1].startswith("unloaded")


def test_default_output_folder_and_engine(demo, tmp_path):
    _, path = demo
    copy = tmp_path / "run.h5"
    shutil.copy(path, copy)
    text, figures = report.make_report(copy)
    assert (tmp_path / "run_report" / "summary.md").is_file()
    # the demo's 50 ms go up from 1506 rpm and back: a transient, drawn against time too
    assert set(figures) == set(CORE_FIGURES) | {"metrics_vs_time"}
    assert "engine speed (flywheel)" in text


def test_vehicle_speed_from_a_translational_body(demo, tmp_path):
    """A file with a NAME.v signal gets the vehicle-speed figure (seed Fig. 10)."""
    _, path = demo
    copy = tmp_path / "veh.h5"
    shutil.copy(path, copy)
    with h5py.File(copy, "a") as f:
        v = 0.3 * f["signals/car/omega"][()]
        ds = f["signals"].create_group("vehicle").create_dataset("v", data=v)
        ds.attrs["unit"] = "m/s"
    text, figures = report.make_report(copy, tmp_path / "out", engine="input")
    _assert_png(figures["vehicle_speed"])
    assert "vehicle speed (vehicle)" in text and "engine speed (input)" in text


def test_file_metrics_agree_with_the_in_memory_analysis(demo):
    run, path = demo
    res = load_results(path)
    mem = analysis.pair_metrics(run)
    got = report.file_metrics(res)
    assert set(got) == set(mem) == {"mesh1", "rattle2"}
    for pair, stats in mem.items():
        assert set(got[pair]) == set(stats)
        for key, value in stats.items():
            assert got[pair][key] == pytest.approx(value, rel=1e-12, abs=1e-12), (pair, key)
    assert mem["rattle2"]["impacts"] > 0 and mem["rattle2"]["impact_energy"] > 0
    assert report.pair_masses_from_file(res) == pytest.approx(
        analysis.pair_masses(run.layout), rel=1e-12)


@pytest.fixture(scope="module")
def demo_long(tmp_path_factory):
    """The demo over its full 0.2 s: several revolutions of every shaft."""
    from rattle.core.model import load_model
    from rattle.core.run import simulate
    from rattle.models import builtin

    path = tmp_path_factory.mktemp("report") / "demo_long.h5"
    return simulate(load_model(builtin("demo")), out=path), path


@pytest.mark.parametrize("kw", [{"window": 0.004}, {"window": 0.013},
                                {"per_revolution_of": "flywheel"},
                                {"per_revolution_of": "idler"}])
def test_windowed_file_metrics_agree(demo_long, kw):
    run, path = demo_long
    mem = analysis.windowed_metrics(run, **kw)
    got = report.file_metrics(load_results(path), **kw)
    assert set(got) == set(mem)
    assert len(mem["_window"]["t_mid"]) >= 3
    for group, stats in mem.items():
        for key, arr in stats.items():
            np.testing.assert_allclose(got[group][key], arr, rtol=1e-12, atol=1e-12,
                                       err_msg=f"{group}.{key}")


MERGED = """
rattle: 1
name: merged
blocks:
  driver: {type: inertia, J: 0.05}
  hub:    {type: inertia, J: 0.01}
  idler:  {type: inertia, J: 6.5e-4}
  lay:    {type: inertia, J: 2.0e-4}
  housing: {type: ground}
  joint:  {type: rigid, connect: {a: driver, b: hub}}
  pair:   {type: gear_ratio, ratio: 2.5, connect: {a: idler, b: lay}}
  mesh:   {type: gear_mesh, connect: {a: hub, b: idler}, base_radius_a: 0.03,
           base_radius_b: 0.04, k: 2.0e8, backlash: 0.1 mm}
  mesh2:  {type: gear_mesh, connect: {a: lay, b: housing}, base_radius_a: 0.02,
           base_radius_b: 0.05, k: 2.0e8, backlash: 0.1 mm}
"""


def _results_of(model, path):
    """A Results object that holds the model part of a file (no run needed)."""
    params = {n: {**{k: v for k, v in s.values.items() if not k.startswith("_")},
                  "type": s.cls.name} for n, s in model.blocks.items()}
    events = {n: {"time": np.zeros(0), "flank": np.zeros(0, np.int8),
                  "velocity": np.zeros(0)} for n in ("mesh", "mesh2")}
    return Results(path=str(path), attrs={}, time=np.linspace(0, 1, 3), signals={},
                   units={}, states={}, events=events, solver={}, model_yaml=model.text,
                   parameters=params)


def test_m_eq_of_rigidly_merged_bodies(tmp_path):
    """Rigid couplings and ideal gears merge bodies: m_eq uses the reflected DOF inertia."""
    from rattle.core.graph import build_graph
    from rattle.core.model import load_model
    from rattle.core.system import build_layout

    model = load_model(text=textwrap.dedent(MERGED), filename="merged.yaml")
    expected = analysis.pair_masses(build_layout(build_graph(model)))
    res = _results_of(model, tmp_path / "merged.h5")
    topo = report.file_topology(res, overrides=[])
    assert topo.masses == pytest.approx(expected, rel=1e-12)
    assert set(topo.mass_source.values()) == {"file"}
    J_drv = 0.05 + 0.01
    J_idl = 6.5e-4 + 2.0e-4 / 2.5 ** 2
    assert topo.masses["mesh"] == pytest.approx(1 / (0.03 ** 2 / J_drv + 0.04 ** 2 / J_idl))
    # a value in /model/parameters wins over the model text (e.g. a --set override)
    res.parameters["hub"]["J"] = 0.02
    assert report.file_topology(res, overrides=[]).masses["mesh"] == pytest.approx(
        1 / (0.03 ** 2 / 0.07 + 0.04 ** 2 / J_idl))
    assert report.engine_body(topo) == "driver"  # no engine-like name: first rotational


def test_m_eq_attribute_is_written_and_used(demo):
    run, path = demo
    topo = report.file_topology(load_results(path))
    assert set(topo.mass_source.values()) == {"attribute"}
    assert topo.masses == pytest.approx(analysis.pair_masses(run.layout), rel=1e-12)


def test_m_eq_fallback_without_the_model_text(demo, monkeypatch):
    """If the stored model cannot be loaded again, m_eq falls back to single-body inertias
    (the demo has no rigid merges, so the numbers stay the same) and the summary says so."""
    run, path = demo

    def fail(*a, **k):
        raise ModelError("plugin not found")

    monkeypatch.setattr(report, "_reload_graph", fail)
    res = load_results(path)
    for ev in res.events.values():  # as in a file written without the m_eq attribute
        ev.pop("m_eq", None)
    topo = report.file_topology(res)
    assert topo.masses == pytest.approx(analysis.pair_masses(run.layout), rel=1e-12)
    assert set(topo.mass_source.values()) == {"single body"}
    assert topo.notes and "could not be loaded again" in topo.notes[0]
    assert report.engine_body(topo) == "flywheel"


def test_loaded_pair_detection(demo):
    _, path = demo
    res = load_results(path)
    fr = report.contact_fractions(res)
    assert fr["rattle2"] < 0.1
    assert report.loaded_pairs(res) == {p for p, f in fr.items() if f > 0.9}
    res.signals["rattle2.contact"] = np.ones_like(res.time)
    assert "rattle2" in report.loaded_pairs(res)


def test_bad_input(demo, tmp_path, monkeypatch):
    _, path = demo
    with pytest.raises(ModelError, match="not found"):
        report.make_report(tmp_path / "missing.h5")
    with pytest.raises(ModelError, match="--engine.*did you mean 'flywheel'"):
        report.make_report(path, tmp_path / "o", engine="flywhel")
    args = _parse(["report", str(path), "--window", "3 kg"])
    with pytest.raises(ModelError):
        args.func(args)
    with pytest.raises(SystemExit):  # --window and --per-revolution exclude each other
        _parse(["report", str(path), "--window", "1", "--per-revolution", "flywheel"])
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(RattleError, match=r"pip install 'rattle\[plot\]'") as exc:
        report.make_report(path, tmp_path / "o")
    assert exc.value.exit_code == 1


def test_speed_bins_average_the_windows_of_each_bin():
    rpm = np.array([1000, 1100, 1900, 2000, 2950, 3000, 3050, 2900.0])
    edges = report.speed_bins(rpm, n_max=2, per_bin=1)
    np.testing.assert_allclose(edges, [1000, 2025, 3050])  # equal widths, min to max
    values = np.array([1.0, 3.0, 5.0, 7.0, 10, 20, 30, 40])
    b = report.binned(rpm, values, edges)
    # bin 1: 1000-2000 rpm; bin 2: 2900-3050 rpm (the last edge included)
    np.testing.assert_allclose(b[:, 0], [1512.5, 2537.5])
    np.testing.assert_allclose(b[:, 1], [4.0, 25.0])
    np.testing.assert_allclose(b[:, 2], [2.5, 17.5])  # quartiles (linear interpolation)
    np.testing.assert_allclose(b[:, 3], [5.5, 32.5])
    np.testing.assert_array_equal(b[:, 4], [4, 4])


# --------------------------------------------------------------------------------------
# order map of the engine's angular acceleration (issue 10 part 3)
# --------------------------------------------------------------------------------------

ORDER, RIPPLE = 4.0, 2.0  # the synthetic engine's order and speed ripple (rad/s)


def _synthetic_engine(path):
    """Replace the flywheel's angle and speed in a result file by a known motion: mean
    1500 rpm with a speed ripple RIPPLE at order ORDER, theta = w t + b sin(o w t)."""
    with h5py.File(path, "a") as f:
        t = f["time"][()]
        w = 1500 * np.pi / 30
        b = RIPPLE / (ORDER * w)
        theta = w * t + b * np.sin(ORDER * w * t)
        omega = w + RIPPLE * np.cos(ORDER * w * t)
        f["states/flywheel/theta"][...] = theta
        for key in ("states/flywheel/omega", "signals/flywheel/omega"):
            if key in f:
                f[key][...] = omega
    # the acceleration's amplitude: d omega / dt = -RIPPLE o w sin(o w t)
    return w, RIPPLE * ORDER * w


def test_order_map_of_a_known_motion_shows_its_order(demo_long, tmp_path):
    """A constant-frequency speed ripple at order 4: the map (in the figure and in /orders)
    peaks at order 4 with the amplitude RIPPLE o w (rad/s^2) within 1e-3, every other
    order below 2 % of it (the phase modulation o b puts ~ o b / 2 = 0.6 % at order 8);
    the run's own data in the file stay as they were."""
    _, path = demo_long
    copy = tmp_path / "synthetic.h5"
    shutil.copy(path, copy)
    w, amplitude = _synthetic_engine(copy)
    with h5py.File(copy, "r") as f:
        before = {k: f[k][()] for k in ("time", "signals/rattle2/force",
                                         "states/flywheel/theta")}
        groups = set(f)
    text, figures = report.make_report(copy, tmp_path / "out")
    _assert_png(figures["order_map"])
    assert "order map: flywheel.alpha" in text and "strongest: order 4," in text
    assert f"written into {copy}:/orders" in text
    with h5py.File(copy, "r") as f:
        assert set(f) == groups | {"orders"}
        for k, v in before.items():
            np.testing.assert_array_equal(f[k][()], v)
        g = f["orders"]
        units = {k: g[k].attrs["units"] for k in g}
        assert units == {"order": "1", "speed": "rad/s", "speed_rpm": "rpm",
                         "amplitude": "rad/s^2", "window": "1", "t_mid": "s"}
        # windows of MAP_REVOLUTIONS revolutions at the constant speed w follow each other
        # by 2 pi MAP_REVOLUTIONS / w
        np.testing.assert_allclose(np.diff(g["t_mid"][()]),
                                   2 * np.pi * report.MAP_REVOLUTIONS / np.mean(w), rtol=1e-3)
        orders, A = g["order"][()], g["amplitude"][()]
        np.testing.assert_allclose(orders, np.arange(1, 17) / 2)
        assert A.shape == (len(g["speed"]), 16) and len(g["speed"]) == 2  # 5 revolutions
        np.testing.assert_allclose(g["speed"][()], w, rtol=1e-6)
        k = int(np.nonzero(orders == ORDER)[0][0])
        np.testing.assert_allclose(A[:, k], amplitude, rtol=1e-3)
        assert np.delete(A, k, axis=1).max() < 0.02 * amplitude
    # again: the group is replaced, not duplicated
    report.make_report(copy, tmp_path / "out")
    with h5py.File(copy, "r") as f:
        assert set(f) == groups | {"orders"}


def test_order_map_skipped_without_the_engine_angle(demo_long, tmp_path):
    _, path = demo_long
    copy = tmp_path / "no_angle.h5"
    shutil.copy(path, copy)
    with h5py.File(copy, "a") as f:
        del f["states/flywheel/theta"]
    text, figures = report.make_report(copy, tmp_path / "out")
    assert "order_map" not in figures and not (tmp_path / "out" / "order_map.png").exists()
    assert "order map skipped: the angle of the engine body 'flywheel' is not in the file" \
        in text
    with h5py.File(copy, "r") as f:
        assert "orders" not in f


def test_order_map_numbers_not_written_into_a_file_that_is_open(demo_long, tmp_path):
    """A result file that cannot be opened for writing keeps its contents; the figure is
    drawn and the summary says the numbers were not written."""
    _, path = demo_long
    copy = tmp_path / "busy.h5"
    shutil.copy(path, copy)
    with h5py.File(copy, "r"):  # HDF5 refuses a second, writing open
        text, figures = report.make_report(copy, tmp_path / "out")
    _assert_png(figures["order_map"])
    assert "order map numbers not written into" in text
    with h5py.File(copy, "r") as f:
        assert "orders" not in f
