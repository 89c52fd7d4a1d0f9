"""The evaluation order of a layout's blocks and the integer index table its system reads.

Two things keep the generated system (:mod:`rattle.core.codegen`) shared between models:

- The evaluation order is canonical: by signal level, then block type, then the model's
  order. So the text does not depend on the order in which a file lists its blocks.
- Which bodies a switching block (a synchroniser) acts on, and the DOF of each body such a
  block can move (a synchroniser's gear), are data: this table, read at run time. So the
  text does not depend on the gear a gearbox is in. Everything else (offsets into the
  parameter, state and output arrays, the bodies of every other block, the DOF of every
  other body) is a literal constant in the text, which lets LLVM fold the addresses:
  reading them from here made the reference rhs about 20 % (offsets), 11 % (the DOF map)
  and 7-10 % (the bodies) slower. The ports section holds every block's bodies all the
  same: the stick solve and the groups called from table rows read them here.

Layout of the table (int64)::

    header      HEADER fields
    bdof[nb]    the DOF of every body (a fixed body: 0, with ratio 0 in the parameters)
    ports       the body index of every port of every kernel block, block by block
    movable     the bodies whose DOF depends on a switching block (graph.movable_bodies)
    clf[ncl]    the W index of each clearance element's contact force (its block's first
                output), -1 for a block without outputs
    rows        the offsets of every member of a group called from a table (a group of
                many irregularly laid-out blocks, :mod:`rattle.core.callsites`)
"""
import numpy as np

from .callsites import check_rows, plan

HEADER = ("nb", "nd", "ns", "ncl", "w_Y", "nY", "bdof", "ports", "movable", "nmovable",
          "w_err", "clf")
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
    """The evaluation order: by signal level, then block type, then the given order; the
    blocks that read the torque at their ports (``reads_port_torque``) after all others.

    Blocks of one level never read each other's outputs, so any order within a level is
    right. Returns (order, level of each block).
    """
    level = signal_levels(model, order)
    pos = {n: i for i, n in enumerate(order)}
    def variant(n):
        kernel = kernels_of(model.blocks[n])[0]
        return getattr(kernel, "__name__", "")

    return sorted(order, key=lambda n: (bool(model.blocks[n].cls.reads_port_torque),
                                        level[n], model.blocks[n].cls.name, variant(n),
                                        pos[n])), level


def kernels_of(spec):
    """(kernel, clearance kernel) of a block: its type's pair for its parameter values."""
    return spec.cls.kernels_for(spec.values)


def kernel_groups(kernels, level):
    """Runs of one kernel at one level: [(kernel function, [kernel index, ...])]."""
    groups = []
    key = None
    for i, kb in enumerate(kernels):
        func = kernels_of(kb.spec)[0]
        k = (bool(kb.spec.cls.reads_port_torque), level[kb.name], kb.spec.cls.name, id(func))
        if k != key:
            groups.append((func, []))
            key = k
        groups[-1][1].append(i)
    return groups


def clearance_groups(kernels, groups):
    """The kernel groups whose blocks have a clearance (backlash) function, in group order:
    [(clearance function, [kernel index, ...])]. Clearance element c is the c-th member."""
    out = []
    for _, members in groups:
        clearance = kernels_of(kernels[members[0]].spec)[1]
        if clearance is not None:
            out.append((clearance, members))
    return out


def build_table(lay):
    """The int64 index table of a layout (see the module docstring)."""
    ix = [0] * len(HEADER)
    ix[IX["nb"]] = len(lay.bodies)
    ix[IX["nd"]] = lay.ndof
    ix[IX["ns"]] = lay.n_states
    ix[IX["ncl"]] = len(lay.clearances)
    ix[IX["w_Y"]] = lay.w_Y
    ix[IX["nY"]] = lay.nY
    ix[IX["w_err"]] = lay.nW - 1
    ix[IX["bdof"]] = len(ix)
    ix += [max(d, 0) for d in lay.body_dof]
    ix[IX["ports"]] = len(ix)
    for kb in lay.kernels:
        ix += list(kb.ports)
    ix[IX["movable"]] = len(ix)
    ix[IX["nmovable"]] = len(lay.movable)
    ix += lay.movable
    ix[IX["clf"]] = len(ix)
    for c in lay.clearances:
        kb = lay.kernels[c]
        ix.append(lay.w_Y + kb.y_off if kb.y_len > 0 else -1)
    lay.calls, rows = plan(lay, _port_offsets(lay, ix[IX["ports"]]), len(ix))
    table = np.asarray(ix + rows, dtype=np.int64)
    check_rows(lay, lay.calls, table)
    return table


def _port_offsets(lay, at):
    """Where each kernel block's ports start, the ports section starting at ``at``."""
    out = []
    for kb in lay.kernels:
        out.append(at)
        at += len(kb.ports)
    return out


def port_offsets(lay):
    """Where in the table each kernel block's port bodies start."""
    return _port_offsets(lay, int(lay.ix[IX["ports"]]))
