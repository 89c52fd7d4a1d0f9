"""Safe YAML loading that remembers the line of every key, for error messages.

Only YAML's plain data types are constructed (``yaml.SafeLoader``): a model file can never
create Python objects. Mappings come back as :class:`LineDict`, sequences as
:class:`LineList`; both know the 1-based line of each entry.
"""
import pickle

import yaml

from .errors import ModelError


class LineDict(dict):
    """A dict that knows the line of each key (``line_of``) and of itself (``line``)."""

    line = None

    def line_of(self, key):
        return getattr(self, "_lines", {}).get(key, self.line)


class LineList(list):
    line = None

    def line_of(self, index):
        lines = getattr(self, "_lines", [])
        return lines[index] if 0 <= index < len(lines) else self.line


# libyaml's parser when present (5x faster: it matters for sweeps), same safe constructors
class _Loader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    pass


#: most nodes a file may expand to when its aliases are followed (a YAML "billion laughs"
#: file of a few hundred bytes expands to gigabytes); a large model has a few thousand
MAX_NODES = 1_000_000


def _where(loader, node):
    return loader.name if loader.name != "<unicode string>" else None, node.start_mark.line + 1


def _path(loader, key=None):
    parts = [str(k) for k in getattr(loader, "_keys", [])]
    return ".".join(parts + ([str(key)] if key is not None else [])) or None


_MERGE = "tag:yaml.org,2002:merge"


def _own_keys(loader, node):
    """The ids of the key nodes written in ``node`` itself (not merged in with ``<<``),
    remembered before PyYAML's flatten_mapping rewrites an anchored node in place."""
    own = loader.__dict__.setdefault("_own", {})
    if id(node) not in own:
        own[id(node)] = {id(k) for k, _ in node.value if k.tag != _MERGE}
    return own[id(node)]


def _construct_mapping(loader, node):
    """YAML's merge rule (``<<: *base``, ``<<: [*a, *b]``): flatten_mapping lists the
    merged pairs first, in the order that makes the first listed mapping win, then the
    node's own pairs; assigning them in that order gives the rule. A key repeated among the
    node's own pairs is an error that names its full path."""
    own_ids = _own_keys(loader, node)
    for _, value in node.value:  # merged mappings keep their own keys' record too
        if isinstance(value, yaml.MappingNode):
            _own_keys(loader, value)
        elif isinstance(value, yaml.SequenceNode):
            for sub in value.value:
                if isinstance(sub, yaml.MappingNode):
                    _own_keys(loader, sub)
    loader.flatten_mapping(node)
    out = LineDict()
    out.line = node.start_mark.line + 1
    out._lines = {}
    seen_own = set()
    keys = loader.__dict__.setdefault("_keys", [])
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        if not isinstance(key, (str, int, float)) or isinstance(key, bool):
            raise ModelError(f"a key must be a name (or a number), not {type(key).__name__} "
                             f"{key!r}", *_where(loader, key_node), _path(loader))
        if id(key_node) in own_ids:
            if key in seen_own:
                raise ModelError(f"duplicate key {key!r}", *_where(loader, key_node),
                                 _path(loader, key))
            seen_own.add(key)
        keys.append(key)
        try:
            out[key] = loader.construct_object(value_node, deep=True)
        finally:
            keys.pop()
        out._lines[key] = key_node.start_mark.line + 1
    return out


def _construct_sequence(loader, node):
    out = LineList(loader.construct_object(child, deep=True) for child in node.value)
    out.line = node.start_mark.line + 1
    out._lines = [child.start_mark.line + 1 for child in node.value]
    return out


def _expanded_size(node, memo):
    """Nodes in ``node`` with every alias followed (memoised by node: linear time)."""
    known = memo.get(id(node))
    if known is not None:
        return known
    memo[id(node)] = 1  # a recursive alias counts once instead of looping
    if isinstance(node, yaml.MappingNode):
        n = 1 + sum(_expanded_size(k, memo) + _expanded_size(v, memo) for k, v in node.value)
    elif isinstance(node, yaml.SequenceNode):
        n = 1 + sum(_expanded_size(v, memo) for v in node.value)
    else:
        n = 1
    memo[id(node)] = n
    return n


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_SEQUENCE_TAG, _construct_sequence)


#: a model or study file larger than this is refused before it is parsed
MAX_FILE_BYTES = 16 * 2**20


def read_text(path, what="model"):
    """The text of a model or study file; a missing, binary, non-UTF-8 or huge file is a
    :class:`ModelError` that names it."""
    from pathlib import Path

    path = Path(path)
    try:
        if not path.exists():
            raise ModelError(f"{what} file {str(path)!r} not found")
        if not path.is_file():
            raise ModelError(f"{what} file {str(path)!r} is not a regular file")
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ModelError(f"the file is {size / 2**20:.0f} MiB; a {what} file may have at "
                             f"most {MAX_FILE_BYTES // 2**20} MiB", str(path))
        raw = path.read_bytes()
    except OSError as exc:
        raise ModelError(f"cannot read the {what} file: {exc.strerror}", str(path)) from None
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")) or b"\x00" in raw:
        kind = "UTF-16" if raw[:2] in (b"\xff\xfe", b"\xfe\xff") else "binary"
        raise ModelError(f"this is a {kind} file; a {what} file is YAML text in UTF-8",
                         str(path), 1)
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise ModelError(f"not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset "
                         f"{exc.start}); save the file as UTF-8", str(path), line) from None


#: pickles of the last texts parsed, by (file name, text): a sweep's worker loads the same
#: model text for every run, and unpickling its tree takes 0.03 ms where parsing takes 0.5
_parsed = {}
_PARSED_KEPT = 8
_PARSED_MAX_CHARS = 1 << 20  # a text's tree is kept only up to 1 MiB of text


def load_text(text, filename="<string>"):
    """Parse YAML text; syntax errors become a :class:`ModelError` with file and line.

    Each call returns a tree of its own (the caller may change it), also for a text parsed
    before."""
    key = (filename, text)
    blob = _parsed.get(key)
    if blob is not None:
        return pickle.loads(blob)
    data = _parse(text, filename)
    if len(text) <= _PARSED_MAX_CHARS:
        if len(_parsed) >= _PARSED_KEPT:
            _parsed.clear()
        _parsed[key] = pickle.dumps(data, pickle.HIGHEST_PROTOCOL)
    return data


def _parse(text, filename):
    loader = _Loader(text)
    loader.name = filename
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        size = _expanded_size(node, {})
        if size > MAX_NODES:
            raise ModelError(f"the file's aliases (*name) expand to {size:.3g} values, more "
                             f"than the {MAX_NODES:.0e} a model may hold", filename)
        data = loader.construct_document(node)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = ""
        if exc.context and exc.context_mark and exc.problem_mark and (
                exc.context_mark.line != exc.problem_mark.line):
            where = f" ({exc.context} at line {exc.context_mark.line + 1})"
        raise ModelError(
            f"YAML syntax error: {exc.problem or exc.context}{where}",
            file=filename,
            line=mark.line + 1 if mark else None,
        ) from None
    except yaml.YAMLError as exc:
        raise ModelError(f"YAML error: {exc}", file=filename) from None
    finally:
        loader.dispose()
    return data
