"""The decorator of compiled block code: kernels and the helpers they call.

``@jit`` is numba's ``njit`` with the three settings every kernel needs:

- ``cache=True``: compiled once per machine, loaded from numba's on-disk cache after that;
- ``error_model="numpy"``: a float division by zero gives inf/nan instead of raising; with
  numba's default (Python) error model a call that *might* raise costs ~30-100x more;
- ``_nrt=False``: no reference counting of arrays. Kernels only read and write the views
  into the system's arrays that the rhs hands them (the caller owns that memory); numba's
  atomic reference counts on every array argument were most of the cost of a call. Such a
  function must not allocate arrays (``np.empty`` and friends fail to compile) or return one.

Plugin blocks should use it too (``from rattle.core.jit import jit``); a kernel compiled
with plain ``njit`` works, only slower.

:func:`compile_cached` loads a dispatcher's machine code from numba's cache without
numba's set-up for compiling (the system's rhs and the loop: 0.15-0.6 s of a warm run);
:func:`entry_point` calls compiled code again and again without numba's dispatch.

numba itself is imported only when compiled code is first needed: ``rattle validate``,
``graph`` and ``blocks`` never pay its import (0.15 s). Until then a decorated function is
a :class:`LazyJit`; :func:`materialize` turns every one into its numba dispatcher, in the
modules that hold it, before anything is compiled (numba resolves a kernel's helpers through
its module's globals).
"""
import sys
from types import MethodType

_created = []  # every LazyJit, in creation order
_done = False


class LazyJit:
    """A function to be compiled by numba with ``options``, once compiled code is needed.

    Calling it, or asking for any dispatcher attribute, materializes all of them."""

    def __init__(self, func, options):
        self.py_func = func
        self.options = options
        self.dispatcher = None
        self.__name__ = func.__name__
        self.__qualname__ = func.__qualname__
        self.__module__ = func.__module__
        self.__doc__ = func.__doc__
        self.__wrapped__ = func
        _created.append(self)

    def __call__(self, *args, **kwargs):
        return materialize(self)(*args, **kwargs)

    def __getattr__(self, name):
        # only for attributes of the dispatcher; never for dunders or before __init__ ran
        # (copy, pickle and hasattr probes must not recurse or import numba)
        if name.startswith("__") or "dispatcher" not in self.__dict__:
            raise AttributeError(name)
        return getattr(materialize(self), name)

    def __repr__(self):
        return f"<rattle jit {self.__module__}.{self.__qualname__}>"


def materialize(obj=None):
    """Replace every :class:`LazyJit` by its numba dispatcher in the modules that hold it;
    return the dispatcher of ``obj`` (or ``obj`` itself if it is not lazy)."""
    global _done
    if _created and not (_done and all(lz.dispatcher is not None for lz in _created)):
        from numba import njit

        for lz in _created:
            if lz.dispatcher is None:
                lz.dispatcher = njit(**lz.options)(lz.py_func)
        modules = {lz.__module__ for lz in _created}
        modules.update(name for name in sys.modules
                       if name.startswith(("rattle.", "rattle_plugin_")))
        for name in modules:
            module = sys.modules.get(name)
            space = getattr(module, "__dict__", None)
            if not space:
                continue
            for key, value in list(space.items()):
                if isinstance(value, LazyJit):
                    space[key] = value.dispatcher
        _done = True
    if isinstance(obj, LazyJit):
        return obj.dispatcher
    return obj


def _decorator(**options):
    def decorate(func):
        if _done:  # numba is loaded already: no need to wait
            from numba import njit

            return njit(**options)(func)
        return LazyJit(func, options)

    return decorate


jit = _decorator(cache=True, error_model="numpy", _nrt=False)

#: for a scalar helper that Python code also calls element-wise on whole arrays (numba then
#: allocates the result, which needs reference counting); from a kernel it costs the same
jit_nrt = _decorator(cache=True, error_model="numpy")


def compile_cached(dispatcher, signature):
    """``dispatcher.compile(signature)``, loaded from numba's cache without numba's set-up.

    Before every cache load numba refreshes its target context, and the first refresh
    imports and registers all its lowering and typing implementations (0.15-0.2 s of a
    warm run; 0.6 s where scipy is installed, which it then imports). Only compiling needs
    them, and numba's compiler refreshes again before it compiles. Linking cached object
    code needs only the runtime's symbols (NRT), and calling it with a function pointer
    needs numba's first-class function types. So this dispatcher's cache loads without the
    refresh; a miss compiles exactly as before. A numba whose ``Cache.load_overload`` is
    not the one replaced here keeps its own.
    """
    cache = getattr(dispatcher, "_cache", None)
    if _lean_load_applies(cache):
        cache.load_overload = MethodType(_load_overload_lean, cache)
    return dispatcher.compile(signature)


def _lean_load_applies(cache):
    """Is ``cache`` numba's on-disk cache with the ``load_overload`` this module replaces
    (a refresh, then ``_load_overload`` in numba's I/O guard)? Anything else keeps numba's
    own load: a numba that changes that method falls back rather than breaks."""
    try:
        from numba.core.caching import Cache

        method = Cache.load_overload
        return (type(cache).load_overload is method
                and method.__code__.co_names == _LOAD_OVERLOAD_NAMES
                and callable(getattr(cache, "_load_overload", None)))
    except (ImportError, AttributeError):
        return False


#: the names numba 0.68's Cache.load_overload uses, and nothing else
_LOAD_OVERLOAD_NAMES = ("refresh", "_guard_against_spurious_io_errors", "_load_overload")


def _load_overload_lean(cache, sig, target_context):
    """numba's ``Cache.load_overload`` less its ``target_context.refresh()``."""
    import numba.experimental.function_type  # noqa: F401 (typeof of cfuncs, function pointers)
    from numba.core.runtime import rtsys

    rtsys.initialize(target_context)  # the NRT symbols cached code may link against
    with cache._guard_against_spurious_io_errors():
        return cache._load_overload(sig, target_context)


def entry_point(dispatcher, args):
    """The compiled function that ``dispatcher(*args)`` would call, to call it again and again
    with arguments of these types without numba's dispatch.

    A dispatcher types every argument at every call to choose its overload: about 20 us for
    the loop's 25 arguments, two function pointers among them (typing those builds a new
    function type each time), against 5 us for the call itself. The overload is looked up
    once here, from the types of ``args``; without one of exactly those types the dispatcher
    itself is returned (it then compiles, or raises numba's TypeError). The entry point
    checks little of what it is given later (an array's item size, not its dtype, layout
    or dimensions): call it only with arguments of the types of ``args``."""
    key = tuple(dispatcher.typeof_pyval(a) for a in args)
    cres = dispatcher.overloads.get(key)
    return dispatcher if cres is None else cres.entry_point


def import_file(path, name):
    """Import the generated module at ``path`` (a system or a loop) as ``name``."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def import_system_file(path):
    """Import a written system module (``sys_<hash>.py``, :mod:`rattle.core.codegen`),
    uncompiled."""
    materialize()  # the kernels' module globals must be numba dispatchers from here on
    return import_file(path, f"rattle_{path.stem}")
