"""The system graphs of models analysed before, kept in the cache directory.

:func:`rattle.core.graph.build_graph` needs networkx, whose import alone is 0.1-0.2 s of a
warm ``rattle run``; and what it computes (the DOFs with their bodies, ratios and
inertias, the evaluation order, the movable bodies) depends on few facts of each block:
its name and type, its ports and what they connect, its signal inputs, whether it has a
kernel, feeds its input through or switches (kernel or constraint by its values), its
constraint ratio, and a body's kind, fixedness and inertia. So the result is kept under a
key that hashes exactly those facts, in the file's order (with rattle's graph code), and
a model whose facts were analysed before loads it. A parameter that changes none of them
(a backlash, a stiffness) finds the same graph. A model whose analysis found an error is
never kept; a block whose facts cannot be computed makes the model uncached.

Files: ``$RATTLE_CACHE_DIR/graphs/<key>.pkl``, at most :data:`MAX_FILES` (the oldest go:
a sweep over inertias makes one per point).
"""
import hashlib
import os
import pickle
from pathlib import Path

from .cachedir import cache_root

VERSION = "2"
#: graphs kept at most
MAX_FILES = 256

_file_hashes = {}


def _source_hash(path):
    """sha1 of a file of rattle's code (once per process)."""
    if path not in _file_hashes:
        _file_hashes[path] = hashlib.sha1(Path(path).read_bytes()).hexdigest()
    return _file_hashes[path]


def _facts(spec):
    """What build_graph reads of one block (see the module docstring)."""
    from .block import Body
    from .graph import is_switching

    cls = spec.cls
    facts = (cls.name, [p.name for p in cls.ports], list(spec.connect.items()),
             [(k, blk, out) for k, (blk, out, _) in spec.inputs.items()],
             cls.kernel is not None, bool(cls.feedthrough), is_switching(cls))
    if issubclass(cls, Body):
        return facts + ("body", cls.kind, bool(cls.fixed), float(cls.inertia(spec.values)))
    ratio = cls.constraint_ratio(spec.values)
    return facts + ("block", None if ratio is None else float(ratio))


def key(model):
    """The key of a model's graph (rattle's graph code and every block's facts, in the
    file's order), or None where a block's facts cannot be computed."""
    h = hashlib.sha1(VERSION.encode())
    here = Path(__file__).parent
    for name in ("graph.py", "block.py", "graphcache.py"):
        h.update(_source_hash(here / name).encode())
    try:
        for name, spec in model.blocks.items():
            text = repr((name, _facts(spec))).encode()
            h.update(len(text).to_bytes(8, "little") + text)  # length-prefixed: no overlap
    except Exception:  # a value its methods refuse: build_graph reports it
        return None
    return h.hexdigest()[:24]


def _path(key):
    return cache_root() / "graphs" / f"{key}.pkl"


def load(key, model):
    """(dofs, body name -> Dof, order, movable) of a graph kept under ``key``, or None."""
    from .graph import Dof

    if key is None:
        return None
    path = _path(key)
    try:
        with open(path, "rb") as fh:
            dofs, body_dof, order, movable = pickle.load(fh)
        dofs = [Dof(*d) for d in dofs]
        body_dof = {b: dofs[i] for b, i in body_dof.items()}
    except Exception:  # absent, truncated, or of another format: build it
        return None
    if set(body_dof) != set(model.bodies()):
        return None
    try:
        os.utime(path)  # in use: the last to be pruned
    except OSError:
        pass  # a shared cache of another user's: read it all the same
    return dofs, body_dof, order, frozenset(movable)


def store(key, sg):
    """Keep a system graph under ``key`` (a read-only cache: not kept)."""
    if key is None:
        return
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
    """Keep the newest MAX_FILES // 2 graphs once there are more than MAX_FILES."""
    files = list(folder.glob("*.pkl"))
    if len(files) <= MAX_FILES:
        return
    files.sort(key=lambda f: f.stat().st_mtime)
    for f in files[:len(files) - MAX_FILES // 2]:
        f.unlink(missing_ok=True)
