"""Find the line of a refused kernel's stray access by running its Python source once.

:mod:`rattle.core.kernelcheck` sees what the compiled kernel did to its arrays, not where in
the source it did it. The kernel's Python function (``py_func``) is run here on the same
entries, each array watched: the first index outside the entries it may read (or write)
raises, and the traceback gives the line. Best effort: a stray access inside a compiled
helper, or Python semantics that differ from numba's (an exception numba's error model does
not raise), give no line.
"""
import numpy as np


class _Stray(Exception):
    pass


class _Watched(np.ndarray):
    """An array that raises :class:`_Stray` on an index outside ``own`` (read) or
    ``write`` (write); numpy's own IndexError past the end counts as stray too."""

    def _indices(self, key):
        try:
            return np.arange(self.size)[key]
        except IndexError:
            raise _Stray() from None

    def __getitem__(self, key):
        idx = self._indices(key)
        if not np.all(self._own[idx]):
            raise _Stray()
        return np.ndarray.__getitem__(self.view(np.ndarray), key)

    def __setitem__(self, key, value):
        idx = self._indices(key)
        if not np.all(self._write[idx]):
            raise _Stray()
        np.ndarray.__setitem__(self.view(np.ndarray), key, value)


def _watch(arg, values):
    out = np.array(values, copy=True).view(_Watched)
    out._own, out._write = arg.own, arg.write
    return out


def stray_line(py_func, t, args, attr):
    """The line of ``py_func``'s source file where it first reads or writes outside its
    entries of ``args`` (kernelprobe.Arg), or None."""
    arrays = [_watch(a, a.values) for a in args]
    code = py_func.__code__
    try:
        if attr == "clearance_kernel":
            py_func(*arrays)
        else:
            py_func(t, *arrays)
    except _Stray as exc:
        tb, line = exc.__traceback__, None
        while tb is not None:
            if tb.tb_frame.f_code.co_filename == code.co_filename:
                line = tb.tb_lineno  # the deepest frame in the kernel's file
            tb = tb.tb_next
        return line
    except Exception:  # Python semantics numba does not share: no line
        return None
    return None
