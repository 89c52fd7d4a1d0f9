"""How the generated system calls the blocks of one kernel: loops over runs, or a table.

A group (the blocks of one kernel at one signal level, :func:`ixtable.kernel_groups`)
splits into *runs*: consecutive members laid out at equal strides (the same parameter,
state, input and output lengths, the same inputs wired, every offset advancing by its own
constant step). A run of :data:`MIN_RUN` or more members is one loop in the generated text
with its offsets as literal constants (LLVM folds them: the speed of a call site per
block); a shorter run is written out block by block.

The text, and with it the rhs's compile, would then grow with the number of runs. So a
group of more than :data:`MAX_SITES` runs is called instead from a *table*: one loop over
rows of the index table, each row holding one member's offsets and lengths (read at run
time, so one copy of the kernel serves the whole group, whatever its size and layout).
Two things still grow with the model, by design: the text's one line of ``PORTS`` (the
bodies of every block, codegen) and the groups themselves, one per block type and signal
level (a chain of N wired signal blocks is N levels, so N call sites).
A table row (int64, :data:`ROW` + 2 per wired input of the group's widest member)::

    ports  nports  p_off  p_len  x_off  x_len  U_at  u_len  Y_at  y_len  E_at  number
    nwires  (U index, Y index) per wired input

with ``x_off`` a state index, ``U_at``/``Y_at``/``E_at`` W indices, ``number`` the block's
kernel index + 1 (the number the rhs keeps in W while the kernel runs).
"""
from dataclasses import dataclass, field

#: the fewest members a loop with constant strides is written for
MIN_RUN = 3

#: the most call sites (runs and single blocks) a group is written as; beyond, a table
MAX_SITES = 8

#: the fixed columns of a table row (then 2 per wired input)
ROW = 13
PORTS, NPORTS, P_OFF, P_LEN, X_OFF, X_LEN, U_AT, U_LEN, Y_AT, Y_LEN, E_AT, NUMBER, NWIRES = (
    range(ROW))

_LENGTHS = ("p_len", "x_len", "u_len", "y_len")
_OFFSETS = ("p_off", "x_off", "u_off", "y_off", "e_off")


@dataclass
class Run:
    """Members laid out at equal strides: ``steps`` gives the stride of every offset
    (``None`` for a single member)."""
    members: list
    steps: dict = None


@dataclass
class GroupCalls:
    """How one group is called: its runs, or a table of ``row``-wide rows from ``table``
    in the index table."""
    members: list
    runs: list = field(default_factory=list)
    table: int = -1
    row: int = 0

    @property
    def tabled(self):
        return self.table >= 0


def _shape(kb):
    """What members of one run must share: lengths, port count, wired inputs' places."""
    return (tuple(getattr(kb, f) for f in _LENGTHS), len(kb.ports),
            tuple(u - kb.u_off for u, _ in kb.wires))


def _offsets(kb, port):
    """The offsets that advance by a constant step along a run."""
    return {**{f: getattr(kb, f) for f in _OFFSETS}, "ports": port,
            **{("wire", w): y for w, (_, y) in enumerate(kb.wires)}}


def runs(lay, members, port_at):
    """The members split into maximal runs (greedily, in order), shorter runs than
    MIN_RUN as single members."""
    out, i, n = [], 0, len(members)
    while i < n:
        first = lay.kernels[members[i]]
        shape, base = _shape(first), _offsets(first, port_at[members[i]])
        steps, k = None, i + 1
        while k < n:
            kb = lay.kernels[members[k]]
            if _shape(kb) != shape:
                break
            offs = _offsets(kb, port_at[members[k]])
            if steps is None:
                steps = {key: offs[key] - base[key] for key in base}
            elif any(offs[key] != base[key] + (k - i) * steps[key] for key in base):
                break
            k += 1
        if k - i >= MIN_RUN:
            out.append(Run(members[i:k], steps))
            i = k
        else:
            out.append(Run([members[i]]))
            i += 1
    return out


def plan(lay, port_at, table_at):
    """The calls of every group of ``lay.groups``, and the table rows of the tabled ones
    (to be placed from index ``table_at`` of the index table). Returns (calls, rows)."""
    calls, rows = [], []
    for _, members in lay.groups:
        group_runs = runs(lay, members, port_at)
        if len(group_runs) <= MAX_SITES:
            calls.append(GroupCalls(members, runs=group_runs))
            continue
        width = ROW + 2 * max(len(lay.kernels[j].wires) for j in members)
        calls.append(GroupCalls(members, table=table_at + len(rows), row=width))
        for j in members:
            rows += _row(lay, j, port_at[j], width)
    return calls, rows


def _row(lay, j, port, width):
    """The table row of block j, padded to the group's width."""
    kb = lay.kernels[j]
    row = [port, len(kb.ports), kb.p_off, kb.p_len, kb.x_off, kb.x_len, lay.w_U + kb.u_off,
           kb.u_len, lay.w_Y + kb.y_off, kb.y_len, lay.w_E + kb.e_off, j + 1, len(kb.wires)]
    for u, y in kb.wires:
        row += [lay.w_U + u, lay.w_Y + y]
    return row + [0] * (width - len(row))


def check_rows(lay, calls, ix):
    """Every view a table row makes lies inside its array (the generated text's
    ``view_at`` checks no bounds): a rattle bug otherwise."""
    sizes = {P_OFF: lay.p.size, X_OFF: lay.n_states, U_AT: lay.nW, Y_AT: lay.nW}
    for gc in calls:
        for k in range(len(gc.members) if gc.tabled else 0):
            r = ix[gc.table + k * gc.row:gc.table + (k + 1) * gc.row]
            spans = [(r[PORTS], r[NPORTS], ix.size), (r[E_AT], 3, lay.nW)] + [
                (r[c], r[c + 1], size) for c, size in sizes.items()]
            spans += [(r[ROW + 2 * w + v], 1, lay.nW) for w in range(r[NWIRES])
                      for v in (0, 1)]
            if any(start < 0 or start + length > size for start, length, size in spans):
                kb = lay.kernels[gc.members[k]]
                raise RuntimeError(f"rattle bug: table row {k} ({kb.spec.cls.name} block "
                                   f"{kb.name!r}) leaves its arrays")
