"""``rattle report ARCHIVE.h5`` for a study archive: rattle metrics against the varied
parameters, mean and spread (standard deviation) over each design point's ensemble.

Figures: one per varied parameter, ``study_PARAM.png``, with a row of panels per metric
(impact count, peak force, RMS force, rattle power) and a line per backlash pair; a
``summary.md`` table of the ensemble means; and the global sensitivity of every rattle
metric to the varied parameters, a table in ``summary.md`` and ``sensitivity.png``.

Global sensitivity: partial rank correlation coefficients (PRCC)
-----------------------------------------------------------------
For each metric (``PAIR.METRIC``, its ensemble mean per design point) and each numeric
varied parameter, :func:`prcc` ranks the points of every column (ties get their mean
rank), removes from the parameter's ranks and from the metric's ranks their linear
regression on the ranks of the other parameters, and correlates the two residuals. The
value is in [-1, 1]; its sign is the direction of the effect (+: the metric grows with
the parameter). A p-value (t test with n - 2 - (d - 1) degrees of freedom) marks the
values that noise alone would hardly give (``*``: p < 0.05).

Why this method: the designs a study has are grids, lists and space-filling samples
(lhs, sobol, halton); for all of them, with enough points, PRCC is honest and cheap: it
needs no special design (Sobol variance indices need a Saltelli design of N (2d + 2)
runs, expensive with rattle models), it does not assume a linear response, only a
monotonic one (impact counts and forces against backlash or inertia are close to that),
it does not depend on the parameters' units, and it separates the parameters even when a
list design varies them together (correlated columns), where a plain rank correlation
would give each the other's effect. What it cannot see: a response that rises then
falls (non-monotonic, its PRCC is near 0) and interactions between parameters; the
figures per parameter show the first. Ensemble means are used, so the run-to-run chaos
of rattle impacts is averaged out first.

Rule: the sensitivity is skipped, with a note in ``summary.md``, when fewer than two
numeric parameters are varied (the figure of the one parameter says it all), or when the
design has fewer than ``max(MIN_POINTS, d + 3)`` points with a finite metric
(``MIN_POINTS`` = 10; d + 3 leaves the partial regressions at least one degree of freedom
beyond the correlation).
"""
from pathlib import Path

import numpy as np

from ..core.errors import RattleError

#: fewest design points for a sensitivity (and at least d + 3 for d parameters)
MIN_POINTS = 10

METRICS = (("impacts", "impacts", "1"), ("force_peak", "peak force", "N"),
           ("force_rms", "RMS force", "N"), ("rattle_power", "rattle power", "W"))


def _varied(path):
    import h5py

    from ..core.reading import units_of

    with h5py.File(path, "r") as f:
        if "study/points" not in f:
            return {}
        g = f["study/points"]
        return {name: units_of(g[name]) for name in g if name != "point"}


def _pairs(summary):
    return sorted({k.partition(".")[0] for k in summary
                   if k.endswith(".impacts") and not k.startswith("final.")} |
                  {k.partition(".")[0] for k in summary if k == "final.impacts"})


def ensemble_stats(summary, column):
    """Mean and standard deviation of ``column`` per design point (successful runs)."""
    ok = np.asarray(summary["status"]).astype(str) == "ok"
    point = np.asarray(summary["point"])
    values = np.asarray(summary[column], dtype=float)
    pts = np.unique(point)
    mean = np.array([np.nanmean(values[(point == p) & ok]) if np.any((point == p) & ok)
                     else np.nan for p in pts])
    std = np.array([np.nanstd(values[(point == p) & ok]) if np.any((point == p) & ok)
                    else np.nan for p in pts])
    return pts, mean, std


def _point_values(summary, param):
    point = np.asarray(summary["point"])
    vals = np.asarray(summary[param])
    pts = np.unique(point)
    return np.array([vals[point == p][0] for p in pts], dtype=float)


def prcc(X, y):
    """Partial rank correlation of ``y`` (n,) with each column of ``X`` (n, d).

    Returns (coefficients, p-values), each (d,): column j's ranks and y's ranks are freed
    of their linear regression (with intercept) on the ranks of the other columns, and the
    residuals correlated. A constant column, or a constant y, gives NaN.
    """
    from scipy import stats

    X = np.asarray(X, dtype=float)
    y = np.asarray(y, dtype=float)
    n, d = X.shape
    R = np.column_stack([stats.rankdata(X[:, j]) for j in range(d)])
    ry = stats.rankdata(y)
    coef = np.full(d, np.nan)
    pval = np.full(d, np.nan)
    dof = n - 2 - (d - 1)
    for j in range(d):
        A = np.column_stack([np.ones(n), np.delete(R, j, axis=1)])
        res_x = R[:, j] - A @ np.linalg.lstsq(A, R[:, j], rcond=None)[0]
        res_y = ry - A @ np.linalg.lstsq(A, ry, rcond=None)[0]
        sx, sy = np.sqrt(res_x @ res_x), np.sqrt(res_y @ res_y)
        if sx <= 1e-9 * n or sy <= 1e-9 * n:
            continue
        r = float(np.clip(res_x @ res_y / (sx * sy), -1.0, 1.0))
        coef[j] = r
        if dof > 0:
            t = r * np.sqrt(dof / max(1.0 - r * r, 1e-300))
            pval[j] = float(2 * stats.t.sf(abs(t), dof))
    return coef, pval


def sensitivity(summary, params, pairs):
    """PRCC of every ``PAIR.METRIC`` ensemble mean against the numeric varied ``params``.

    Returns (rows, note): rows [(metric column, coefficients (d,), p-values (d,), n)], and
    None, or ([], the reason it was skipped) per the rule of the module docstring.
    """
    d = len(params)
    if d < 2:
        return [], (f"sensitivity skipped: {d} numeric varied parameter(s); it needs two or "
                    f"more (the figure per parameter shows a single one)")
    try:
        import scipy.stats  # noqa: F401
    except ImportError:
        return [], "sensitivity skipped: it needs scipy (pip install scipy)"
    X = np.column_stack([_point_values(summary, p) for p in params])
    need = max(MIN_POINTS, d + 3)
    rows, most = [], 0
    for pair in pairs:
        for metric, _, _ in METRICS:
            col = f"{pair}.{metric}"
            if col not in summary:
                continue
            _, mean, _ = ensemble_stats(summary, col)
            ok = np.isfinite(mean) & np.all(np.isfinite(X), axis=1)
            most = max(most, int(ok.sum()))
            if ok.sum() < need:
                continue
            coef, pval = prcc(X[ok], mean[ok])
            rows.append((col, coef, pval, int(ok.sum())))
    if not rows:
        return [], (f"sensitivity skipped: {most} design point(s) with a finite metric; "
                    f"it needs at least max({MIN_POINTS}, d + 3) = {need} for d = {d} "
                    f"parameters")
    return rows, None


def _numeric_params(summary, varied):
    out = []
    for p in varied:
        try:
            np.asarray(summary[p], dtype=float)
        except (TypeError, ValueError):
            continue
        out.append(p)
    return out


def _sensitivity_figure(rows, params, title, out):
    from matplotlib.figure import Figure
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    C = np.array([r[1] for r in rows])
    fig = Figure(figsize=(2.2 + 1.3 * len(params), 1.2 + 0.35 * len(rows)))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    im = ax.imshow(np.ma.masked_invalid(C), cmap="RdBu_r", vmin=-1, vmax=1, aspect="auto")
    ax.set_xticks(range(len(params)), params, rotation=20, ha="right", fontsize=8)
    ax.set_yticks(range(len(rows)), [r[0] for r in rows], fontsize=8)
    for i, (_, coef, pval, _) in enumerate(rows):
        for j, c in enumerate(coef):
            mark = "*" if np.isfinite(pval[j]) and pval[j] < 0.05 else ""
            ax.text(j, i, "-" if not np.isfinite(c) else f"{c:+.2f}{mark}", ha="center",
                    va="center", fontsize=7, color="white" if abs(c) > 0.6 else "black")
    fig.colorbar(im, ax=ax, label="PRCC")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def make_study_report(path, outdir=None):
    """Write the figures and summary.md of a study archive; return (text, {name: path})."""
    from ..post.report import make_folder, report_folder, require_matplotlib
    from .sweep import load_summary

    path = Path(path)
    require_matplotlib()
    summary = load_summary(path)
    varied = _varied(path)
    if not varied:
        raise RattleError(f"{path}: the study varies no parameter, nothing to plot")
    pairs = _pairs(summary)
    outdir = make_folder(report_folder(path, outdir))
    import h5py

    with h5py.File(path, "r") as f:
        design = str(f["study"].attrs.get("design", "grid")) if "study" in f else "grid"
    from .report_plots import draw_parameter
    from .report_units import display_units, header

    units = display_units(path, varied)
    n_ens = int(np.max(summary["member"])) + 1 if "member" in summary else 1
    stats = {"x": lambda p: _point_values(summary, p),
             "mean_std": lambda col: ensemble_stats(summary, col)[1:] if col in summary
             else None}
    figures = {}
    for param in varied:
        others = [p for p in varied if p != param]
        out = outdir / f"study_{param.replace('.', '_')}.png"
        title = (f"{path.stem}: rattle metrics vs {param} (mean and standard deviation over "
                 f"{n_ens} runs per point)")
        figures[param] = draw_parameter(summary, param, others, units, pairs, METRICS,
                                        design, stats, title, out)
    lines = [f"# rattle report: study {path.stem}", "",
             f"- archive: `{path}`, {len(summary['run_id'])} runs, "
             f"{int(np.sum(np.asarray(summary['status']).astype(str) == 'ok'))} ok", ""]
    shown = [m for m in METRICS if m[0] in ("impacts", "force_rms")]
    head = [header(p, units[p][0]) for p in varied] + \
        [header(f"{p} {m}", u) for p in pairs for m, _, u in shown]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "---|" * len(head))
    xs = {p: _point_values(summary, p) / units[p][1] for p in varied}
    stats_of = {(p, m): ensemble_stats(summary, f"{p}.{m}")[1:]
                for p in pairs for m, _, _ in shown if f"{p}.{m}" in summary}
    for i in range(len(next(iter(xs.values())))):
        row = [f"{xs[p][i]:.4g}" for p in varied]
        for p in pairs:
            for m, _, _ in shown:
                mean, std = stats_of.get((p, m), (np.full(i + 1, np.nan),) * 2)
                row.append(f"{mean[i]:.4g} +- {std[i]:.2g}")
        lines.append("| " + " | ".join(row) + " |")
    lines.append("")
    lines.append(f"Mean +- standard deviation over the {n_ens} runs of each design point; "
                 f"the parameters in the units the study states (the archive holds SI).")
    params = _numeric_params(summary, varied)
    rows, note = sensitivity(summary, params, pairs)
    lines += ["", "## Global sensitivity (partial rank correlation, PRCC)", ""]
    if note:
        lines.append(note)
    else:
        lines.append(f"PRCC of each metric's ensemble mean with each parameter, over "
                     f"{max(r[3] for r in rows)} design points ({design} design; PRCC is "
                     f"dimensionless, in [-1, 1]): sign = "
                     f"direction, |value| near 1 = strong monotonic effect with the other "
                     f"parameters' effects removed; * p < 0.05. Blind to non-monotonic "
                     f"effects and interactions (see rattle.studies.report).")
        lines += ["", "| metric | " + " | ".join(params) + " |",
                  "|---|" + "---|" * len(params)]
        for col, coef, pval, _ in rows:
            cells = ["-" if not np.isfinite(c) else
                     f"{c:+.2f}{'*' if np.isfinite(q) and q < 0.05 else ''}"
                     for c, q in zip(coef, pval)]
            lines.append(f"| {col} | " + " | ".join(cells) + " |")
        out = outdir / "sensitivity.png"
        _sensitivity_figure(rows, params, f"{path.stem}: PRCC of the rattle metrics "
                                          f"(* p < 0.05)", out)
        figures["sensitivity"] = out
    lines += ["", "## Figures", ""]
    lines += [f"- ![{p}]({f.name})" for p, f in figures.items()]
    text = "\n".join(lines) + "\n"
    (outdir / "summary.md").write_text(text)
    return text, figures


def is_study_archive(path):
    import h5py

    try:
        with h5py.File(path, "r") as f:
            return str(f.attrs.get("format", "")).startswith("rattle-study")
    except OSError:
        return False
