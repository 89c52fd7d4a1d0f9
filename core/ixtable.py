"""The integer index table of a layout: where every body, block and signal wire lives in
the system's arrays.

The generated system (:mod:`rattle.core.codegen`) reads every offset and count from this
table at run time, so its text depends only on *which block types* are evaluated in *which
order of signal levels*, never on names, counts, connections or the gear engaged: the
reference gearbox compiles once for all its gears, and a renamed block or a second copy of
a model reuses the machine code.

Layout of the table (int64)::

    header      HEADER fields (number of bodies, DOFs, states, offsets into W, ...)
    bdof[nb]    the DOF of every body (-1: fixed)
    ports       the body index of every port of every kernel block
    wires       (u index, Y index) pairs, grouped by kernel group
    groups      per kernel group: count, first row, first wire, end of wires
    cgroups     per clearance group: count, first row
    rows        per kernel block: ROW fields

A *group* is a run of blocks of one type at one signal level: one call site, one inlined
copy of the kernel in the compiled right-hand side.
"""
import numpy as np

HEADER = ("nb", "nd", "ns", "w_Y", "nY", "w_U", "nU", "w_E", "nE", "w_sys", "ledger",
          "bdof", "ncl", "groups", "cgroups")
IX = {name: i for i, name in enumerate(HEADER)}
ROW = ("ports", "nports", "p_off", "p_len", "x_off", "x_len", "u_off", "u_len", "y_off",
       "y_len", "e_off")
R = {name: i for i, name in enumerate(ROW)}
RW = len(ROW)
GW = 4  # group header: count, first row, first wire, end of wires
CGW = 2  # clearance group header: count, first row


def signal_levels(model, order):
    """Level of every kernel block in the signal wiring: 0 without wired inputs, else one
    more than the highest level among the blocks feeding it (``order`` is topological)."""
    level = {}
    for name in order:
        feeds = [blk for blk, _, _ in model.blocks[name].inputs.values()]
        level[name] = 1 + max((level[b] for b in feeds), default=-1)
    return level


def canonical_order(model, order):
    """The evaluation order: by signal level, then block type, then the given order.

    Blocks of one level never read each other's outputs, so any order within a level is
    right; sorting by type makes the groups, and with them the generated text, independent
    of the order in which the model file lists its blocks.
    """
    level = signal_levels(model, order)
    pos = {n: i for i, n in enumerate(order)}
    return sorted(order, key=lambda n: (level[n], model.blocks[n].cls.name, pos[n])), level


def kernel_groups(kernels, level):
    """Runs of one block type at one level: [(kernel function, [kernel index, ...])]."""
    groups = []
    key = None
    for i, kb in enumerate(kernels):
        k = (level[kb.name], kb.spec.cls.name)
        if k != key:
            groups.append((kb.spec.cls.kernel, []))
            key = k
        groups[-1][1].append(i)
    return groups


def clearance_groups(kernels, groups):
    """The kernel groups whose type has a clearance (backlash) function, in group order:
    [(clearance function, [kernel index, ...])]. Clearance element c is the c-th member."""
    return [(kernels[m[0]].spec.cls.clearance_kernel, m) for _, m in groups
            if kernels[m[0]].spec.cls.clearance_kernel is not None]


def build_table(lay):
    """The int64 index table of a layout (see the module docstring)."""
    nb = len(lay.bodies)
    head = dict(nb=nb, nd=lay.ndof, ns=lay.n_states, w_Y=lay.w_Y, nY=lay.nY, w_U=lay.w_U,
                nU=lay.nU, w_E=lay.w_E, nE=len(lay.kernels), w_sys=lay.w_sys,
                ledger=lay.ledger, ncl=len(lay.clearances))
    ix = [0] * len(HEADER)
    ix[IX["bdof"]] = len(ix)
    ix += list(lay.body_dof)
    port_at = []
    for kb in lay.kernels:
        port_at.append(len(ix))
        ix += list(kb.ports)
    wires = []
    for _, members in lay.groups:
        lo = len(ix)
        for i in members:
            for ui, yi in lay.kernels[i].wires:
                ix += [ui, yi]
        wires.append((lo, len(ix)))
    ix[IX["groups"]] = len(ix)
    gh = len(ix)
    ix += [0] * (GW * len(lay.groups))
    ix[IX["cgroups"]] = len(ix)
    cgh = len(ix)
    ix += [0] * (CGW * len(lay.cgroups))
    row_at = {}
    for i, kb in enumerate(lay.kernels):
        row_at[i] = len(ix)
        ix += [port_at[i], len(kb.ports), kb.p_off, kb.p_len, kb.x_off, kb.x_len, kb.u_off,
               kb.u_len, kb.y_off, kb.y_len, kb.e_off]
    for g, (_, members) in enumerate(lay.groups):
        ix[gh + GW * g:gh + GW * (g + 1)] = [len(members), row_at[members[0]], *wires[g]]
    for g, (_, members) in enumerate(lay.cgroups):
        ix[cgh + CGW * g:cgh + CGW * (g + 1)] = [len(members), row_at[members[0]]]
    for name, value in head.items():
        ix[IX[name]] = value
    return np.asarray(ix, dtype=np.int64)
