"""The block registry: entry points of the group ``rattle.blocks`` plus plugins named by a model.

Built-in blocks register exactly like third-party ones: each is an entry point
``NAME = "module:Class"`` in the group ``rattle.blocks``. A model file may also name plugin
modules (``plugins: [my_pkg.blocks]``) or files (``plugins: [./my_blocks.py]``); only what the
user names is imported.

Plugins are code: importing one runs it with the user's rights, like any Python import, and
``rattle validate`` imports them too (it needs their block definitions to check the model).
Name only plugins you trust. What rattle guards against is a plugin doing by accident what
it must not:

- a plugin that ends the process while imported (``sys.exit``) is a plugin error;
- a plugin cannot replace an installed block type (built-in, or an entry point) unless its
  class says so (``replaces = "inertia"``, the name it takes over), and a ``replaces`` must
  do what it says: name the class's own type, an installed one, and replace a body by a
  body of its kind, any other block by a block that is not a body;
- two plugins of one model cannot define the same block type (the error names both files);
- a module name must be an installed module outside Python's standard library
  (``plugins: [os]`` is refused before anything is imported).
"""
import hashlib
import importlib
import importlib.util
import inspect
import sys
import threading
from importlib import metadata
from pathlib import Path

from .block import Block, Body, Constraint
from .errors import ModelError

GROUP = "rattle.blocks"

_registry = None  # name -> Block subclass
_origin = {}  # name -> text saying where it came from
_installed = {}  # name -> (class, origin) of an entry point (what a plugin may replace)
_registered = {}  # name -> (class, origin) of a type added with register()
#: held by load_model while it forgets and loads plugins and resolves its block types, so
#: that threads loading models at once (a dask worker's threads) see consistent types
LOCK = threading.RLock()


def _entry_points():
    eps = metadata.entry_points()
    if hasattr(eps, "select"):
        return list(eps.select(group=GROUP))
    return list(eps.get(GROUP, []))  # pragma: no cover (Python < 3.10)


def registry():
    """Every registered block type, by name (entry points loaded on first use)."""
    global _registry
    if _registry is None:
        _registry = {}
        for ep in _entry_points():
            if ep.name in _registry:
                # the same distribution seen twice (editable installs) is no conflict
                if _origin[ep.name] != f"entry point {ep.value}":
                    print(f"rattle: block type {ep.name!r} is defined twice, by the entry "
                          f"points {_origin[ep.name][12:]} and {ep.value}: the second is "
                          f"ignored", file=sys.stderr)
                continue
            try:
                _register(ep.load(), ep.name, f"entry point {ep.value}")
                _installed[ep.name] = (_registry[ep.name], _origin[ep.name])
            except Exception as exc:  # a broken plugin must not break the others
                print(f"rattle: cannot load block {ep.name!r} ({ep.value}): {exc}", file=sys.stderr)
    return _registry


def _register(cls, name=None, origin=""):
    """Add a block class under ``name``. Entry points take the place they find; a plugin
    or :func:`register` is refused (TypeError) a type that a plugin of the same model
    defined already, an installed or registered type unless its class says ``replaces``,
    and a ``replaces`` that would not take over that type (see :func:`_check_replaces`)."""
    if not (isinstance(cls, type) and issubclass(cls, Block)):
        raise TypeError(f"{cls!r} is not a rattle Block")
    name = name or cls.name
    if not name:
        raise TypeError(f"{cls.__name__} has no block name")
    if cls.kernel is None and not issubclass(cls, (Body, Constraint)):
        raise TypeError(f"block {name!r} has no kernel")
    old = _registry.get(name)
    same = old is cls or (old is not None and _key(old) == _key(cls))
    if not origin.startswith("entry point"):
        if old is not None and not same and _origin.get(name, "").startswith("plugin "):
            # two plugins of one model (or one plugin twice): neither may win in silence
            raise TypeError(f"block type {name!r} is defined twice: by {_where(old)} and by "
                            f"{_where(cls)}")
        _check_replaces(cls, name)
        if old is not None and not same and cls.__dict__.get("replaces") != name:
            what = ("a built-in block type" if old.__module__.startswith("rattle.blocks.")
                    else f"installed ({_origin.get(name)})")
            raise TypeError(f"{name!r} is {what}; a plugin replaces it only if its class "
                            f"says replaces = {name!r}")
    _registry[name] = cls
    _origin[name] = origin
    return cls


def _check_replaces(cls, name):
    """A class's ``replaces`` must do what it says: name the type the class registers as
    (its own ``name``), a type installed (built-in, an entry point) or registered, and
    replace a body by a body of the same kind and a block that is not a body by one that is
    not. Raise TypeError naming the class and its file otherwise."""
    target = cls.__dict__.get("replaces")
    if target is None:
        return
    who = f"{_where(cls)} says replaces = {target!r}"
    if target != name:
        raise TypeError(f"{who}, but registers as {name!r}: a class replaces the block type of "
                        f"its own name (set name = {target!r}, or drop replaces)")
    installed = _registered.get(name) or _installed.get(name)
    if installed is None:
        raise TypeError(f"{who}, but no block type {target!r} is installed: there is nothing "
                        f"to replace (drop replaces to add a new type)")
    old = installed[0]
    if issubclass(old, Body) != issubclass(cls, Body):
        kind = ("is a body and {} is not" if issubclass(old, Body) else
                "is not a body and {} is one").format(cls.__name__)
        raise TypeError(f"{who}, but {target!r} {kind}: a body "
                        f"is replaced by a subclass of rattle.core.block.Body, any other block "
                        f"by a block that is not a body")
    if issubclass(old, Body) and (old.kind, old.fixed) != (cls.kind, cls.fixed):
        raise TypeError(f"{who}, but {target!r} is a {'fixed ' * old.fixed}{old.kind} body and "
                        f"{cls.__name__} a {'fixed ' * cls.fixed}{cls.kind} one")


def _where(cls):
    """'class NAME (FILE)' of a block class, for messages."""
    path = source_of(cls)[0] or cls.__module__
    return f"class {cls.__qualname__} ({path})"


def _key(cls):
    """The same class imported twice (a plugin file loaded again) is not a replacement."""
    return (cls.__module__, cls.__qualname__)


def forget_plugins():
    """Drop the block types that model files' plugins registered (a replaced built-in gets
    its installed class back). ``load_model`` calls it first, so that a model sees the
    installed types and its own plugins only, never those of a model loaded before it in
    the same process; types registered with :func:`register` stay."""
    registry()
    for name in [n for n, o in _origin.items() if o.startswith("plugin ")]:
        if name in _registered:
            _registry[name], _origin[name] = _registered[name]
        elif name in _installed:
            _registry[name], _origin[name] = _installed[name]
        else:
            _registry.pop(name, None)
            _origin.pop(name, None)


def register(cls):
    """Register a block class at run time (usable as a decorator)."""
    registry()
    out = _register(cls, cls.name, f"module {cls.__module__}")
    _registered[cls.name] = (cls, _origin[cls.name])
    return out


def get(name):
    return registry().get(name)


def origin(name):
    registry()
    return _origin.get(name, "")


def blocks_in_module(module):
    """Block classes a plugin module offers: its ``BLOCKS`` list, else the classes it defines."""
    listed = getattr(module, "BLOCKS", None)
    if listed is not None:
        return list(listed)
    return [
        obj
        for _, obj in inspect.getmembers(module, inspect.isclass)
        if issubclass(obj, Block) and obj.__module__ == module.__name__ and obj.name
    ]


def plugin_module_name(path):
    """A stable module name for a plugin file (so generated code can import it again)."""
    digest = hashlib.sha1(str(Path(path).resolve()).encode()).hexdigest()[:12]
    return f"rattle_plugin_{Path(path).stem}_{digest}"


def import_plugin_file(path):
    """Import a plugin from a file path; idempotent."""
    path = Path(path).resolve()
    name = plugin_module_name(path)
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def load_plugin(spec, base_dir, file=None, line=None, field="plugins"):
    """Load a plugin named in a model file: a ``.py`` path or a module name."""
    registry()
    try:
        if spec.endswith(".py") or "/" in spec or "\\" in spec:
            path = (Path(base_dir) / spec).resolve()
            if not path.is_file():
                raise ModelError(f"plugin file {str(path)!r} not found", file, line, field)
            module = import_plugin_file(path)
        else:
            _check_module_name(spec, file, line, field)
            module = importlib.import_module(spec)
    except ModelError:
        raise
    except SystemExit as exc:  # the plugin tried to end rattle
        raise ModelError(f"plugin {spec!r} called sys.exit({exc.code!r}) while being imported",
                         file, line, field) from None
    except KeyboardInterrupt:
        raise
    except BaseException as exc:
        raise ModelError(f"cannot import plugin {spec!r}: {type(exc).__name__}: {exc}", file,
                         line, field) from None
    found = blocks_in_module(module)
    if not found:
        raise ModelError(f"plugin {spec!r} defines no rattle block", file, line, field)
    for cls in found:
        try:
            _register(cls, cls.name, f"plugin {spec}")
        except TypeError as exc:
            raise ModelError(f"plugin {spec!r}: {exc}", file, line, field) from None
    return found


def _check_module_name(spec, file, line, field):
    """A plugin module must be installed, and not part of Python's standard library."""
    top = spec.split(".")[0]
    stdlib = getattr(sys, "stdlib_module_names", ())  # Python 3.10+
    if top in stdlib or top in sys.builtin_module_names:
        raise ModelError(f"{spec!r} is a module of Python's standard library, not a plugin",
                         file, line, field)
    try:
        found = importlib.util.find_spec(spec)
    except (ImportError, ValueError):
        found = None
    if found is None:
        raise ModelError(f"no module {spec!r} is installed; a plugin file is named by its "
                         f"path, e.g. ./{top}.py", file, line, field)


def source_of(cls):
    """(source file, sha1 of its bytes) of a block class: what a result records of a plugin."""
    try:
        path = inspect.getsourcefile(cls)
        return path, hashlib.sha1(Path(path).read_bytes()).hexdigest()
    except (TypeError, OSError):
        return "", ""


def load_kernel(module_name, attr, path=""):
    """Used by generated system modules to import a kernel (a plugin file by its path)."""
    from .jit import materialize

    if path:
        module = import_plugin_file(path)
    else:
        module = importlib.import_module(module_name)
    materialize()
    return getattr(module, attr)


def kernel_source_hash(func):
    """Hash of the source file of a kernel, so that an edited kernel invalidates the cache."""
    py = getattr(func, "py_func", func)
    try:
        src = Path(inspect.getsourcefile(py)).read_bytes()
    except (TypeError, OSError):
        src = repr(py).encode()
    return hashlib.sha1(src).hexdigest()[:16]
