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
the real signature and docstring.
"""
__version__ = "0.1.0"

__all__ = ["load_model", "simulate", "load", "__version__"]

_PUBLIC = {
    "load_model": ("rattle.core.model", "load_model"),
    "simulate": ("rattle.core.run", "simulate"),
    "load": ("rattle.studies.loaded", "load"),
}


def __getattr__(name):
    if name in _PUBLIC:
        import importlib

        module, attr = _PUBLIC[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value  # once imported, an ordinary attribute
        return value
    raise AttributeError(f"module 'rattle' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_PUBLIC))
