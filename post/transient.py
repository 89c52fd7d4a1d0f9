"""The figures of ``rattle report`` for a transient: a run whose engine speed goes up and
down (a tip-in / tip-out, a coast after a launch), against which windows joined by speed
would zig-zag. Such a run's order map is drawn against time, with the engine speed per
window beneath it (:func:`plot_order_map_vs_time`), and its windowed rattle metrics are
drawn against time as well as binned by speed (:func:`plot_metrics_vs_time`).

A run is a transient (:func:`is_transient`) when its window speeds neither rise nor fall
throughout: some step goes against the overall direction by more than TURN_BACK of the
speed range (the firing harmonics' ripple between windows stays below it).
"""
import textwrap

import numpy as np

TURN_BACK = 0.05  # a step against the overall direction, as a part of the speed range
RPM = 30.0 / np.pi


def is_transient(speed):
    """True if the window speeds ``speed`` go up and down (see the module docstring)."""
    s = np.asarray(speed, dtype=float)
    s = s[np.isfinite(s)]
    if s.size < 3:
        return False
    span = float(s.max() - s.min())
    if span <= 0.0:
        return False
    d = np.diff(s)
    return bool(d.max() > TURN_BACK * span and -d.min() > TURN_BACK * span)


def fit_title(fig, text, fontsize=11):
    """A suptitle wrapped to the figure's width (about 0.52 fontsize per character)."""
    width_pt = fig.get_figwidth() * 72.0
    chars = max(20, int(width_pt / (0.52 * fontsize)))
    fig.suptitle("\n".join(textwrap.wrap(text, chars)), fontsize=fontsize)


def window_times(om_time, n):
    """Window mid times of an order map, or the window numbers where none are known."""
    return np.asarray(om_time, float) if om_time is not None else np.arange(n, dtype=float)


def plot_order_map_vs_time(om, outdir, model_name, new_figure, save, lines=4):
    """The orders' amplitudes per window against the window's mid time: a map, the
    strongest ``lines`` orders as lines, and the window's mean engine speed."""
    fig = new_figure(8.0, 8.5)
    ax_map, ax_lines, ax_speed = fig.subplots(3, 1, sharex=True, height_ratios=(3, 2, 1.2))
    t = window_times(om.t_mid, len(om.speed))
    A = om.amplitude
    order_scatter(fig, ax_map, t, om, f"amplitude ({om.unit})")
    ax_map.set(ylabel=f"order (per rev. of {om.body})")
    ax_map.set_yticks(om.orders[1::2])
    ax_map.grid(alpha=0.3)
    strongest = np.argsort(np.max(A, axis=0))[::-1][:lines] if A.size else []
    for j in sorted(strongest, key=lambda j: om.orders[j]):
        ax_lines.plot(t, A[:, j], "-o", ms=2, lw=0.8, label=f"order {om.orders[j]:g}")
    ax_lines.set(ylabel=f"amplitude ({om.unit})")
    ax_lines.grid(alpha=0.3)
    if len(strongest):
        ax_lines.legend(fontsize=8)
    ax_speed.plot(t, om.speed * RPM, "-o", ms=2, color="k", lw=0.8)
    ax_speed.set(ylabel="engine (rpm)", xlabel="time (s), the middle of each window"
                 if om.t_mid is not None else "window")
    ax_speed.grid(alpha=0.3)
    fit_title(fig, f"{model_name}: orders of {om.signal} against time (the engine speed "
                   f"goes up and down), windows of {om.revolutions} revolutions")
    return save(fig, outdir, "order_map")


def plot_metrics_vs_time(wm, speed, panels, outdir, model_name, loaded, new_figure, save):
    """The windowed rattle metrics of every pair against the window's mid time, with the
    window's mean engine speed on top; idle and loaded pairs apart."""
    pairs = [p for p in wm if p != "_window"]
    groups = [("idle pairs", [p for p in pairs if p not in loaded]),
              ("loaded pairs", [p for p in pairs if p in loaded])]
    groups = [g for g in groups if g[1]]
    ws = wm["_window"]
    t = 0.5 * (np.asarray(ws["t_start"], float) + np.asarray(ws["t_end"], float))
    fig = new_figure(4.8 * len(groups) + 0.6, 10.0)
    axes = np.array(fig.subplots(len(panels) + 1, len(groups), sharex=True, squeeze=False))
    for col, (title, members) in enumerate(groups):
        axes[0, col].plot(t, np.asarray(speed) * RPM, "k-", lw=1)
        axes[0, col].set(ylabel="engine (rpm)", title=title)
        axes[0, col].grid(alpha=0.3)
        for row, (key, label) in enumerate(panels, start=1):
            ax = axes[row, col]
            for pair in members:
                y = wm[pair].get(key)
                if y is not None:
                    ax.plot(t, y, "-", lw=0.9, color=f"C{pairs.index(pair)}", label=pair)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        axes[1, col].legend(fontsize=8)
        axes[-1, col].set_xlabel("time (s), the middle of each window")
    fit_title(fig, f"{model_name}: rattle metrics per window against time")
    return save(fig, outdir, "metrics_vs_time")


def order_scatter(fig, ax, x, om, label):
    """The order map as squares at (x of each window, order), coloured by amplitude on a
    log scale over four decades below the largest, with a colour bar ``label``; nothing
    for a map of zeros."""
    from matplotlib.colors import LogNorm

    A = om.amplitude
    top = float(np.max(A)) if A.size else 0.0
    if top <= 0:
        return
    gx, gy = np.meshgrid(x, om.orders, indexing="ij")
    size = float(np.clip(4000.0 / max(len(x), 1), 4.0, 80.0))
    sc = ax.scatter(gx.ravel(), gy.ravel(), c=np.clip(A.ravel(), top * 1e-4, None),
                    norm=LogNorm(vmin=top * 1e-4, vmax=top), s=size, marker="s",
                    cmap="viridis")
    fig.colorbar(sc, ax=ax, label=label)
