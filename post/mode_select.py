"""Which modes ``rattle modes --plot`` draws: by number (``--modes 10,12-14``), by frequency
band (``--band 100Hz..2kHz``), by the block or part of the driveline that dominates them
(``--block mesh*,clutch``, ``--block gearbox``), or, by default, the modes in which the
gearbox takes part. Given together, the choices intersect; at most ``limit`` modes (the
lowest) are drawn.

The gearbox (:func:`gearbox`) is every body on a gear mesh or a synchroniser (the gears,
the synchroniser hubs) and every body that shafts (two-port spring blocks) join to two or
more of those (a shaft section between two gears), found by repeating that rule; its
blocks are those whose every port is a gearbox body (the meshes, the synchronisers, the
shaft sections between gears, the idle gears' bearing drags). A mode's gearbox share
(:func:`gearbox_share`) is the larger of the part of its kinetic energy in gearbox bodies
and the part of its strain energy in gearbox blocks; the gearbox takes part in a mode when
that share reaches GEARBOX_SHARE. A model without gear meshes has no gearbox: the default
is then the lowest modes.

A ``--block`` entry is a block or body name or a shell pattern (``mesh*``): a mode is
chosen when its dominant block (most strain energy) or its dominant DOF (most kinetic
energy) matches; ``gearbox`` chooses the modes in which the gearbox takes part.
"""
from fnmatch import fnmatchcase

import numpy as np

from ..core.errors import ModelError

GEARBOX_SHARE = 0.3  # kinetic or strain share from which the gearbox takes part in a mode
PLOT_LIMIT = 8  # modes drawn at most
GEARBOX = "gearbox"


def gearbox(model):
    """(bodies, blocks) of the gearbox of ``model`` (see the module docstring)."""
    blocks = model.blocks
    core = {"gear_mesh", "synchronizer"}
    bodies = {b for s in blocks.values() if s.cls.name in core for b in s.connect.values()}
    if not bodies:
        return set(), set()
    springs = [s for s in blocks.values() if s.cls.name not in core and len(s.connect) == 2
               and s.cls.name.startswith(("spring", "shaft"))]
    grown = True
    while grown:
        grown = False
        for b in {x for s in springs for x in s.connect.values()} - bodies:
            joined = {x for s in springs if b in s.connect.values()
                      for x in s.connect.values() if x != b and x in bodies}
            if len(joined) >= 2:
                bodies.add(b)
                grown = True
    inside = {n for n, s in blocks.items() if s.connect
              and all(b in bodies for b in s.connect.values())}
    return bodies, inside


def gearbox_share(res):
    """Per mode of ``res`` (post.modes.Modes): the larger of its kinetic energy share in
    gearbox bodies and its strain energy share in gearbox blocks (0 without a gearbox)."""
    bodies, blocks = gearbox(res.model)
    n = len(res.f_n)
    if not bodies:
        return np.zeros(n)
    lay = res.layout
    in_box = np.array([any(b in bodies for b in d.bodies) for d in lay.dofs], dtype=bool)
    kin = res.kinetic[:, in_box].sum(axis=1) if n else np.zeros(0)
    cols = [k for k, name in enumerate(res.strain_blocks) if name in blocks]
    strain = np.nan_to_num(res.strain[:, cols]).sum(axis=1) if n and cols else np.zeros(n)
    return np.maximum(kin, strain)


def parse_numbers(text, n_modes, option="--modes"):
    """0-based indices of '10,12-14' (1-based mode numbers, as printed)."""
    out = []
    for part in str(text).split(","):
        part = part.strip()
        lo, dash, hi = part.partition("-")
        try:
            a = int(lo)
            b = int(hi) if dash else a
        except ValueError:
            raise ModelError(f"expected mode numbers such as 10,12-14, got {text!r}", None,
                             None, option) from None
        if not 1 <= a <= b <= n_modes:
            raise ModelError(f"mode {part} is not among the modes 1-{n_modes}", None, None,
                             option)
        out += range(a - 1, b)
    return sorted(set(out))


def matches_block(res, patterns, option="--block"):
    """Per mode: True where its dominant block or DOF matches one of ``patterns`` (or, for
    'gearbox', where the gearbox takes part). An entry that names no block, body or
    degree of freedom of the model is bad input."""
    names = set(res.model.blocks) | set(res.dof_names)
    share = None
    hit = np.zeros(len(res.f_n), dtype=bool)
    for pat in patterns:
        if pat == GEARBOX:
            share = gearbox_share(res) if share is None else share
            hit |= share >= GEARBOX_SHARE
            continue
        if not any(fnmatchcase(n, pat) for n in names):
            import difflib

            close = difflib.get_close_matches(pat, sorted(names), n=3)
            hint = f" (did you mean {', '.join(close)}?)" if close else ""
            raise ModelError(f"{pat!r} names no block or body of the model{hint}; or use "
                             f"'{GEARBOX}'", res.model.file, None, option)
        for m in range(len(res.f_n)):
            hit[m] |= fnmatchcase(res.dominant_block(m), pat) or \
                fnmatchcase(res.dominant_dof(m), pat)
    return hit


def select(res, modes=None, band=None, block=None, limit=PLOT_LIMIT):
    """(0-based mode indices to draw, a caption saying why): see the module docstring.
    ``modes``: text such as '10,12-14'; ``band``: (low, high) Hz; ``block``: a list of
    names or patterns."""
    n = len(res.f_n)
    keep = np.ones(n, dtype=bool)
    why = []
    if modes is not None:
        chosen = np.zeros(n, dtype=bool)
        chosen[parse_numbers(modes, n)] = True
        keep &= chosen
        why.append(f"modes {modes}")
    if band is not None:
        lo, hi = band
        keep &= (res.f_n >= lo) & (res.f_n <= hi)
        why.append(f"f_n in {lo:.4g}-{hi:.4g} Hz")
    if block:
        keep &= matches_block(res, block)
        why.append(f"dominated by {', '.join(block)}")
    if not why:
        share = gearbox_share(res)
        if np.any(share >= GEARBOX_SHARE):
            keep &= share >= GEARBOX_SHARE
            why.append(f"the gearbox takes part (>= {GEARBOX_SHARE:.0%} of the energy)")
        else:
            why.append("the lowest modes (no gearbox mode)")
    idx = [int(m) for m in np.nonzero(keep)[0]]
    caption = "; ".join(why)
    if len(idx) > limit:
        caption += f": the lowest {limit} of {len(idx)}"
        idx = idx[:limit]
    return idx, caption
