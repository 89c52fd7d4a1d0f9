"""rattle report of a transient (post/transient.py): a speed that goes up and down is
recognised, its order map and metrics are drawn against time; titles fit their figure."""
import numpy as np
import pytest

from rattle.post.transient import TURN_BACK, fit_title, is_transient


def test_a_run_up_with_ripple_is_not_a_transient_a_tip_in_out_is():
    t = np.linspace(0, 1, 40)
    run_up = 1000 + 2000 * t + 0.02 * 2000 * np.sin(40 * t)  # ripple below TURN_BACK
    assert not is_transient(run_up)
    assert not is_transient(run_up[::-1])  # a coast-down
    tip = 1500 + 300 * np.sin(np.pi * t) + 50 * (t > 0.6)  # up, then down
    assert is_transient(tip)
    assert not is_transient([1500, 1500, 1500]) and not is_transient([1, 2])
    # the threshold: a step back of just over TURN_BACK of the range counts
    span = 100.0
    s = np.array([0, 50, 50 - 1.01 * TURN_BACK * span, span])
    assert is_transient(s)
    s = np.array([0, 50, 50 - 0.99 * TURN_BACK * span, span])
    assert not is_transient(s)


@pytest.mark.parametrize("width", [4.0, 6.0, 12.0])
def test_a_long_title_is_wrapped_to_the_figure_width(width, tmp_path):
    pytest.importorskip("matplotlib")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, 3))
    FigureCanvasAgg(fig)
    fig.subplots()
    text = ("one_pair: rattle metrics per window (one per revolution of flywheel) vs engine "
            "speed, 10 speed bins: mean, quartiles")
    fit_title(fig, text)
    fig.savefig(tmp_path / "t.png")
    title = fig._suptitle
    box = title.get_window_extent(fig.canvas.get_renderer())
    assert box.x0 >= 0 and box.x1 <= width * fig.dpi  # inside the figure
    assert title.get_text().replace("\n", " ") == text


def test_the_tip_in_report_draws_against_time(tmp_path):
    """A short tip-in of the demo: throttle-like torque step up then down."""
    pytest.importorskip("matplotlib")
    from rattle.core.model import load_model
    from rattle.core.run import simulate
    from rattle.models import builtin
    from rattle.post import report

    path = tmp_path / "demo.h5"
    simulate(load_model(builtin("demo"), overrides=["scenario.t_end=0.05"]), out=path)
    text, figures = report.make_report(path, tmp_path / "out")
    assert "metrics_vs_time" in figures  # the demo's 50 ms go up and back down
    assert "rattle metrics per window vs time" in text
