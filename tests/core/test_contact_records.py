"""Contact records: every entry and exit of a clearance element, its peak force, and which
entries are impacts (rattle.core.impacts, the records in the result file, the metrics)."""
import math

import numpy as np
import pytest

from conftest import run_text
from rattle import load
from rattle.core import impacts
from rattle.post.metrics import pair_metrics, windowed_metrics

# A gear between two fixed flanks (the driver is the housing), no drag, no damping: it flies
# across the gap at constant speed, and each contact is half a period of the contact spring.
J, RB, K, B = 7.0e-4, 0.045, 1.5e8, 1.0e-4
M_EQ = J / RB ** 2  # kg
BOUNCE = f"""
rattle: 1
name: bounce
blocks:
  housing: {{type: ground}}
  gear: {{type: inertia, J: {J}}}
  mesh:
    type: gear_mesh
    connect: {{a: housing, b: gear}}
    base_radius_a: 0.03
    base_radius_b: {RB}
    k: {K}
    c: 0
    backlash: {B}
initial: {{gear: {{omega: @omega@}}}}
scenario: {{t_end: 0.01, sample_rate: 1000}}
solver: {{rtol: 1e-10}}
"""


def closed_form(V, t_end):
    """Entries and exits of the undamped bounce from X = 0 with Xdot = V > 0: flights of
    b / V across the gap (b / (2 V) for the first), contacts of pi sqrt(m_eq / k) in which
    the velocity reverses; the peak force V sqrt(k m_eq)."""
    t_c = math.pi * math.sqrt(M_EQ / K)
    rows, t, flank = [], B / 2 / V, 1
    while t < t_end:
        rows.append((t, flank * V, t + t_c, -flank * V, flank))
        t += t_c + B / V
        flank = -flank
    return rows


@pytest.fixture(scope="module")
def bounce():
    omega = -0.05 / RB  # X = -R_b theta_b: Xdot = +0.05 m/s, towards the drive flank
    return run_text(BOUNCE.replace("@omega@", repr(omega))), 0.05


def test_every_entry_and_exit_at_the_closed_form_times(bounce):
    res, V = bounce
    ev = res.events["mesh"]
    want = closed_form(V, 0.01)
    assert len(want) >= 4
    # the last contact may still be closed at the end (exit time NaN); the others are whole
    assert len(ev["time"]) == len(want)
    for k, (t_in, v_in, t_out, v_out, flank) in enumerate(want):
        assert ev["flank"][k] == flank
        assert ev["time"][k] == pytest.approx(t_in, rel=1e-7)
        assert ev["velocity"][k] == pytest.approx(v_in, rel=1e-6)
        if t_out < 0.01:
            assert ev["exit_time"][k] == pytest.approx(t_out, rel=1e-7)
            assert ev["exit_velocity"][k] == pytest.approx(v_out, rel=1e-5)
        else:
            assert math.isnan(ev["exit_time"][k])


def test_peak_force_of_each_contact(bounce):
    """Undamped contact: F_peak = k * (V / omega_c) = V sqrt(k m_eq), from the step ends and
    the parabola through the largest three."""
    res, V = bounce
    ev = res.events["mesh"]
    whole = np.isfinite(ev["exit_time"])
    assert whole.sum() >= 3
    np.testing.assert_allclose(ev["peak_force"][whole], V * math.sqrt(K * M_EQ), rtol=2e-7)
    # at the default tolerance (fewer steps per contact) the parabola keeps it to 6e-5
    default = run_text(BOUNCE.replace("@omega@", repr(-V / RB)).replace("rtol: 1e-10", ""))
    ev = default.events["mesh"]
    whole = np.isfinite(ev["exit_time"])
    np.testing.assert_allclose(ev["peak_force"][whole], V * math.sqrt(K * M_EQ), rtol=2e-4)


def test_counts_and_threshold(bounce):
    res, V = bounce
    ev = res.events["mesh"]
    energy = 0.5 * M_EQ * V ** 2
    assert ev["m_eq"] == pytest.approx(M_EQ, rel=1e-12)
    assert ev["entries_drive"] + ev["entries_coast"] == len(ev["time"])
    assert ev["impacts_drive"] == ev["entries_drive"] and ev["impacts_coast"] == ev["entries_coast"]
    # above the impact's energy every entry is a mere contact
    c = impacts.counts(ev, M_EQ, 1.01 * energy)
    assert c["impacts_drive"] == c["impacts_coast"] == 0
    assert c["entries_drive"] == ev["entries_drive"]
    assert impacts.counts(ev, M_EQ, 0.99 * energy)["impacts_drive"] == ev["entries_drive"]


def test_a_contact_closed_at_the_start_is_a_record_but_not_an_entry():
    # X = +b/2 + 1e-6 m (in contact), moving out of it
    theta = -(B / 2 + 1e-6) / RB
    text = BOUNCE.replace("{gear: {omega: @omega@}}",
                          f"{{gear: {{theta: {theta!r}, omega: {0.05 / RB!r}}}}}")
    ev = run_text(text).events["mesh"]
    assert ev["time"][0] == 0.0 and math.isnan(ev["velocity"][0])
    assert ev["exit_time"][0] > 0.0 and ev["flank"][0] == 1
    only = impacts.entries(ev)
    assert len(only["time"]) == len(ev["time"]) - 1 == ev["entries_drive"] + ev["entries_coast"]
    assert np.isfinite(only["velocity"]).all()


def test_threshold_setting_reaches_the_file(tmp_path):
    """solver.impact_energy is the threshold of the counts in memory, in the file and in
    the metrics of the loaded file."""
    omega = -0.05 / RB
    path = tmp_path / "b.h5"
    text = BOUNCE.replace("@omega@", repr(omega)).replace("rtol: 1e-10",
                                                           "rtol: 1e-10, impact_energy: 1 J")
    res = run_text(text, out=path)
    back = load(path)
    ev = back.events["mesh"]
    assert ev["impact_energy_threshold"] == 1.0
    assert ev["impacts_drive"] == ev["impacts_coast"] == 0 < ev["entries_drive"]
    mem, disk = pair_metrics(res)["mesh"], pair_metrics(back)["mesh"]
    assert disk["impacts"] == mem["impacts"] == 0
    assert disk["entries"] == mem["entries"] == ev["entries_drive"] + ev["entries_coast"]
    for key, value in mem.items():
        assert disk[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key
    w_mem = windowed_metrics(res, window=0.002)["mesh"]
    w_disk = windowed_metrics(back, window=0.002)["mesh"]
    np.testing.assert_allclose(w_disk["entries"], w_mem["entries"])
    assert w_mem["entries"].sum() == mem["entries"]


@pytest.mark.parametrize("whole_read, block", [(True, None), (False, None), (False, 7)])
def test_rattle_run_stores_the_windowed_metrics(tmp_path, monkeypatch, whole_read, block):
    """The file of ``rattle run`` holds the metrics per window, equal to those computed from
    the loaded file, with units; the engine speed of each window is the mean of the
    driven body's speed. Signals read whole, or a block at a time (7 samples: every
    window's RMS, deviation and impulse combined over many blocks): the same numbers."""
    import h5py

    from rattle.cli import main
    from rattle.models import builtin
    from rattle.post import metrics

    if not whole_read:
        monkeypatch.setattr(metrics, "WHOLE_READ", 0)
    if block is not None:
        monkeypatch.setattr(metrics, "READ_BLOCK", block)

    out = tmp_path / "demo.h5"
    assert main(["run", str(builtin("demo")), "-o", str(out), "--quiet", "--t-end", "0.05"]) == 0
    back = load(out)
    with h5py.File(out, "r") as f:
        g = f["metrics"]
        t_start, t_end = g["t_start"][()], g["t_end"][()]
        assert len(t_start) == 20 and t_end[-1] == pytest.approx(back.time[-1])
        assert g["engine_speed"].attrs["units"] == "rad/s"
        np.testing.assert_array_equal(g["window"][()], np.arange(20))  # the coordinate
        np.testing.assert_array_equal(back.metrics["window"]["t_end"], t_end)
        for pair in back.events:
            assert g[pair]["impact_rate"].attrs["units"] == "1/s"
            want = windowed_metrics(back, window=t_end[0] - t_start[0])[pair]
            for key in ("impacts", "entries", "force_rms", "force_peak", "rattle_power"):
                np.testing.assert_allclose(g[pair][key][()], want[key], rtol=1e-12)
                np.testing.assert_array_equal(back.metrics[pair][key], g[pair][key][()])
            assert g[pair]["impacts"][()].sum() == back.events[pair]["impacts_drive"] + \
                back.events[pair]["impacts_coast"]
        # the mean speed of the flywheel (the demo's engine body) over each window
        assert g["engine_speed"].attrs["body"] == "flywheel"
        theta = back.states["flywheel.theta"]
        want = np.diff(np.interp(np.r_[t_start, t_end[-1]], back.time, theta)) / (t_end - t_start)
        np.testing.assert_allclose(g["engine_speed"][()], want, rtol=1e-12)


def test_a_report_of_a_run_that_starts_in_contact(tmp_path):
    """A contact closed at the start has no entry velocity (NaN): the report's histogram of
    impact velocities takes the impacts only."""
    pytest.importorskip("matplotlib")
    from rattle.post.report import make_report

    theta = -(B / 2 + 1e-6) / RB
    text = BOUNCE.replace("{gear: {omega: @omega@}}",
                          f"{{gear: {{theta: {theta!r}, omega: {0.05 / RB!r}}}}}")
    path = tmp_path / "start.h5"
    run_text(text, out=path)
    summary, figures = make_report(path, tmp_path / "rep")
    assert figures["impact_velocity"].stat().st_size > 0
    assert "mesh" in summary


def test_a_mesh_without_backlash_has_no_contact_records():
    """b = 0: no gap, so no entries or exits, and no time booked on a flank, though the
    mesh force changes sign."""
    text = (BOUNCE.replace(f"backlash: {B}", "backlash: 0")
            .replace("{gear: {omega: @omega@}}", f"{{gear: {{omega: {0.05 / RB!r}}}}}"))
    res = run_text(text)
    ev = res.events["mesh"]
    assert len(ev["time"]) == 0
    assert ev["time_contact_drive"] == ev["time_contact_coast"] == 0.0
    F = res.signals["mesh.force"]
    assert F.max() > 0 > F.min()


def test_a_file_of_the_format_before_contact_records(tmp_path):
    """rattle-result/2 held impacts only (time, flank, velocity): all its events count as
    impacts, and there is no contact peak force."""
    import h5py

    omega = -0.05 / RB
    path = tmp_path / "old.h5"
    run_text(BOUNCE.replace("@omega@", repr(omega)), out=path)
    with h5py.File(path, "r+") as f:
        f.attrs["format"] = "rattle-result/2"
        g = f["events/mesh"]
        for name in ("exit_time", "exit_velocity", "peak_force"):
            del g[name]
        for name in ("impact_energy_threshold", "entries_drive", "entries_coast"):
            del g.attrs[name]
    old = pair_metrics(load(path), e_min=None)["mesh"]
    assert old["impacts"] == old["entries"] > 0
    assert math.isnan(old["contact_force_peak"])
    # a threshold given by the caller applies all the same
    assert pair_metrics(load(path), e_min=1.0)["mesh"]["impacts"] == 0
