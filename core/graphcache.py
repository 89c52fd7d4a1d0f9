"""The system graphs of models analysed before, kept in the cache directory.

:func:`rattle.core.graph.build_graph` is a pure function of a model's blocks (types,
connections, signal wiring, values) and of rattle's code, and it needs networkx, whose
import alone is 0.1-0.2 s of a warm ``rattle run``. So its result (the DOFs with their
bodies, ratios and inertias, the evaluation order, the movable bodies) is kept under a key
that hashes all of those, and a model run before loads it instead. A model whose analysis
found an error is never kept. Anything that cannot be hashed exactly (an object without a
stable text) only makes the key new: a miss, never a wrong hit.

Files: ``$RATTLE_CACHE_DIR/graphs/<key>.pkl``, at most :data:`MAX_FILES` (the oldest go:
a sweep over inertias makes one per point).
"""
import hashlib
import inspect
import os
import pickle
from pathlib import Path

import numpy as np

from .cachedir import cache_root

VERSION = "1"
#: graphs kept at most
MAX_FILES = 256

_file_hashes = {}


def _source_hash(path):
    if path not in _file_hashes:
        try:
            _file_hashes[path] = hashlib.sha1(Path(path).read_bytes()).hexdigest()
        except (OSError, TypeError):
            _file_hashes[path] = repr(os.urandom(8))  # unreadable: never the same key
    return _file_hashes[path]


def _feed(h, value):
    """Hash a parameter value exactly (numbers by repr, arrays by their bytes)."""
    if isinstance(value, np.ndarray):
        h.update(f"a{value.dtype.str}{value.shape}".encode())
        h.update(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, (list, tuple)):
        h.update(f"l{len(value)}(".encode())
        for v in value:
            _feed(h, v)
        h.update(b")")
    elif isinstance(value, dict):
        h.update(f"d{len(value)}(".encode())
        for k in sorted(value, key=repr):
            _feed(h, k)
            _feed(h, value[k])
        h.update(b")")
    else:
        h.update(f"{type(value).__name__}:{value!r};".encode())


def key(model):
    """The key of a model's graph: rattle's graph code, each block class's source, and
    every block's name, type, connections, inputs and values, in the file's order."""
    h = hashlib.sha1(VERSION.encode())
    here = Path(__file__).parent
    for name in ("graph.py", "block.py"):
        h.update(_source_hash(here / name).encode())
    for name, spec in model.blocks.items():
        cls = spec.cls
        try:
            source = inspect.getsourcefile(cls)
        except TypeError:
            source = None
        h.update(f"{name}|{cls.__module__}.{cls.__qualname__}|{_source_hash(source)}|".encode())
        _feed(h, list(spec.connect.items()))
        _feed(h, [(k, blk, out) for k, (blk, out, _) in spec.inputs.items()])
        _feed(h, spec.values)
    return h.hexdigest()[:24]


def _path(key):
    return cache_root() / "graphs" / f"{key}.pkl"


def load(key, model):
    """(dofs, body name -> Dof, order, movable) of a graph kept under ``key``, or None."""
    from .graph import Dof

    path = _path(key)
    try:
        with open(path, "rb") as fh:
            dofs, body_dof, order, movable = pickle.load(fh)
        os.utime(path)  # in use: the last to be pruned
    except Exception:  # absent, truncated, or of another version: build it
        return None
    dofs = [Dof(*d) for d in dofs]
    if set(body_dof) != set(model.bodies()):
        return None
    return dofs, {b: dofs[i] for b, i in body_dof.items()}, order, frozenset(movable)


def store(key, sg):
    """Keep a system graph under ``key`` (a read-only cache: not kept)."""
    index = {id(d): i for i, d in enumerate(sg.dofs)}
    data = ([(d.index, d.bodies, d.ratios, d.inertia, d.kind) for d in sg.dofs],
            {b: index[id(d)] for b, d in sg.body_dof.items()}, list(sg.order),
            sorted(sg.movable))
    path = _path(key)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_bytes(pickle.dumps(data, protocol=pickle.HIGHEST_PROTOCOL))
        os.replace(tmp, path)  # atomic: a parallel run reads the old or the new
        _prune(path.parent)
    except OSError:
        pass


def _prune(folder):
    files = list(folder.glob("*.pkl"))
    if len(files) <= MAX_FILES:
        return
    files.sort(key=lambda f: f.stat().st_mtime)
    for f in files[:len(files) - MAX_FILES // 2]:
        f.unlink(missing_ok=True)
