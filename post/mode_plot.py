"""Drawing mode shapes along the driveline (``rattle modes --plot``): one panel per chosen
mode (post/mode_select.py), one bar per degree of freedom in the order of the model's
bodies (signs kept, :func:`post.modes.shape_along`), each panel titled with the mode's
number, natural frequency, damping ratio, dominant block (its share of the strain energy)
and the gearbox's share of the mode's energy."""
import numpy as np


def panel_title(res, m, share=None):
    """'mode 10: f_n = 314.9 Hz, zeta = 0.0341, dominant in_0 (56 % of strain), gearbox
    81 %'."""
    db = res.dominant_block(m)
    if db != "-":
        db += f" ({res.strain[m, res.strain_blocks.index(db)]:.0%} of strain)"
    text = f"mode {m + 1}: f_n = {res.f_n[m]:.4g} Hz, zeta = {res.zeta[m]:.3g}, dominant {db}"
    if share is not None:
        text += f", gearbox {share:.0%}"
    return text


def draw(res, path, idx, caption=""):
    """Write the shapes of the modes ``idx`` (0-based) of ``res`` to ``path`` (PNG)."""
    from .mode_select import gearbox, gearbox_share
    from .modes import shape_along, speed_text
    from .report import require_matplotlib

    Figure, Canvas = require_matplotlib()
    n = len(idx)
    share = gearbox_share(res) if gearbox(res.model)[0] else None
    fig = Figure(figsize=(9.0, 1.4 + 1.6 * max(n, 1)), layout="constrained")
    Canvas(fig)
    axes = fig.subplots(max(n, 1), 1, squeeze=False, sharex=True).ravel()
    x = np.arange(len(res.dof_names))
    colours = [f"C{k % 10}" for k in range(n)]
    for k, (m, ax) in enumerate(zip(idx, axes)):
        ax.bar(x, shape_along(res, m), color=colours[k])
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.set(ylim=(-1.1, 1.1), ylabel="amplitude (1)")
        ax.set_title(panel_title(res, m, None if share is None else share[m]), fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    if n == 0:
        axes[0].text(0.5, 0.5, "no mode chosen (--modes, --band, --block)", ha="center",
                     va="center", transform=axes[0].transAxes)
    axes[-1].set_xticks(x, res.dof_names, rotation=60, ha="right", fontsize=8)
    axes[-1].set_xlabel("degree of freedom (along the driveline)")
    speed = f" of {speed_text(res, short=True)}" if res.speed else ""
    fig.suptitle(f"{res.model.name}: mode shapes{speed}\n{caption}", fontsize=10)
    fig.savefig(path, dpi=120)
