"""A system never compiled on this machine is compiled on two cores: a helper process
takes part of its kernels.

About half of a new system's compile is numba compiling the kernels of its blocks, one by
one (4 of 8.5 s for the reference model); the other half is LLVM compiling the rhs they
are inlined into. numba caches each kernel on disk, so a second process compiles some of
them while this one compiles the others; the rhs then finds the helper's kernels in the
cache. The helper also takes the clearance functions and, once its kernels are done, the
system's ``clearances``, while this process compiles the rhs. A helper needs a core of its
own: while the integration loop compiles in another process (a machine's first run), a
2-core machine has none to spare, and a helper there only took turns with this process
(the reference model's first run took 2 s longer with it than without).

No function is compiled by both processes: kernels that call a common jit helper (say
``mesh_response``) go to the same process. numba's cache index is not locked: two
processes saving different signatures of one function at once could leave an index entry
pointing at the other signature's machine code.

A system compiled once is marked (``sys_<hash>.ok``), and so are its kernels
(``systems/kernels_compiled.txt``: source hash and name of each): later runs of the system
start no helper, and a new system hands the helper only kernels never compiled here. With
``RATTLE_NO_BACKGROUND_COMPILE`` set, or a cache folder that is not writable, there is no
helper. A helper that fails costs nothing but the time until it ends (at most
:data:`WAIT_S` for its kernels, :data:`GRACE_S` for its clearances): this process then
compiles what it did not, and reports the errors.
"""
import os
from pathlib import Path
import re
import subprocess
import sys
import time
import types

#: how long this process waits for the helper's kernels before compiling them itself, s
WAIT_S = 120
#: how long it waits for the helper's clearances once its rhs is compiled, s
GRACE_S = 10


def kernel_names(module):
    """The kernel aliases of a system module (``_k0``, ``_k1``, ...), in the text's order."""
    names = [n for n in vars(module) if re.fullmatch(r"_k\d+", n)]
    return sorted(names, key=lambda n: int(n[2:]))


def _is_clearance(kernel):
    return kernel.py_func.__code__.co_argcount == 4


def signature(kernel):
    """The argument types the rhs (or clearances) calls ``kernel`` with."""
    from numba import types as nt

    a = nt.Array(nt.float64, 1, "C")
    i = nt.Array(nt.int64, 1, "C")
    if _is_clearance(kernel):
        return (a, a, i, a)
    return (nt.float64, a, a, i, a, a, a, a, a, a, a)


def callees(func, seen=None):
    """{id: bytecode size} of ``func`` and of the jit functions it calls, transitively: by
    a global name, as an attribute of a module it names (``helpers.h``), or held in a
    closure. The sizes stand in for the compile times."""
    seen = {} if seen is None else seen
    py = getattr(func, "py_func", None)
    seen[id(func)] = len(py.__code__.co_code) if py is not None else 0
    if py is None:
        return seen
    names = py.__code__.co_names
    found = [py.__globals__.get(name) for name in names]
    for value in list(found):
        if isinstance(value, types.ModuleType):
            found += [getattr(value, name, None) for name in names]
    found += [cell.cell_contents for cell in (py.__closure__ or ())
              if cell.cell_contents is not None]
    for value in found:
        if hasattr(value, "py_func") and id(value) not in seen:
            callees(value, seen)
    return seen


def split(module, names=None):
    """(this process's kernel aliases, the helper's) among ``names`` (default: all):
    kernels that share a jit function are kept together; every group holding a clearance
    function goes to the helper (which compiles ``clearances`` too), then the other groups,
    largest first, to the side with less bytecode to compile."""
    names = kernel_names(module) if names is None else names
    groups = []  # [(set of aliases, {callee id: size})]
    for name in names:
        reach = callees(getattr(module, name))
        joined = [g for g in groups if g[1].keys() & reach.keys()]
        merged = ({name}.union(*(g[0] for g in joined)), reach)
        for g in joined:
            merged[1].update(g[1])
        groups = [g for g in groups if not any(g is j for j in joined)] + [merged]
    sides = {"mine": ([], 0), "theirs": ([], 0)}

    def put(side, aliases, reach):
        got, size = sides[side]
        sides[side] = (got + sorted(aliases), size + sum(reach.values()))

    rest = []
    for aliases, reach in groups:
        if any(_is_clearance(getattr(module, a)) for a in aliases):
            put("theirs", aliases, reach)
        else:
            rest.append((aliases, reach))
    for aliases, reach in sorted(rest, key=lambda g: -sum(g[1].values())):
        put("theirs" if sides["theirs"][1] < sides["mine"][1] else "mine", aliases, reach)
    return (sorted(sides["mine"][0], key=names.index),
            sorted(sides["theirs"][0], key=names.index))


def _ledger():
    """The file that lists the kernels compiled on this machine (source hash, name)."""
    from .cachedir import cache_root

    return cache_root() / "systems" / "kernels_compiled.txt"


def _kernel_key(kernel):
    from .registry import kernel_source_hash

    py = kernel.py_func
    return f"{kernel_source_hash(kernel)} {py.__module__}.{py.__qualname__}"


def uncompiled(module):
    """The kernel aliases of a module never compiled on this machine (by this ledger)."""
    try:
        done = set(_ledger().read_text().splitlines())
    except OSError:
        done = set()
    return [n for n in kernel_names(module) if _kernel_key(getattr(module, n)) not in done]


def mark_compiled(module):
    """Record the module's kernels (and the system) as compiled; a read-only cache: no."""
    try:
        new = uncompiled(module)
        if new:
            with open(_ledger(), "a") as fh:  # appends of a few lines: no lock needed
                fh.write("".join(_kernel_key(getattr(module, n)) + "\n" for n in new))
        marker = done_marker(module)
        if not marker.exists():
            marker.write_text("compiled\n")
    except OSError:
        pass


def done_marker(module):
    return Path(module.__file__).with_suffix(".ok")


class Helper:
    """The helper process; :meth:`wait_kernels` returns when its kernels are compiled,
    :meth:`finish` when it has ended."""

    def __init__(self, process, marker):
        self.process, self.marker = process, marker

    def wait_kernels(self):
        end = time.monotonic() + WAIT_S
        while (not self.marker.exists() and self.process.poll() is None
               and time.monotonic() < end):
            time.sleep(0.02)
        if self.process.poll() is None and not self.marker.exists():
            self.stop()  # hung: this process compiles everything itself

    def finish(self):
        """Wait for the helper's clearances (a little), then reap it."""
        try:
            self.process.wait(timeout=GRACE_S)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        self.marker.unlink(missing_ok=True)

    def stop(self):
        """After a failure or a hang: the helper's work is of no use any more."""
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait()
        self.marker.unlink(missing_ok=True)


def cpus():
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def start(module, busy=0):
    """Start a helper for a system not compiled here before; None when there is nothing
    to share (every kernel compiled here before, or too few), no core is free for it
    (``busy``: the cores that other compiles take meanwhile, such as the loop's), the
    cache is not writable, or no process can be started. Returns (helper or None, the
    kernel aliases this process compiles first)."""
    names = kernel_names(module)
    folder = Path(module.__file__).parent
    if (os.environ.get("RATTLE_NO_BACKGROUND_COMPILE") or done_marker(module).exists()
            or not os.access(folder, os.W_OK) or cpus() - busy < 2):
        return None, names
    new = [n for n in uncompiled(module)
           if getattr(getattr(module, n), "_can_compile", True)]
    mine, theirs = split(module, new)
    if not theirs or not mine:
        return None, names
    try:
        marker = Path(module.__file__).with_suffix(f".{os.getpid()}.kernels")
        marker.unlink(missing_ok=True)
        process = subprocess.Popen(
            [sys.executable, "-c", "from rattle.core import cocompile; cocompile.main()",
             module.__file__, str(marker), str(os.getpid()), *theirs],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            env=dict(os.environ, RATTLE_NO_BACKGROUND_COMPILE="1"))
    except OSError:  # no process: compile everything here
        return None, names
    return Helper(process, marker), mine


def compile_kernels(module, names):
    """Compile the kernels ``names`` of a system module. A kernel that cannot be compiled
    here (a plugin's with a signature of its own, one that fails) is left to the rhs's
    compile, which uses it as it is or reports the error."""
    for name in names:
        kernel = getattr(module, name)
        if not getattr(kernel, "_can_compile", True):
            continue
        try:
            kernel.compile(signature(kernel))
        except Exception:
            pass


def main():
    """The helper: ``python -c ... SYSTEM_FILE MARKER PARENT_PID KERNEL...``."""
    from .abi import CLEARANCES_SIG
    from .jit import import_system_file

    path, marker, parent, *names = sys.argv[1:]
    module = import_system_file(Path(path))
    compile_kernels(module, names)
    if os.getppid() != int(parent):
        return  # the run that started it has ended: nobody waits for the marker
    Path(marker).write_text("kernels compiled\n")
    try:
        module.clearances.compile(CLEARANCES_SIG.args)
    except Exception:
        pass
