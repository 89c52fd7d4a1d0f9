"""rattle's core: model files, the system graph, code generation, the solver and results.

Public functions (imported lazily so that ``import rattle.core`` stays light):
``load_model``, ``simulate``, ``load_results``.
"""


def load_model(*args, **kwargs):
    from .model import load_model as _f

    return _f(*args, **kwargs)


def simulate(*args, **kwargs):
    from .run import simulate as _f

    return _f(*args, **kwargs)


def load_results(path):
    """Read a result file into numpy arrays (see :mod:`rattle.core.results`)."""
    from .results import load_results as _f

    return _f(path)
