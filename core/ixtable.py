"""The evaluation order of a layout's blocks and the integer index table its system reads.

Two things keep the generated system (:mod:`rattle.core.codegen`) shared between models:

- The evaluation order is canonical: by signal level, then block type, then the model's
  order. So the text does not depend on the order in which a file lists its blocks.
- Which bodies a block acts on, and which degree of freedom (DOF) each body belongs to, are
  data: this table, read at run time. So the text does not depend on the connections, nor on
  the gear a gearbox is in (engaging another synchroniser only changes which bodies share a
  DOF). Offsets into the parameter, state and output arrays stay literal constants in the
  text: they let LLVM fold every address, which makes the rhs about 20 % faster than reading
  them from here too.

Layout of the table (int64)::

    header      HEADER fields
    bdof[nb]    the DOF of every body (-1: fixed)
    ports       the body index of every port of every kernel block, block by block
"""
import numpy as np

HEADER = ("nb", "nd", "ns", "ncl", "w_Y", "nY", "bdof", "ports")
IX = {name: i for i, name in enumerate(HEADER)}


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
    right. Returns (order, level of each block).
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
    ix = [0] * len(HEADER)
    ix[IX["nb"]] = len(lay.bodies)
    ix[IX["nd"]] = lay.ndof
    ix[IX["ns"]] = lay.n_states
    ix[IX["ncl"]] = len(lay.clearances)
    ix[IX["w_Y"]] = lay.w_Y
    ix[IX["nY"]] = lay.nY
    ix[IX["bdof"]] = len(ix)
    ix += list(lay.body_dof)
    ix[IX["ports"]] = len(ix)
    for kb in lay.kernels:
        ix += list(kb.ports)
    return np.asarray(ix, dtype=np.int64)


def port_slices(lay):
    """Text of the slice of the table holding each kernel block's port bodies."""
    at = int(lay.ix[IX["ports"]])
    out = []
    for kb in lay.kernels:
        out.append(f"ix[{at}:{at + len(kb.ports)}]")
        at += len(kb.ports)
    return out
