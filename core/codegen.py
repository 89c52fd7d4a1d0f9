"""Generate the system module of a layout: its right-hand side and clearance function.

The generated text holds the kernel call of every block with its offsets into the
parameter, state, input and output arrays as literal constants (a group of equally laid-out
blocks as one call in a loop), and the DOF of every body a synchroniser cannot move; and
nothing else of the model: no block or model names, no connections (which bodies a block
acts on, and the DOF of a synchroniser's gear, are data, see :mod:`rattle.core.ixtable`).
So one compiled system serves every model with the same blocks in the same canonical
order: all gears of a gearbox, renamed blocks and models, other connections, and every
parameter value.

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
import importlib.util
import os
import sys
import time

from . import registry
from .cachedir import cache_root
from .graph import movable_bodies
from .ixtable import HEADER, port_slices
from .jit import materialize

CODEGEN_VERSION = "3"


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
from numba import njit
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


def _ledger(lay):
    """Energy ledger: work supplied and energy dissipated are states (their derivatives
    are the blocks' powers); kinetic and stored energy are outputs."""
    ne = len(lay.kernels)
    ws, led = lay.w_sys, lay.ledger
    kinetic = _tree_sum([f"p[{lay.p_mass + d}] * s[{lay.ndof + d}] * s[{lay.ndof + d}]"
                         for d in range(lay.ndof)])
    return [f"    ds[{led}] = {_tree_sum([f'E[{3 * k + 2}]' for k in range(ne)])}",
            f"    ds[{led + 1}] = {_tree_sum([f'E[{3 * k + 1}]' for k in range(ne)])}",
            f"    W[{ws}] = 0.5 * {kinetic}",
            f"    W[{ws + 1}] = {_tree_sum([f'E[{3 * k}]' for k in range(ne)])}",
            f"    W[{ws + 2}] = s[{led}]",
            f"    W[{ws + 3}] = s[{led + 1}]"]


def _bodies(lay, movable):
    """Positions and speeds of the bodies from the DOFs: theta = ratio * q (p[i] is body
    i's ratio). Written out for every body whose DOF never changes; read from the index
    table for the movable ones (see graph.movable_bodies)."""
    lines = [f"    nb = {len(lay.bodies)}", f"    nd = {lay.ndof}", "    theta = W[0:nb]",
             "    omega = W[nb:2 * nb]"]
    for i, d in enumerate(lay.body_dof):
        if i in movable:
            continue
        if d < 0:
            lines += [f"    theta[{i}] = 0.0", f"    omega[{i}] = 0.0"]
        else:
            lines += [f"    theta[{i}] = p[{i}] * s[{d}]",
                      f"    omega[{i}] = p[{i}] * s[{lay.ndof + d}]"]
    if movable:
        lines += ["    bd = ix[IX_BDOF]",
                  "    for k in range(ix[IX_MOVABLE], ix[IX_MOVABLE] + ix[IX_NMOVABLE]):",
                  "        i = ix[k]",
                  "        theta[i] = p[i] * s[ix[bd + i]]",
                  "        omega[i] = p[i] * s[nd + ix[bd + i]]"]
    return "\n".join(lines)


def _motion(lay, movable):
    """dq/dt = v; M dv/dt = sum of ratio * tau over the DOF's bodies (the movable bodies'
    share added from the index table)."""
    nd, nb = lay.ndof, len(lay.bodies)
    lines = ["    # equations of motion"]
    for d in range(nd):
        force = " + ".join(f"p[{i}] * tau[{i}]" for i, bd in enumerate(lay.body_dof)
                           if bd == d and i not in movable) or "0.0"
        lines += [f"    ds[{d}] = s[{nd + d}]", f"    ds[{nd + d}] = {force}"]
    if movable:
        lines += ["    for k in range(ix[IX_MOVABLE], ix[IX_MOVABLE] + ix[IX_NMOVABLE]):",
                  "        i = ix[k]",
                  "        ds[nd + ix[bd + i]] += p[i] * tau[i]"]
    lines += [f"    ds[{nd + d}] *= p[{nb + d}]" for d in range(nd)]
    return "\n".join(lines)


def _views(kb):
    """Arguments of a kernel call: constant views into the system's arrays."""
    x = f"{kb.x_off}:{kb.x_off + kb.x_len}"
    return (f"p[{kb.p_off}:{kb.p_off + kb.p_len}], s[{x}], ds[{x}], "
            f"U[{kb.u_off}:{kb.u_off + kb.u_len}], Y[{kb.y_off}:{kb.y_off + kb.y_len}], tau, "
            f"E[{kb.e_off}:{kb.e_off + 3}]")


def _affine_group(lay, members):
    """For a group of blocks laid out at equal strides (same parameter, state, input and
    output lengths, same wiring shape), the start and stride of every offset; else None.

    Such a group is called in a loop over its members instead of one call site each: one
    inlined copy of the kernel instead of n keeps the rhs small enough for LLVM to compile
    quickly (the reference rhs: 6 s -> 2 s), at nearly the same speed."""
    kbs = [lay.kernels[j] for j in members]
    if len(kbs) < 3:
        return None
    first = kbs[0]
    fields = ("p_off", "x_off", "u_off", "y_off", "e_off")
    lengths = ("p_len", "x_len", "u_len", "y_len")
    if any(getattr(kb, f) != getattr(first, f) for kb in kbs for f in lengths):
        return None
    shape = [u - first.u_off for u, _ in first.wires]
    if any(len(kb.ports) != len(first.ports)
           or [u - kb.u_off for u, _ in kb.wires] != shape for kb in kbs):
        return None  # the same inputs must be wired in every member
    out = {}
    for f in fields:
        step = getattr(kbs[1], f) - getattr(first, f)
        if any(getattr(kb, f) != getattr(first, f) + i * step for i, kb in enumerate(kbs)):
            return None
        out[f] = (getattr(first, f), step)
    wires = []
    for w in range(len(first.wires)):
        ys = [kb.wires[w][1] for kb in kbs]
        ystep = ys[1] - ys[0]
        if any(y != ys[0] + i * ystep for i, y in enumerate(ys)):
            return None
        wires.append((first.wires[w][0] - first.u_off, ys[0], ystep))
    out["wires"] = wires
    return out


def _loop_call(lay, alias, members, aff, port_first):
    """A loop over the members of an affine group (see _affine_group)."""
    kb = lay.kernels[members[0]]
    npt = len(kb.ports)

    def at(field, length):
        start, step = aff[field]
        lo = f"{start} + {step} * j" if step else f"{start}"
        return f"{lo}:{lo} + {length}"

    lines = [f"    for j in range({len(members)}):"]
    for du, y0, ystep in aff["wires"]:
        u0, ustep = aff["u_off"]
        ui = f"{u0 + du} + {ustep} * j" if ustep else f"{u0 + du}"
        yi = f"{y0} + {ystep} * j" if ystep else f"{y0}"
        lines.append(f"        U[{ui}] = Y[{yi}]")
    x = at("x_off", kb.x_len)
    lines.append(
        f"        {alias}(t, theta, omega, ix[{port_first} + {npt} * j:{port_first} + "
        f"{npt} * j + {npt}], p[{at('p_off', kb.p_len)}], s[{x}], ds[{x}], "
        f"U[{at('u_off', kb.u_len)}], Y[{at('y_off', kb.y_len)}], tau, E[{at('e_off', 3)}])")
    return lines


def generate_source(lay):
    """The text of the system module of this layout, and its hash."""
    imports, refs, kern_hashes = _kernel_aliases(lay)
    header = "\n".join(f"IX_{name.upper()} = {i}" for i, name in enumerate(HEADER))
    lines = [f"# Generated by rattle (codegen {CODEGEN_VERSION}). Do not edit: the name is a "
             "hash.", _HEAD.format(header=header), *imports, ""]
    # ports are data (the index table), so that moving a block to other bodies, or
    # engaging another synchroniser of a gearbox, keeps the text
    port_at = port_slices(lay)
    movable = {lay.body_index[b] for b in movable_bodies(lay.model)}
    bodies = _bodies(lay, movable)
    lines += ["", _JIT, "def rhs(t, s, p, ds, W, ix):", bodies,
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
    for func, members in lay.groups:
        lines.append(f"    # {lay.kernels[members[0]].spec.cls.name}")
        aff = _affine_group(lay, members)
        if aff is not None:
            first = int(port_at[members[0]].split("[")[1].split(":")[0])
            loop = _loop_call(lay, refs[id(func)], members, aff, first)
            lines += [loop[0], f"        W[{err}] = {members[0] + 1} + j", *loop[1:]]
            continue
        for j in members:
            kb = lay.kernels[j]
            lines.append(f"    W[{err}] = {j + 1}")
            lines += [f"    U[{ui}] = Y[{yi}]" for ui, yi in kb.wires]
            lines.append(f"    {refs[id(func)]}(t, theta, omega, {port_at[j]}, {_views(kb)})")
    lines.append(f"    W[{err}] = 0.0")
    lines += [_motion(lay, movable), *_ledger(lay), "", _JIT,
              "def clearances(t, s, p, W, ix, X, V, H):"]
    if lay.cgroups:
        lines += [bodies]
        c = 0
        for func, members in lay.cgroups:
            for j in members:
                kb = lay.kernels[j]
                lines.append(f"    W[{lay.nW - 1}] = {j + 1}")
                lines.append(f"    X[{c}], V[{c}], H[{c}] = {refs[id(func)]}(theta, omega, "
                             f"{port_at[j]}, p[{kb.p_off}:{kb.p_off + kb.p_len}])")
                c += 1
        lines.append(f"    W[{lay.nW - 1}] = 0.0")
    else:
        lines.append("    return")
    text = "\n".join(lines) + "\n"
    digest = hashlib.sha1(("\n".join(kern_hashes) + text).encode()).hexdigest()[:20]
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
    materialize()  # the kernels' module globals must be numba dispatchers from here on
    name = f"rattle_sys_{digest}"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    _loaded[digest] = module
    return module


def compile_system(module):
    """Compile (or load from numba's cache) the rhs and clearances of a system module with
    the signatures the loop calls them with. Returns (seconds, loaded_from_cache)."""
    from .loops import CLEARANCES_SIG, RHS_SIG

    t0 = time.perf_counter()
    hits = misses = 0
    for func, sig in ((module.rhs, RHS_SIG), (module.clearances, CLEARANCES_SIG)):
        func.compile(sig.args)
        hits += sum(func.stats.cache_hits.values())
        misses += sum(func.stats.cache_misses.values())
    return time.perf_counter() - t0, misses == 0 and hits > 0
