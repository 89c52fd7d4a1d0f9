"""rattle campbell --plot: what the figure shows is computed (post/campbell_plot.py): the
frequency range from the orders' reach, --fmax and --log, the modes drawn, colours that do
not repeat, the order labels where the lines leave the plot, the crossings' speeds."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from rattle.post.campbell import Campbell, crossings
from rattle.post import campbell_plot as cp

RPM = 30 / math.pi


def diagram(f_n, dominant, orders=(2.0, 4.0)):
    """A synthetic Campbell over 1000..6000 rpm with the given (speed, mode) f_n."""
    omega = np.linspace(1000.0, 6000.0, f_n.shape[0]) / RPM
    return Campbell(model=SimpleNamespace(name="synthetic"), body="fly", omega=omega,
                    f_n=f_n, f_d=f_n, zeta=np.full_like(f_n, 0.05),
                    orders=np.array(orders), crossings=crossings(omega, f_n, orders),
                    dominant=list(dominant))


def three_modes():
    n = 11
    return diagram(np.stack([np.full(n, 4.0), np.full(n, 120.0), np.full(n, 9000.0)], 1),
                   ["halfshafts", "clutch", "mesh2"])


def test_the_range_is_the_orders_reach_with_a_margin_and_fmax_sets_it():
    res = three_modes()
    reach = 4.0 * 6000 / 60  # order 4 at 6000 rpm: 400 Hz
    assert cp.frequency_limits(res) == (0.0, pytest.approx(reach * cp.FMAX_MARGIN))
    assert cp.frequency_limits(res, fmax=20e3) == (0.0, 20e3)
    lo, hi = cp.frequency_limits(res, fmax=20e3, log=True)
    assert hi == 20e3 and lo == pytest.approx(2.0)  # half the lowest mode (4 Hz)
    # the 9 kHz mesh mode is outside the default range, inside --fmax 20kHz
    assert cp.modes_in_range(res, *cp.frequency_limits(res)) == [0, 1]
    assert cp.modes_in_range(res, 0.0, 20e3) == [0, 1, 2]


def test_order_lines_are_labelled_where_they_leave_the_plot():
    res = three_modes()
    top = 150.0  # order 2 reaches 200 Hz at 6000 rpm: leaves through the top at 4500 rpm
    pts = cp.order_label_points(res, top)
    assert pts[0][2] == "top" and pts[0][0] == pytest.approx(4500.0) and pts[0][1] == top
    assert pts[1][0] == pytest.approx(2250.0)
    pts = cp.order_label_points(res, 1000.0)  # both end inside: labelled at the right end
    assert [p[2] for p in pts] == ["right", "right"]
    assert pts[1][1] == pytest.approx(400.0) and pts[1][0] == pytest.approx(6000.0)


@pytest.mark.parametrize("n", [3, 10, 11, 20, 25, 40, 41, 60])
def test_colours_do_not_repeat(n):
    pytest.importorskip("matplotlib")
    c = cp.colours(n)
    assert len(c) == n and len({tuple(np.round(x, 6)) for x in c}) == n


def test_modes_are_labelled_by_their_dominant_block_and_the_figure_is_drawn(tmp_path):
    pytest.importorskip("matplotlib")
    res = three_modes()
    assert cp.mode_label(res, 1) == "mode 2: clutch, 120 Hz"
    png = tmp_path / "c.png"
    fig = _drawn(res, png)
    ax = fig.axes[0]
    assert ax.get_ylim() == pytest.approx((0.0, 480.0))
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend == ["mode 1: halfshafts, 4 Hz", "mode 2: clutch, 120 Hz",
                      "crossing (engine speed)"]
    assert "1 mode(s) outside 0-480 Hz" in ax.get_legend().get_title().get_text()
    texts = [t.get_text() for t in ax.texts]
    assert "order 2" in texts and "order 4" in texts
    # 120 Hz meets order 2 at 3600 rpm and order 4 at 1800 rpm: labelled with the speed
    assert "3600" in texts and "1800" in texts
    assert png.stat().st_size > 10_000


def _drawn(res, png, **kw):
    """Draw, keeping the figure for inspection."""
    from matplotlib.figure import Figure

    kept = []
    real = Figure.savefig

    def keep(self, *a, **k):
        kept.append(self)
        return real(self, *a, **k)

    Figure.savefig = keep
    try:
        cp.draw(res, png, **kw)
    finally:
        Figure.savefig = real
    return kept[0]


def test_log_axis(tmp_path):
    pytest.importorskip("matplotlib")
    ax = _drawn(three_modes(), tmp_path / "c.png", fmax=2e4, log=True).axes[0]
    assert ax.get_yscale() == "log" and ax.get_ylim()[1] == pytest.approx(2e4)
    assert len(ax.get_legend().get_texts()) == 4  # 3 modes + the crossings


def test_cli_fmax_is_checked(capsys):
    from rattle.cli import main

    assert main(["campbell", "demo", "--speed", "800rpm..6000rpm", "--fmax", "-3 Hz"]) == 2
    err = capsys.readouterr().err
    assert "--fmax" in err and "Traceback" not in err
