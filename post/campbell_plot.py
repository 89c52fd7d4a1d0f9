"""Drawing the Campbell diagram (``rattle campbell --plot``).

What the figure shows is chosen from what matters to the engine orders:

- **Frequency range.** The top is the orders' reach over the speed range, the highest
  order's line at the highest speed, with a margin (FMAX_MARGIN), so that the order lines
  fill the plot; ``fmax`` (``--fmax``) sets it. ``log`` (``--log``) draws the frequency on
  a logarithmic axis from the lowest frequency drawn (or 1 Hz) to the top.
- **Modes.** Only the modes with a natural frequency inside the range at some speed are
  drawn, each in a colour of its own (:func:`colours`: tab10, tab20, then evenly spaced
  on a continuous map, never repeated), named in a legend beside the axes by number,
  dominant block (the block that stores most of its strain energy at most speeds) and
  frequency range; the modes above the range are counted in a note.
- **Order lines** are labelled where they leave the plot: at the top edge where the line
  reaches the top, else at its right end (:func:`order_label_points`).
- **Crossings** inside the range are marked and labelled with their engine speed (rpm).
"""
import math

import numpy as np

FMAX_MARGIN = 1.2  # the top of the frequency axis over the orders' reach


def frequency_limits(res, fmax=None, log=False):
    """(bottom, top) of the frequency axis (Hz): top ``fmax`` or the orders' reach
    max(o) n_max / 60 times FMAX_MARGIN; bottom 0, or on a log axis half the lowest
    positive frequency drawn (modes and the lines at the lowest speed), at least 1e-3 of
    the top."""
    from .campbell import order_frequency

    reach = float(order_frequency(np.max(res.orders), res.omega[-1])) if len(res.orders) \
        else 0.0
    top = float(fmax) if fmax is not None else reach * FMAX_MARGIN
    if not top > 0.0:
        finite = res.f_n[np.isfinite(res.f_n)]
        top = float(finite.max()) * FMAX_MARGIN if finite.size else 1.0
    if not log:
        return 0.0, top
    lows = [float(order_frequency(np.min(res.orders), res.omega[0]))] if len(res.orders) \
        else []
    f = res.f_n[np.isfinite(res.f_n) & (res.f_n > 0) & (res.f_n <= top)]
    if f.size:
        lows.append(float(f.min()))
    lows = [x for x in lows if x > 0.0]
    bottom = 0.5 * min(lows) if lows else 1.0
    return max(bottom, 1e-4 * top), top


def modes_in_range(res, bottom, top):
    """Indices of the modes with f_n inside [bottom, top] at some speed."""
    f = res.f_n
    inside = np.isfinite(f) & (f >= bottom) & (f <= top)
    return [m for m in range(f.shape[1]) if np.any(inside[:, m])]


def colours(n):
    """``n`` distinct colours: tab10 up to 10, tab20 up to 20, tab20 and tab20b up to 40,
    else evenly spaced on 'turbo' and interleaved (neighbouring modes far apart in hue);
    no two alike."""
    from matplotlib import colormaps

    if n <= 10:
        return [colormaps["tab10"](i) for i in range(n)]
    if n <= 40:
        pool = [colormaps["tab20"](i) for i in range(20)] + \
            [colormaps["tab20b"](i) for i in range(20)]
        return pool[:n]
    spread = [colormaps["turbo"](x) for x in np.linspace(0.05, 0.95, n)]
    half = (n + 1) // 2
    return [spread[(i // 2) + (half if i % 2 else 0)] for i in range(n)]


def order_label_points(res, top):
    """Per order: (rpm, f, where) with where 'top' if its line leaves the plot through the
    top edge (at n = 60 top / o), else 'right' (at the highest speed)."""
    from .campbell import RPM, order_frequency

    out = []
    for o in res.orders:
        f_end = float(order_frequency(o, res.omega[-1]))
        if f_end > top:
            out.append((2 * math.pi * top / o * RPM, top, "top"))
        else:
            out.append((res.omega[-1] * RPM, f_end, "right"))
    return out


def mode_label(res, m):
    """'mode 10: mesh1, 315 Hz' (the frequency range where it varies with speed)."""
    f = res.f_n[:, m]
    lo, hi = np.nanmin(f), np.nanmax(f)
    span = f"{lo:.4g} Hz" if math.isclose(lo, hi, rel_tol=1e-3) else f"{lo:.3g}-{hi:.3g} Hz"
    block = res.dominant[m] if m < len(res.dominant) else "-"
    return f"mode {m + 1}: {block}, {span}"


def draw(res, path, fmax=None, log=False):
    """Write the Campbell diagram of ``res`` (a post.campbell.Campbell) to ``path`` (PNG)."""
    from .campbell import order_frequency
    from .report import require_matplotlib

    Figure, Canvas = require_matplotlib()
    bottom, top = frequency_limits(res, fmax, log)
    shown = modes_in_range(res, bottom, top)
    fig = Figure(figsize=(10.0, 6.0), layout="constrained")
    Canvas(fig)
    ax = fig.add_subplot()
    rpm = res.rpm
    for m, colour in zip(shown, colours(len(shown))):
        ax.plot(rpm, res.f_n[:, m], "-", lw=1.6, color=colour, label=mode_label(res, m))
    for o, (x, y, where) in zip(res.orders, order_label_points(res, top)):
        ax.plot(rpm, order_frequency(o, res.omega), "--", lw=0.9, color="0.35")
        ax.annotate(f"order {o:g}", (x, y), fontsize=8, color="0.2", annotation_clip=False,
                    xytext=(0, 3) if where == "top" else (3, 0), textcoords="offset points",
                    ha="center" if where == "top" else "left",
                    va="bottom" if where == "top" else "center")
    _crossings(ax, res, bottom, top)
    ax.set(xlim=(rpm[0], rpm[-1]), ylim=(bottom, top), yscale="log" if log else "linear",
           xlabel=f"engine speed n (rpm of {res.body})", ylabel="frequency f (Hz)")
    ax.set_title(f"{res.model.name}: Campbell diagram", pad=16)
    ax.grid(alpha=0.3, which="both" if log else "major")
    above = res.f_n.shape[1] - len(shown)
    note = f"{above} mode(s) outside {_hz(bottom)}-{_hz(top)} Hz not drawn (--fmax)" \
        if above else None
    if shown or res.crossings:
        leg = ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.09, 1.0),
                        borderaxespad=0.0, ncol=1 if len(shown) <= 30 else 2,
                        title=note, title_fontsize=7)
        leg.get_title().set_ha("left") if note else None
    elif note:
        ax.text(1.09, 1.0, note, transform=ax.transAxes, fontsize=7, va="top")
    fig.savefig(path, dpi=120)


def _crossings(ax, res, bottom, top):
    """Mark the crossings inside the range, each labelled with its speed (rpm)."""
    inside = [c for c in res.crossings if bottom <= c.frequency <= top]
    if not inside:
        return
    ax.plot([c.rpm for c in inside], [c.frequency for c in inside], "o", mfc="none",
            mec="k", ms=7, mew=1.2, label="crossing (engine speed)")
    for c in inside:
        ax.annotate(f"{c.rpm:.0f}", (c.rpm, c.frequency), fontsize=7, xytext=(4, -9),
                    textcoords="offset points")


def _hz(f):
    return f"{f:.0f}" if f >= 10 else f"{f:.3g}"
