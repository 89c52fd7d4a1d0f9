"""Check once that a plugin kernel stays inside the arrays it is handed.

The generated rhs hands every kernel views into the system's arrays without bounds checks
(:func:`rattle.core.abi.view_at`): a kernel that writes ``y[len(outputs)]``, ``e[3]`` or
``dx`` past its states writes another block's values or the energy ledger, and nothing
would say so. So before a model's results are trusted, each kernel of a block type that is
not built in (``rattle.blocks``) is run alone, compiled exactly as the rhs calls it, on
guarded arrays (:mod:`rattle.core.kernelprobe`):

- each array is its own buffer with 64 guard entries before and after the part
  the kernel is given; ``theta``, ``omega`` and ``tau`` hold every body of the model, of
  which only those at the block's ports are its own;
- the rule: a kernel writes only ``y`` (its outputs), ``dx`` (its states' derivatives),
  ``e`` (3 entries) and ``tau`` at its port bodies; it reads only its own entries of every
  array (``theta`` and ``omega`` of its port bodies, its ``p``, ``x``, ``u``, ...). A clearance
  kernel writes nothing;
- writes: after a call, every entry outside what the kernel may write must be bitwise what
  it was (the guards hold NaNs with a payload no arithmetic produces);
- reads: the call is repeated with the entries outside what the kernel owns changed (guards,
  other bodies), one array at a time; a result that changes read one of them, and the
  entries are then changed one by one to name it;
- at the model's initial state and parameters, and at two states perturbed from it (seeded,
  small and large), so that both sides of a contact law are likely to be reached. It is a
  trial, not a proof: a branch that none of the three reaches is not checked.

A kernel that breaks the rule is refused (:class:`ModelError`, exit 2) naming its block
type, the model's blocks of that type, the array and the index, at the source line of the
stray access where a run of its Python source finds it (:mod:`rattle.core.kernelreplay`),
else at the kernel's definition. A kernel that passes is marked in ``<cache>/kernelcheck/``
(by the hash of its source file, its name, the lengths of its arrays and
:data:`CHECK_VERSION`): the check costs a kernel's first run only (3-7 ms per block for
the test plugins, beside compiling the kernel, which the rhs needs anyway); a marked kernel
costs a hash of its file (under 0.1 ms a model). Like numba's cache, the hash is of the
kernel's own file: an edited helper in another file is not checked again. A kernel that
raised at every trial state gets no mark (the run reports a kernel that raises).

The check runs from :func:`rattle.core.run.prepare`, so before every command that computes
with a model (run, sweep, modes, response, campbell); ``rattle validate`` does not compile
and does not check kernels.
"""
import hashlib
import inspect
import os

from .cachedir import cache_root
from .errors import ModelError

#: part of every mark: a change of the rule checks every kernel again
CHECK_VERSION = "1"
#: (time offset, relative perturbation) of each trial state; the first is the initial state
TRIALS = ((0.0, 0.0), (1e-3, 1e-3), (0.37, 1.0))
BUILTIN = "rattle.blocks."


def check_layout(lay, trust_builtin=True, marks=True):
    """Check every unmarked kernel of a layout (see the module docstring); raise
    :class:`ModelError` naming the first kernel that writes or reads outside its entries.
    ``trust_builtin=False`` checks the built-in kernels too, ``marks=False`` checks marked
    kernels again and marks none (the tests' oracle)."""
    pending = _pending(lay, trust_builtin, marks)
    if not pending:
        return
    from .system import initial_state, initial_work

    start = initial_state(lay), initial_work(lay)
    for (func, attr, shape), members in pending.items():
        _compile(lay, func)
        judged = 0
        for j in members:
            found, line, n = _check_block(lay, j, func, attr, start)
            if found:
                raise _refusal(lay, func, attr, members, j, found, line)
            judged += n
        if marks and judged:  # a kernel that raised at every trial state has no verdict
            _mark(_key(func, attr, shape))


def _pending(lay, trust_builtin, marks):
    """{(kernel, 'kernel' | 'clearance_kernel', shape): [kernel block index]} of the
    kernels not built in (unless ``trust_builtin`` is False) and not marked."""
    todo = {}
    for attr, groups in (("kernel", lay.groups), ("clearance_kernel", lay.cgroups)):
        for func, members in groups:
            module = getattr(getattr(func, "py_func", func), "__module__", "") or ""
            if trust_builtin and module.startswith(BUILTIN):
                continue
            for j in members:
                kb = lay.kernels[j]
                shape = (kb.p_len, kb.x_len, kb.u_len, kb.y_len, len(kb.ports))
                todo.setdefault((func, attr, shape), []).append(j)
    return {k: v for k, v in todo.items() if not (marks and _marked(_key(*k)))}


def _key(func, attr, shape):
    """The name of a kernel's mark: its source file's hash, its name, the array lengths."""
    from .registry import kernel_source_hash

    py = getattr(func, "py_func", func)
    text = "|".join([CHECK_VERSION, kernel_source_hash(func), py.__module__, py.__qualname__,
                     attr, ",".join(map(str, shape))])
    return hashlib.sha1(text.encode()).hexdigest()[:24]


def _marks():
    return cache_root() / "kernelcheck"


def _marked(key):
    return (_marks() / key).exists()


def _mark(key):
    """Mark a kernel as checked; a cache folder that cannot be written only costs a check
    at every run."""
    try:
        _marks().mkdir(parents=True, exist_ok=True)
        tmp = _marks() / f"{key}.{os.getpid()}.tmp"
        tmp.write_text("ok\n")
        os.replace(tmp, _marks() / key)
    except OSError:
        pass


def _compile(lay, func):
    """Compile (or load) the kernel with the argument types the rhs calls it with; a kernel
    numba cannot compile is reported as the system's compile would report it."""
    from .cocompile import signature
    from .codegen import plugin_kernel_failure
    from .jit import compile_cached, materialize

    disp = materialize(func)
    try:
        compile_cached(disp, signature(disp))
    except Exception as exc:  # numba raises many types, some not its own
        culprit = plugin_kernel_failure(lay, exc)
        if culprit is None:
            raise
        raise culprit from None


def _check_block(lay, j, func, attr, start):
    """The violations of one block's kernel at the trial states, [(verb, array, index)],
    the source line of the first (None if not found) and the number of trial states
    judged (those where the kernel did not raise)."""
    from .jit import materialize
    from .kernelprobe import probe, trial_arrays
    from .kernelreplay import stray_line

    disp = materialize(func)
    found, line, judged = [], None, 0
    for n, (dt, rel) in enumerate(TRIALS):
        t, arrays = trial_arrays(lay, lay.kernels[j], attr, start, dt, rel, seed=n)
        seen = probe(disp, t, arrays, attr)
        if seen is None:
            continue
        judged += 1
        new = [v for v in seen if v not in found]
        if new and line is None:
            line = stray_line(disp.py_func, t, arrays, attr)
        found += new
    return found, line, judged


def _refusal(lay, func, attr, members, j, found, stray_at):
    """The ModelError naming the kernel, its block type and blocks, and each violation; at
    the line of the first stray access where the Python replay found it, else the kernel's."""
    from .kernelprobe import describe

    py = getattr(func, "py_func", func)
    cls = lay.kernels[j].spec.cls
    try:
        file, line = inspect.getsourcefile(py), inspect.getsourcelines(py)[1]
    except (TypeError, OSError):
        file, line = None, None
    blocks = ", ".join(repr(lay.kernels[m].name) for m in members)
    what = "clearance kernel" if attr == "clearance_kernel" else "kernel"
    verbs = sorted({v[0] for v in found}, reverse=True)
    items = [describe(lay, lay.kernels[j], *v) for v in found[:6]]
    if len(found) > 6:
        items.append(f"(and {len(found) - 6} more)")
    rule = ("a clearance kernel only reads theta and omega of its port bodies, its ports and p"
            if attr == "clearance_kernel" else
            "a kernel writes only y[0 .. outputs-1], dx[0 .. states-1], e[0 .. 2] and "
            "tau[ports[k]], and reads only its own entries")
    return ModelError(
        f"the {what} {py.__name__!r} of block type {cls.name!r} (block {blocks}) "
        f"{' and '.join(verbs)} outside the entries it is given:\n    " + "\n    ".join(items)
        + "\n  A stray write changes other blocks' values or the energy ledger; a stray read "
        f"makes its results depend on them. {rule[0].upper() + rule[1:]} "
        "(rattle/core/block.py documents the arguments).",
        file, stray_at or line, f"{cls.name}.{attr}")
