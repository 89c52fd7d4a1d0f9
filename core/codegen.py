"""Generate the system module of a layout: its right-hand side and clearance function.

The generated text holds the kernel call of every block with its offsets into the
parameter, state, input and output arrays as literal constants (a group of equally laid-out
blocks as one call in a loop, see :mod:`rattle.core.callsites`), the bodies each block acts
on (``PORTS``: constants that LLVM folds into the kernels' body indices, 7-10 % of the
reference rhs), and the DOF of every body a synchroniser cannot move; and nothing else of
the model: no block or model names, no parameter values. A synchroniser's ports and the
DOF of its gear are data (see :mod:`rattle.core.ixtable`): which synchroniser is open
changes with the gear. So one compiled system serves every model with the same blocks
connected alike in the same canonical order: all gears of a gearbox, renamed blocks and
models, and every parameter value; other connections compile their own rhs (the kernels
are shared).

The kernels are not copied into the text: each is its own numba function, compiled once per
machine and cached on disk; LLVM inlines them into the rhs when it links them. The rhs is
compiled without reference counting (``_nrt=False``): kernels only read and write slices of
the system's arrays, owned by the caller. While a kernel runs, its number (plus 1) is kept
in the last slot of W, so that the loop can name a kernel that raised.

The file name is a hash of the text and of the kernels' source files, so an edited kernel
compiles afresh. Cache directory: ``$RATTLE_CACHE_DIR`` or ``~/.cache/rattle``. The
integration loop is compiled separately, once per method (:mod:`rattle.core.loops`).
"""
import hashlib
import os
from pathlib import Path
import sys
import time

from . import callsites, cocompile, registry
from .cachedir import cache_root
from .graph import is_switching
from .ixtable import HEADER, IX, port_offsets
from .jit import compile_cached, import_system_file

CODEGEN_VERSION = "5"


def cache_dir():
    path = cache_root() / "systems"
    path.mkdir(parents=True, exist_ok=True)
    return path


def _kernel_ref(func):
    """(module name, attribute, file path for plugin files) of a kernel."""
    py = getattr(func, "py_func", func)
    mod = py.__module__
    path = ""
    if mod.startswith("rattle_plugin_"):
        path = sys.modules[mod].__file__
    return mod, py.__name__, path


def _kernel_aliases(lay):
    """Import lines of the kernels and clearance functions, the alias of each, and the
    hashes of their source files."""
    lines, refs, hashes = [], {}, []
    for func in [k for k, _ in lay.groups] + [c for c, _ in lay.cgroups]:
        if id(func) in refs:
            continue
        mod, attr, path = _kernel_ref(func)
        alias = f"_k{len(refs)}"
        refs[id(func)] = alias
        lines.append(f"{alias} = load_kernel({mod!r}, {attr!r}, {path!r})")
        hashes.append(registry.kernel_source_hash(func))
    return lines, refs, hashes


_JIT = '@njit(cache=True, error_model="numpy", _nrt=False)'

_HEAD = """\
import numpy as np
from numba import njit
from rattle.core.abi import address, array_at, view_at
from rattle.core.registry import load_kernel

{header}
"""

def _tree_sum(terms):
    """A balanced sum: its depth is log2(n), not n, so the adds do not wait on each other."""
    if not terms:
        return "0.0"
    while len(terms) > 1:
        terms = [f"({a} + {b})" for a, b in zip(terms[::2], terms[1::2])] + (
            [terms[-1]] if len(terms) % 2 else [])
    return terms[0]


def _sum(name, term, count):
    """Lines that set ``name`` to the sum of the terms k < count, ``term(k, j)`` being term
    k + j with k a loop variable (a text) or term j (k None). A long sum is a loop with
    four partial sums (four chains of adds the CPU runs side by side, as in a balanced
    tree, in a fraction of the text: numba lowers each array access of the text apart);
    a short one is a balanced tree."""
    if count < 8:
        return [f"    {name} = {_tree_sum([term(None, j) for j in range(count)])}"]
    whole = 4 * (count // 4)
    lines = [f"    {name}{j} = 0.0" for j in range(4)]
    lines += [f"    for k in range(0, {whole}, 4):"]
    lines += [f"        {name}{j} += {term('k', j)}" for j in range(4)]
    tail = [term(None, j) for j in range(whole, count)]
    lines.append(f"    {name} = {_tree_sum([f'{name}{j}' for j in range(4)] + tail)}")
    return lines


def _index(k, offset, stride=1):
    """Index text ``stride * k + offset`` (k a text, or None: the constant ``offset``)."""
    if k is None:
        return f"{offset}"
    lead = f"{stride} * {k}" if stride != 1 else k
    return f"{lead} + {offset}" if offset else lead


def _ledger(lay):
    """Energy ledger: work supplied and energy dissipated are states (their derivatives
    are the blocks' powers, E[3 k + 2] and E[3 k + 1] of block k); kinetic and stored
    energy are outputs."""
    ne = len(lay.kernels)
    ws, led, pm, nd = lay.w_sys, lay.ledger, lay.p_mass, lay.ndof

    def power(column):
        return lambda k, j: f"E[{_index(k, 3 * j + column, 3)}]"

    def kinetic(k, j):
        v = f"s[{_index(k, nd + j)}]"
        return f"p[{_index(k, pm + j)}] * {v} * {v}"

    return [*_sum("supplied", power(2), ne), *_sum("dissipated", power(1), ne),
            *_sum("stored", power(0), ne), *_sum("kinetic", kinetic, nd),
            f"    ds[{led}] = supplied",
            f"    ds[{led + 1}] = dissipated",
            f"    W[{ws}] = 0.5 * kinetic",
            f"    W[{ws + 1}] = stored",
            f"    W[{ws + 2}] = s[{led}]",
            f"    W[{ws + 3}] = s[{led + 1}]"]


def _runs(pairs):
    """Runs of (a, b) pairs that both step by 1: [(a0, b0, length), ...], in order."""
    runs = []
    for a, b in pairs:
        if runs and a == runs[-1][0] + runs[-1][2] and b == runs[-1][1] + runs[-1][2]:
            runs[-1][2] += 1
        else:
            runs.append([a, b, 1])
    return [tuple(r) for r in runs]


#: a run of at least this many equal statements is written as a loop: numba lowers each
#: array access of the text separately (the reference rhs spent a third of its compile on
#: them), where LLVM unrolls a short loop of constant bounds into the same machine code
MIN_LOOP = 3


def _run_lines(pairs, body):
    """Statements ``body(a, b)`` for each (a, b) pair: a loop over i for each run of
    MIN_LOOP or more (``body`` then gets the texts ``i`` and ``i + offset``), the
    statements written out for the rest."""
    lines = []
    for a, b, n in _runs(pairs):
        if n >= MIN_LOOP:
            off = b - a
            shifted = f"i + {off}" if off > 0 else f"i - {-off}" if off else "i"
            lines += [f"    for i in range({a}, {a + n}):",
                      *("    " + ln for ln in body("i", shifted))]
        else:
            for k in range(n):
                lines += body(a + k, b + k)
    return lines


#: the most statements (loops and single ones) the bodies' positions, or the equations of
#: motion, are written as; beyond, one loop over all bodies through the index table
MAX_BODY_SITES = 24


def _sites(pairs):
    """The statements _run_lines writes for these pairs."""
    return sum(1 if n >= MIN_LOOP else n for _, _, n in _runs(pairs))


def _bodies(lay, movable):
    """Positions and speeds of the bodies from the DOFs: theta = ratio * q (p[i] is body
    i's ratio). Written out for every body whose DOF never changes (as loops over runs of
    bodies on consecutive DOFs); read from the index table for the movable ones (see
    graph.movable_bodies), and for all where writing them out would take more than
    MAX_BODY_SITES statements."""
    nd = lay.ndof
    lines = [f"    nb = {len(lay.bodies)}", f"    nd = {nd}", "    theta = W[0:nb]",
             "    omega = W[nb:2 * nb]"]
    fixed = [(i, d) for i, d in enumerate(lay.body_dof) if i not in movable]
    dof_pairs = [(i, d) for i, d in fixed if d >= 0]
    if nd and len(fixed) - len(dof_pairs) + _sites(dof_pairs) > MAX_BODY_SITES:
        return "\n".join(lines + [  # a fixed body: DOF 0 and ratio 0 in the table
            "    bd = ix[IX_BDOF]", "    for i in range(nb):",
            "        theta[i] = p[i] * s[ix[bd + i]]",
            "        omega[i] = p[i] * s[nd + ix[bd + i]]"])
    lines += [ln for i, d in fixed if d < 0
              for ln in (f"    theta[{i}] = 0.0", f"    omega[{i}] = 0.0")]
    lines += _run_lines(dof_pairs, lambda i, d: [
        f"    theta[{i}] = p[{i}] * s[{d}]", f"    omega[{i}] = p[{i}] * s[nd + {d}]"])
    if movable:
        lines += ["    bd = ix[IX_BDOF]",
                  "    for k in range(ix[IX_MOVABLE], ix[IX_MOVABLE] + ix[IX_NMOVABLE]):",
                  "        i = ix[k]",
                  "        theta[i] = p[i] * s[ix[bd + i]]",
                  "        omega[i] = p[i] * s[nd + ix[bd + i]]"]
    return "\n".join(lines)


def _motion(lay, movable):
    """dq/dt = v; M dv/dt = sum of ratio * tau over the DOF's bodies (the movable bodies'
    share added from the index table). The DOFs of one fixed body each, on consecutive
    bodies, are loops (runs of MIN_LOOP or more); past MAX_BODY_SITES statements every
    body's share is added from the table."""
    nd, nb = lay.ndof, len(lay.bodies)
    lines = ["    # equations of motion", "    for d in range(nd):", "        ds[d] = s[nd + d]"]
    on = {d: [i for i, bd in enumerate(lay.body_dof) if bd == d and i not in movable]
          for d in range(nd)}
    single = [(d, on[d][0]) for d in range(nd) if len(on[d]) == 1]
    if nd and _sites(single) + nd - len(single) > MAX_BODY_SITES:
        lines += ["    for d in range(nd):", "        ds[nd + d] = 0.0",
                  "    bd = ix[IX_BDOF]", "    for i in range(nb):",  # fixed: ratio 0
                  "        ds[nd + ix[bd + i]] += p[i] * tau[i]"]
    else:
        lines += _run_lines(single, lambda d, i: [f"    ds[nd + {d}] = p[{i}] * tau[{i}]"])
        for d in range(nd):
            if len(on[d]) != 1:
                force = " + ".join(f"p[{i}] * tau[{i}]" for i in on[d]) or "0.0"
                lines.append(f"    ds[nd + {d}] = {force}")
        if movable:  # bd: set in _bodies
            lines += ["    for k in range(ix[IX_MOVABLE], ix[IX_MOVABLE] + ix[IX_NMOVABLE]):",
                      "        i = ix[k]",
                      "        ds[nd + ix[bd + i]] += p[i] * tau[i]"]
    lines += ["    for d in range(nd):", f"        ds[nd + d] *= p[{nb} + d]"]
    return "\n".join(lines)


def _at(start, step):
    """Index text: ``start``, advancing by ``step`` per loop index j."""
    return f"{start} + {step} * j" if step else f"{start}"


def _view(ptr, start, step, length, size, count=1):
    """Text of the ``length`` items of array ``ptr`` (a data pointer, ``size`` items) from
    ``_at(start, step)``: a kernel's part of it. abi.view_at checks no bounds, so the views
    of all ``count`` loop indices are checked here."""
    last = start + (step or 0) * (count - 1)
    if not (0 <= min(start, last) and max(start, last) + length <= size):
        raise RuntimeError(f"rattle bug: a view of {length} items from {start} (step {step}, "
                           f"{count} times) leaves {ptr}'s {size} items")
    return f"view_at({ptr}, {_at(start, step)}, {length})"


def _ports_section(lay):
    """(start in the index table, length) of the kernels' ports."""
    start = int(lay.ix[IX["ports"]])
    return start, sum(len(kb.ports) for kb in lay.kernels)


def _constant_ports(lay):
    """The text's PORTS: the index table's ports section, with 0 for the blocks of a
    switching type (their ports are read from the table: so every gear keeps the text)."""
    out = []
    for kb in lay.kernels:
        out += [0] * len(kb.ports) if is_switching(kb.spec.cls) else list(kb.ports)
    return out


def _ports_view(lay, kb, port, step, length, count=1):
    """The view of a kernel's port bodies (``port``: where they start in the index table):
    in PORTS, constants that LLVM folds into each kernel's body indices; from the table for
    a switching block."""
    if is_switching(kb.spec.cls):  # a synchroniser: which of them is a kernel is the gear's
        return _view("ix_at", port, step, length, lay.ix.size, count)
    start, size = _ports_section(lay)
    return _view("ports_at", port - start, step, length, max(size, 1), count)


def _call(alias, kb, port, lay, steps=None, count=1):
    """The kernel call of block ``kb`` (ports from ``port`` in the index table); in a loop
    over the ``count`` members of a group when ``steps`` gives the stride of each offset.
    Inputs, outputs and powers are parts of W, from its offsets of U, Y and E."""
    st = steps or {}
    sizes = {"s_at": lay.n_states, "ds_at": lay.n_states, "p_at": lay.p.size, "W_at": lay.nW}

    def part(ptr, base, key, length):
        return _view(ptr, base + getattr(kb, key), st.get(key), length, sizes[ptr], count)

    x = ("x_off", kb.x_len)
    ports = _ports_view(lay, kb, port, st.get("ports"), len(kb.ports), count)
    return (f"{alias}(t, theta, omega, {ports}, "
            f"{part('p_at', 0, 'p_off', kb.p_len)}, {part('s_at', 0, *x)}, "
            f"{part('ds_at', 0, *x)}, {part('W_at', lay.w_U, 'u_off', kb.u_len)}, "
            f"{part('W_at', lay.w_Y, 'y_off', kb.y_len)}, tau, "
            f"{part('W_at', lay.w_E, 'e_off', 3)})")


def _group_loop(alias, lay, run, port_at, err):
    """A loop over the members of a run laid out at equal strides (callsites.runs)."""
    members, steps = run.members, run.steps
    kb = lay.kernels[members[0]]
    lines = [f"    for j in range({len(members)}):", f"        W[{err}] = {members[0] + 1} + j"]
    for w, (u, y) in enumerate(kb.wires):
        lines.append(f"        U[{_at(u, steps['u_off'])}] = Y[{_at(y, steps[('wire', w)])}]")
    lines.append(f"        {_call(alias, kb, port_at[members[0]], lay, steps, len(members))}")
    return lines


def _single_call(alias, lay, j, port_at, err):
    """The call of block j on its own."""
    kb = lay.kernels[j]
    return [f"    W[{err}] = {j + 1}", *(f"    U[{ui}] = Y[{yi}]" for ui, yi in kb.wires),
            f"    {_call(alias, kb, port_at[j], lay)}"]


def _cell(column):
    """Text of a table row's column (row r)."""
    return f"ix[r + {column}]" if column else "ix[r]"


def _table_view(ptr, column, length=None):
    """A view from a table row's offset and length columns (or a constant length)."""
    return f"view_at({ptr}, {_cell(column)}, {length or _cell(column + 1)})"


def _table_loop(alias, lay, gc, err):
    """A loop over the rows of a group called from the index table (callsites.plan)."""
    C = callsites
    end = gc.table + gc.row * len(gc.members)
    lines = [f"    for r in range({gc.table}, {end}, {gc.row}):",
             f"        W[{err}] = {_cell(C.NUMBER)}"]
    if any(lay.kernels[j].wires for j in gc.members):
        lines += [f"        for w in range(r + {C.ROW}, r + {C.ROW} + 2 * {_cell(C.NWIRES)}, 2):",
                  "            W[ix[w]] = W[ix[w + 1]]"]
    state = _table_view("s_at", C.X_OFF), _table_view("ds_at", C.X_OFF)
    lines.append(
        f"        {alias}(t, theta, omega, {_table_view('ix_at', C.PORTS)}, "
        f"{_table_view('p_at', C.P_OFF)}, {state[0]}, {state[1]}, "
        f"{_table_view('W_at', C.U_AT)}, {_table_view('W_at', C.Y_AT)}, tau, "
        f"{_table_view('W_at', C.E_AT, 3)})")
    return lines


def _group_calls(alias, lay, gc, port_at, err):
    """The kernel calls of one group: a table loop (its outputs in W: the rows give their
    places), or its runs (loops and single calls)."""
    if gc.tabled:
        return _table_loop(alias, lay, gc, err)
    lines = []
    for run in gc.runs:
        lines += (_group_loop(alias, lay, run, port_at, err) if run.steps is not None
                  else _single_call(alias, lay, run.members[0], port_at, err))
    return lines


def _clearance_calls(alias, lay, gc, port_at, c, err):
    """The clearance calls of a group whose clearance elements start at ``c``."""
    def call(idx, ports, params):
        return f"X[{idx}], V[{idx}], H[{idx}] = {alias}(theta, omega, {ports}, {params})"

    if gc.tabled:
        C = callsites
        return [f"    for k in range({len(gc.members)}):",
                f"        r = {gc.table} + {gc.row} * k",
                f"        W[{err}] = {_cell(C.NUMBER)}",
                "        " + call(f"{c} + k", _table_view("ix_at", C.PORTS),
                                  _table_view("p_at", C.P_OFF))]
    lines = []
    for run in gc.runs:
        kb = lay.kernels[run.members[0]]
        st, n = run.steps or {}, len(run.members)
        ports = _ports_view(lay, kb, port_at[run.members[0]], st.get("ports"), len(kb.ports),
                            n)
        params = _view("p_at", kb.p_off, st.get("p_off"), kb.p_len, lay.p.size, n)
        if run.steps is None:
            lines += [f"    W[{err}] = {run.members[0] + 1}", "    " + call(c, ports, params)]
        else:
            lines += [f"    for j in range({n}):", f"        W[{err}] = {run.members[0] + 1} + j",
                      "        " + call(f"{c} + j", ports, params)]
        c += n
    return lines


def _stick_call(lay, port_at, err):
    """The joint stick solve of the ideal clutches (core/stick.py), after every kernel but
    those that read the torque at their ports: per clutch the table holds where its ports
    are in the index table, the W index of its outputs and of its energy entries."""
    table = []
    for j in lay.sticks:
        kb = lay.kernels[j]
        table += [port_at[j], lay.w_Y + kb.y_off, lay.w_E + kb.e_off]
    return [f"    # the stick solve of {len(lay.sticks)} ideal clutches",
            f"    W[{err}] = {lay.sticks[0] + 1}",
            f"    stick_solve(tau, p, ix, W, ({', '.join(str(v) for v in table)},), nb, nd, "
            f"{lay.p_mass}, ix[IX_BDOF], {lay.w_stick})"]


def _rhs_function(lay, refs):
    """The lines of ``rhs``: the kernel calls, the equations of motion, the ledger."""
    port_at = port_offsets(lay)  # where each block's ports are in the index table
    movable = set(lay.movable)
    lines = [*_head("rhs", ("t", "s", "p", "ds", "W", "ix")), _bodies(lay, movable),
             "    tau = W[2 * nb:3 * nb]",
             f"    Y = W[{lay.w_Y}:{lay.w_Y + lay.nY}]",
             f"    U = W[{lay.w_U}:{lay.w_U + lay.nU}]",
             f"    E = W[{lay.w_E}:{lay.w_E + lay.nE}]",
             "    for i in range(nb):",
             "        tau[i] = 0.0"]
    # an exception in a kernel cannot cross the loop's function pointer (numba's C wrapper
    # prints it and returns): the number of the kernel being called is kept in W[w_err] and
    # cleared when the rhs completes, so the loop sees which block raised. (A try/except
    # here made the reference rhs compile 3.4x longer.)
    err = lay.nW - 1
    stick_done = not lay.sticks
    for (func, members), gc in zip(lay.groups, lay.calls):
        if not stick_done and lay.kernels[members[0]].spec.cls.reads_port_torque:
            lines += _stick_call(lay, port_at, err)
            stick_done = True
        lines.append(f"    # {lay.kernels[members[0]].spec.cls.name}")
        lines += _group_calls(refs[id(func)], lay, gc, port_at, err)
    if not stick_done:
        lines += _stick_call(lay, port_at, err)
    return lines + [f"    W[{err}] = 0.0", _motion(lay, movable), *_ledger(lay)]


def _clearances_function(lay, refs):
    """The lines of ``clearances``: X, Xdot and the half gap of every clearance element."""
    lines = _head("clearances", ("t", "s", "p", "W", "ix", "X", "V", "H"))
    if not lay.cgroups:
        return lines + ["    return"]
    port_at = port_offsets(lay)
    lines.append(_bodies(lay, set(lay.movable)))
    calls = {gc.members[0]: gc for gc in lay.calls}
    c = 0
    for func, members in lay.cgroups:
        lines += _clearance_calls(refs[id(func)], lay, calls[members[0]], port_at, c,
                                  lay.nW - 1)
        c += len(members)
    return lines + [f"    W[{lay.nW - 1}] = 0.0"]


_ARRAYS = {"s": "NS", "p": "NP", "ds": "NS", "W": "NW", "ix": "NIX", "X": "NCL", "V": "NCL",
           "H": "NCL"}


def _head(name, args):
    """A generated function's decorator, signature and arrays (from data pointers, see
    rattle.core.abi; their sizes are constants of the text)."""
    out = [_JIT, f"def {name}({', '.join(a if a == 't' else a + '_at' for a in args)}):"]
    return out + [f"    {a} = array_at({a}_at, {_ARRAYS[a]})" for a in args if a != "t"] + [
        "    ports_at = address(PORTS)"]


def generate_source(lay):
    """The text of the system module of this layout, and its hash."""
    imports, refs, kern_hashes = _kernel_aliases(lay)
    header = "\n".join(f"IX_{name.upper()} = {i}" for i, name in enumerate(HEADER))
    lines = [f"# Generated by rattle (codegen {CODEGEN_VERSION}). Do not edit: the name is a "
             "hash.", _HEAD.format(header=header), *imports, ""]
    if lay.sticks:
        lines.insert(2, "from rattle.core.stick import stick_solve")
    ports = ", ".join(str(v) for v in _constant_ports(lay)) or "0"
    lines += ["# the body of every port of every kernel, block by block: constants of the text, so",
              "# that LLVM folds each kernel's body indices (the index table's ports section)",
              f"PORTS = np.array([{ports}], dtype=np.int64)",
              f"NS, NP, NW, NIX, NCL = {lay.n_states}, {lay.p.size}, {lay.nW}, {lay.ix.size}, "
              f"{max(len(lay.clearances), 1)}  # the arrays' sizes", "",
              "", *_rhs_function(lay, refs), "", *_clearances_function(lay, refs)]
    text = "\n".join(lines) + "\n"
    # array_at and view_at are compiled into the text's functions, and numba's cache checks
    # the stamp of this file only: the calling convention is part of the hash
    abi = (Path(__file__).parent / "abi.py").read_bytes()
    if lay.sticks:  # the stick solve is compiled into the rhs like a kernel
        abi += (Path(__file__).parent / "stick.py").read_bytes()
    digest = hashlib.sha1("\n".join(kern_hashes).encode() + abi + text.encode()).hexdigest()[:20]
    return text, digest


_loaded = {}


def system_module(lay):
    """Import (writing it first if needed) the system module of this layout, uncompiled."""
    text, digest = generate_source(lay)
    if digest in _loaded:
        return _loaded[digest]
    path = cache_dir() / f"sys_{digest}.py"
    if not path.exists() or path.read_text() != text:
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, path)  # atomic: parallel workers never see half a file
    module = import_system_file(path)
    _loaded[digest] = module
    return module


def compile_system(module, busy=0):
    """Compile (or load from numba's cache) the rhs and clearances of a system module with
    the signatures the loop calls them with; a system new to the machine is compiled with
    a helper process where a core is free for it (``busy``: cores that other compiles
    take meanwhile; :mod:`rattle.core.cocompile`) and marked compiled (``sys_<hash>.ok``).
    Returns (seconds, loaded_from_cache)."""
    if compiled_here(module):
        return 0.0, True  # compiled or loaded by an earlier run of this process
    from .abi import CLEARANCES_SIG, RHS_SIG

    t0 = time.perf_counter()
    hits = misses = 0
    helper, mine = cocompile.start(module, busy)  # new: kernels in a second process too
    try:
        if helper is not None:
            cocompile.compile_kernels(module, mine)
            helper.wait_kernels()
        compile_cached(module.rhs, RHS_SIG.args)
        if helper is not None:
            helper.finish()  # it compiles the clearances: load them from the cache
    except BaseException:
        if helper is not None:
            helper.stop()
        raise
    compile_cached(module.clearances, CLEARANCES_SIG.args)
    for func in (module.rhs, module.clearances):
        hits += sum(func.stats.cache_hits.values())
        misses += sum(func.stats.cache_misses.values())
    cached = misses == 0 and hits > 0
    if not cached or not cocompile.done_marker(module).exists():
        cocompile.mark_compiled(module)
    module._compiled_here = True
    return time.perf_counter() - t0, cached


def compiled_here(module):
    """Has this process compiled (or loaded) the system module already?"""
    return bool(module.__dict__.get("_compiled_here"))


def plugin_kernel_failure(lay, exc):
    """A :class:`ModelError` naming the plugin kernel that numba cannot compile, found by
    compiling each plugin kernel of the model alone; None if none fails (the error was not
    a plugin's: the caller re-raises it). ``exc`` is the error of the system's compile."""
    import inspect
    import re

    from numba import types

    from .errors import ModelError
    from .jit import materialize

    a = types.Array(types.float64, 1, "A")
    ia = types.Array(types.int64, 1, "A")
    sigs = {"kernel": (types.float64, a, a, ia, a, a, a, a, a, a, a),
            "clearance_kernel": (a, a, ia, a)}
    tried = set()
    for kb in lay.kernels:
        cls = kb.spec.cls
        if cls.__module__.startswith("rattle.blocks."):
            continue  # the built-in kernels are compiled by every test run
        for attr, sig in sigs.items():
            func = getattr(cls, attr, None)
            if func is None or (cls, attr) in tried:
                continue
            tried.add((cls, attr))
            try:
                materialize(func).compile(sig)
            except Exception as err:  # numba raises many types, some not its own
                py = getattr(materialize(func), "py_func", func)
                try:
                    file = inspect.getsourcefile(py)
                    line = inspect.getsourcelines(py)[1]
                except (TypeError, OSError):
                    file, line = None, None
                text = re.sub(r"\x1b\[[0-9;]*m", "", f"{type(err).__name__}: {err}")
                first = [ln.strip() for ln in text.splitlines() if ln.strip()][:6]
                users = [k.name for k in lay.kernels if k.spec.cls is cls]
                return ModelError(
                    f"numba cannot compile {attr} {py.__name__!r} of block type "
                    f"{cls.name!r} (blocks {', '.join(users)}); numba says:\n    "
                    + "\n    ".join(first), file, line, f"{cls.name}.{attr}")
    return None
