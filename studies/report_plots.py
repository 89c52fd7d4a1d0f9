"""The figure per varied parameter of a study report (``study_PARAM.png``): each rattle
metric (rows) of each backlash pair against the parameter, in the parameter's own unit
(studies/report_units.py), ensemble mean and standard deviation.

- One varied parameter on a grid: one line per pair, in one panel per metric.
- Two varied parameters on a grid: one column per pair, and in each panel one line per
  level of the other parameter (its value in the legend, in its unit), so that the levels
  are not pooled as identical dots.
- Any other design (lhs, sobol, halton, list, or three and more parameters): the points
  as points, not joined (they vary several parameters at once), one panel per metric.
"""
import numpy as np


def _label(metric_label, unit):
    return f"{metric_label} ({unit})"


def _levels(values):
    return np.unique(values[np.isfinite(values)])


def draw_parameter(summary, param, others, units, pairs, metrics, design, stats, title, out):
    """Write ``out`` (PNG): the metrics vs ``param`` (see the module docstring). ``others``:
    the other varied parameters; ``units`` {param: (unit, SI per unit)}; ``stats(col)``
    gives (point values of param..., mean, std) as studies.report does; ``metrics``:
    (key, label, unit)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    x_of = stats["x"]
    unit, k = units[param]
    x = x_of(param) / k
    grid2 = design == "grid" and len(others) == 1
    if grid2:  # a column per pair, a row per metric
        fig = Figure(figsize=(4.6 * len(pairs) + 1.2, 2.3 * len(metrics) + 1.0),
                     layout="constrained")
        grid = np.array(fig.subplots(len(metrics), len(pairs), squeeze=False, sharex=True))
        cells = [(grid[r, c], m, pair) for r, m in enumerate(metrics)
                 for c, pair in enumerate(pairs)]
        firsts, bottoms = grid[0], grid[-1]
    else:  # the metrics in a 2 x 2 grid, a line (or points) per pair
        fig = Figure(figsize=(11, 7.4), layout="constrained")
        grid = np.array(fig.subplots(2, (len(metrics) + 1) // 2, squeeze=False)).ravel()
        cells = [(ax, m, None) for ax, m in zip(grid, metrics)]
        firsts, bottoms = grid[:1], grid
    FigureCanvasAgg(fig)
    for ax, (metric, label, munit), pair in cells:
        if grid2:
            _by_level(ax, stats, x, pair, metric, others[0], units)
            if ax in firsts:
                ax.set_title(pair, fontsize=10)
        else:
            _by_pair(ax, stats, x, pairs, metric, joined=design == "grid" and not others)
        ax.set_ylabel(_label(label, munit), fontsize=9)
        ax.grid(alpha=0.3)
    for ax in bottoms:
        ax.set_xlabel(_label(param, unit))
    for ax in firsts:
        ax.legend(fontsize=7, title=_legend_title(grid2, others, units), title_fontsize=7)
    from ..post.transient import fit_title

    fit_title(fig, title, fontsize=11)
    fig.savefig(out, dpi=110)
    return out


def _legend_title(grid2, others, units):
    if not grid2:
        return None
    unit = units[others[0]][0]
    return f"{others[0]} ({unit})"


def _by_pair(ax, stats, x, pairs, metric, joined):
    order = np.argsort(x)
    for pair in pairs:
        col = f"{pair}.{metric}"
        got = stats["mean_std"](col)
        if got is None:
            continue
        mean, std = got
        ax.errorbar(x[order], mean[order], yerr=std[order], marker="o", capsize=3,
                    label=pair, linestyle="-" if joined else "none")


def _by_level(ax, stats, x, pair, metric, other, units):
    got = stats["mean_std"](f"{pair}.{metric}")
    if got is None:
        return
    mean, std = got
    unit, k = units[other]
    level = stats["x"](other) / k
    from matplotlib import colormaps

    levels = _levels(level)
    cmap = colormaps["viridis"]
    for i, v in enumerate(levels):
        m = np.isclose(level, v, rtol=1e-9, atol=0.0)
        order = np.argsort(x[m])
        colour = cmap(0.1 + 0.8 * i / max(len(levels) - 1, 1))
        ax.errorbar(x[m][order], mean[m][order], yerr=std[m][order], marker="o", ms=4,
                    capsize=3, color=colour, label=f"{v:.4g}")
