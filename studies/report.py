"""``rattle report ARCHIVE.h5`` for a study archive: rattle metrics against the varied
parameters, mean and spread (standard deviation) over each design point's ensemble.

Figures: one per varied parameter, ``study_PARAM.png``, with a row of panels per metric
(impact count, peak force, RMS force, rattle power) and a line per backlash pair; and a
``summary.md`` table of the ensemble means.
"""
from pathlib import Path

import numpy as np

from ..core.errors import RattleError

METRICS = (("impacts", "impacts", "1"), ("force_peak", "peak force", "N"),
           ("force_rms", "RMS force", "N"), ("rattle_power", "rattle power", "W"))


def _varied(path):
    import h5py

    with h5py.File(path, "r") as f:
        if "study/points" not in f:
            return {}
        g = f["study/points"]
        return {name: g[name].attrs.get("unit", "") for name in g}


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


def make_study_report(path, outdir=None):
    """Write the figures and summary.md of a study archive; return (text, {name: path})."""
    from ..post.report import require_matplotlib
    from .sweep import load_summary

    path = Path(path)
    require_matplotlib()
    summary = load_summary(path)
    varied = _varied(path)
    if not varied:
        raise RattleError(f"{path}: the study varies no parameter, nothing to plot")
    pairs = _pairs(summary)
    outdir = Path(outdir) if outdir else path.parent / f"{path.stem}_report"
    outdir.mkdir(parents=True, exist_ok=True)
    from matplotlib.figure import Figure
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    import h5py

    with h5py.File(path, "r") as f:
        design = str(f["study"].attrs.get("design", "grid")) if "study" in f else "grid"
    # a line joins points only along a one-parameter grid; a Latin hypercube or a list
    # varies several parameters at once, and its points are drawn as points
    joined = design == "grid" and len(varied) == 1
    figures = {}
    for param, unit in varied.items():
        x = _point_values(summary, param)
        scale, xunit = (1e3, "mm") if unit == "m" else (1.0, unit)
        fig = Figure(figsize=(11, 3.2 * len(METRICS) / 2 + 1))
        FigureCanvasAgg(fig)
        axes = fig.subplots(2, 2).ravel()
        for ax, (metric, label, munit) in zip(axes, METRICS):
            for pair in pairs:
                col = f"{pair}.{metric}"
                if col not in summary:
                    continue
                _, mean, std = ensemble_stats(summary, col)
                order = np.argsort(x)
                ax.errorbar(x[order] * scale, mean[order], yerr=std[order], marker="o",
                            capsize=3, label=pair, linestyle="-" if joined else "none")
            ax.set_xlabel(f"{param} ({xunit})")
            ax.set_ylabel(f"{label} ({munit})" if munit != "1" else label)
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=8)
        n_ens = int(np.max(summary["member"])) + 1 if "member" in summary else 1
        fig.suptitle(f"{path.stem}: rattle metrics vs {param} "
                     f"(mean and standard deviation over {n_ens} runs per point)")
        fig.tight_layout()
        out = outdir / f"study_{param.replace('.', '_')}.png"
        fig.savefig(out, dpi=110)
        figures[param] = out
    lines = [f"# rattle report: study {path.stem}", "",
             f"- archive: `{path}`, {len(summary['run_id'])} runs, "
             f"{int(np.sum(np.asarray(summary['status']).astype(str) == 'ok'))} ok", ""]
    head = list(varied) + [f"{p} {m}" for p in pairs for m in ("impacts", "force_rms")]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "---|" * len(head))
    xs = {p: _point_values(summary, p) for p in varied}
    stats = {(p, m): ensemble_stats(summary, f"{p}.{m}")[1:]
             for p in pairs for m in ("impacts", "force_rms") if f"{p}.{m}" in summary}
    for i in range(len(next(iter(xs.values())))):
        row = [f"{xs[p][i]:.4g}" for p in varied]
        for p in pairs:
            for m in ("impacts", "force_rms"):
                mean, std = stats.get((p, m), (np.full(i + 1, np.nan),) * 2)
                row.append(f"{mean[i]:.4g} +- {std[i]:.2g}")
        lines.append("| " + " | ".join(row) + " |")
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
