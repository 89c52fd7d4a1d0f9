"""rattle: driveline torsional vibration and gear rattle, from YAML to HDF5.

The public API::

    import rattle
    model = rattle.load_model("car.yaml", overrides=["gear=2"])   # checked, in SI
    result = rattle.simulate(model, out="car.h5")                 # runs, writes HDF5
    r = rattle.load("car.h5")                                     # reads it back
    r.to_xarray(), r.to_dataframe()
    s = rattle.load("sweep.h5")            # a study archive: s.summary (DataFrame), s.failed

The top-level import is light: numba, h5py and pint load only when a model is run; the
three functions are imported on first use (PEP 562), so ``help(rattle.simulate)`` shows
the real signature and docstring. The API is typed (a ``py.typed`` package): a type checker
sees the three functions through the imports below, which never run.
"""
__version__ = "0.1.0"

TYPE_CHECKING = False  # typing.TYPE_CHECKING, without importing typing
if TYPE_CHECKING:
    from typing import Any

    from .core.model import load_model as load_model
    from .core.run import simulate as simulate
    from .studies.loaded import load as load

__all__ = ["load_model", "simulate", "load", "__version__"]

_PUBLIC = {
    "load_model": ("rattle.core.model", "load_model"),
    "simulate": ("rattle.core.run", "simulate"),
    "load": ("rattle.studies.loaded", "load"),
}


def __getattr__(name: str) -> "Any":
    if name in _PUBLIC:
        import importlib

        module, attr = _PUBLIC[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value  # once imported, an ordinary attribute
        return value
    raise AttributeError(f"module 'rattle' has no attribute {name!r}")


def __dir__() -> "list[str]":
    return sorted(set(globals()) | set(_PUBLIC))
