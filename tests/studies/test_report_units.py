"""A study report shows each varied parameter in its own unit (studies/report_units.py)
and a two-parameter grid as one line per level of the other (studies/report_plots.py)."""
import h5py
import numpy as np
import pytest

from rattle.studies.report_units import display_units, factor, first_unit, unit_of_text

STUDY = """
rattle_study: 1
name: s
model: demo
vary:
  rattle2.backlash: [0.06 mm, 0.08 mm]
  idler.J: {linspace: [4.0e-4 kg m^2, 9.0e-4 kg m^2], num: 3}
  clutch.k: [500, 600]
  gear: [1, 2]
"""
MODEL = """
rattle: 1
parameters: {gear: 1}
blocks:
  clutch: {type: spring_damper, k: 600 N m/deg, connect: {a: a, b: b}}
"""


def test_units_of_texts_and_nodes():
    assert unit_of_text("0.06 mm") == "mm" and unit_of_text("4.0e-4 kg m^2") == "kg m^2"
    assert unit_of_text("12") is None and unit_of_text(12) is None
    assert first_unit({"linspace": ["1 rpm", "2 rpm"], "num": 3}) == "rpm"
    assert factor("mm", "m") == pytest.approx(1e-3)
    assert factor("degC", "K") is None  # an offset, not a factor: stays SI


def test_display_units_from_the_study_then_the_model_then_si(tmp_path):
    path = tmp_path / "a.h5"
    with h5py.File(path, "w") as f:
        g = f.create_group("study")
        g["yaml"] = STUDY
        g["model_yaml"] = MODEL
    got = display_units(path, {"rattle2.backlash": "m", "idler.J": "kg m^2",
                               "clutch.k": "N m/rad", "gear": "1"})
    assert got["rattle2.backlash"] == ("mm", pytest.approx(1e-3))
    assert got["idler.J"] == ("kg m^2", pytest.approx(1.0))
    # not stated in the study: the model's own unit
    assert got["clutch.k"][0] == "N m/deg"
    assert got["clutch.k"][1] == pytest.approx(180 / np.pi)
    assert got["gear"] == ("1", 1.0)


def test_two_parameter_grid_draws_a_line_per_level(tmp_path):
    pytest.importorskip("matplotlib")
    from matplotlib.figure import Figure

    from rattle.studies.report_plots import draw_parameter

    b = np.repeat([0.06e-3, 0.08e-3, 0.1e-3, 0.12e-3], 3)
    J = np.tile([4e-4, 6.5e-4, 9e-4], 4)
    mean = b * 1e5 + J * 1e4
    stats = {"x": {"b": b, "J": J}.get, "mean_std": lambda col: (mean, 0.1 * mean)}
    units = {"b": ("mm", 1e-3), "J": ("kg m^2", 1.0)}
    metrics = (("impacts", "impacts", "1"), ("force_rms", "RMS force", "N"))
    kept = []
    real = Figure.savefig
    Figure.savefig = lambda self, *a, **k: (kept.append(self), real(self, *a, **k))[1]
    try:
        draw_parameter(None, "b", ["J"], units, ["rattle2", "final"], metrics, "grid", stats,
                       "s: rattle metrics vs b", tmp_path / "b.png")
    finally:
        Figure.savefig = real
    fig = kept[0]
    axes = fig.axes
    assert len(axes) == 4  # 2 metrics x 2 pairs
    ax = axes[0]
    assert ax.get_title() == "rattle2"
    assert len(ax.get_lines()) >= 3  # one line per level of J (errorbar adds caps)
    legend = ax.get_legend()
    assert [t.get_text() for t in legend.get_texts()] == ["0.0004", "0.00065", "0.0009"]
    assert legend.get_title().get_text() == "J (kg m^2)"
    assert axes[-1].get_xlabel() == "b (mm)" and axes[0].get_ylabel() == "impacts (1)"
    # each level's line holds its 4 backlash values, in mm
    xs = sorted(float(x) for x in ax.containers[0].lines[0].get_xdata())
    assert xs == pytest.approx([0.06, 0.08, 0.1, 0.12])
