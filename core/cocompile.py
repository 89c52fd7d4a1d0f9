"""A system never compiled on this machine is compiled on two cores: a helper process
takes every other kernel.

About half of a new system's compile is numba compiling the kernels of its blocks, one by
one (4 of 8.5 s for the reference model); the other half is LLVM compiling the rhs they
are inlined into. The kernels do not depend on each other and numba caches each on disk,
so a second process compiles every other kernel while this one compiles the rest; the rhs
then finds the helper's kernels in the cache. The helper goes on with the system's
``clearances`` while this process compiles the rhs.

A system compiled once is marked (``sys_<hash>.ok``): later runs start no helper. With
``RATTLE_NO_BACKGROUND_COMPILE`` set there is none either. A helper that fails or hangs
costs nothing but the wait: this process compiles whatever it did not.
"""
import os
from pathlib import Path
import re
import subprocess
import sys
import time

#: how long this process waits for the helper's kernels before compiling them itself, s
WAIT_S = 300


def kernel_names(module):
    """The kernel aliases of a system module (``_k0``, ``_k1``, ...), in the text's order."""
    names = [n for n in vars(module) if re.fullmatch(r"_k\d+", n)]
    return sorted(names, key=lambda n: int(n[2:]))


def signature(kernel):
    """The argument types the rhs (or clearances) calls ``kernel`` with."""
    from numba import types

    a = types.Array(types.float64, 1, "C")
    i = types.Array(types.int64, 1, "C")
    if kernel.py_func.__code__.co_argcount == 4:  # a clearance function
        return (a, a, i, a)
    return (types.float64, a, a, i, a, a, a, a, a, a, a)


def done_marker(module):
    return Path(module.__file__).with_suffix(".ok")


class Helper:
    """The helper process; :meth:`wait_kernels` returns when its kernels are compiled."""

    def __init__(self, process, marker):
        self.process, self.marker = process, marker

    def wait_kernels(self, timeout=WAIT_S):
        end = time.monotonic() + timeout
        while (not self.marker.exists() and self.process.poll() is None
               and time.monotonic() < end):
            time.sleep(0.02)
        self.marker.unlink(missing_ok=True)

    def stop(self):
        """After a failure here: the helper's work is of no use any more."""
        if self.process.poll() is None:
            self.process.kill()
        self.marker.unlink(missing_ok=True)


def start(module):
    """Start a helper for a system not compiled here before; None when there is nothing
    to share or no process can be started."""
    if os.environ.get("RATTLE_NO_BACKGROUND_COMPILE") or done_marker(module).exists():
        return None
    theirs = kernel_names(module)[1::2]
    if not theirs:
        return None
    marker = Path(module.__file__).with_suffix(f".{os.getpid()}.kernels")
    marker.unlink(missing_ok=True)
    try:
        process = subprocess.Popen(
            [sys.executable, "-c", "from rattle.core import cocompile; cocompile.main()",
             module.__file__, str(marker), *theirs],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            env=dict(os.environ, RATTLE_NO_BACKGROUND_COMPILE="1"))
    except OSError:
        return None
    return Helper(process, marker)


def compile_mine(module):
    """This process's half of the kernels (the helper has the other)."""
    for name in kernel_names(module)[0::2]:
        kernel = getattr(module, name)
        kernel.compile(signature(kernel))


def main():
    """The helper: ``python -c ... SYSTEM_FILE MARKER KERNEL...``."""
    from .abi import CLEARANCES_SIG
    from .codegen import import_system_file

    path, marker, *names = sys.argv[1:]
    module = import_system_file(Path(path))
    for name in names:
        kernel = getattr(module, name)
        try:
            kernel.compile(signature(kernel))
        except Exception:  # the main process compiles it again and reports the error
            pass
    Path(marker).write_text("kernels compiled\n")
    try:
        module.clearances.compile(CLEARANCES_SIG.args)
    except Exception:
        pass
