"""Model and study files shipped with rattle, and the one rule by which every command
finds them.

A command's MODEL (``rattle run``, ``validate``, ``graph``, ``modes``, ``response``,
``campbell``) or STUDY (``rattle sweep``) is a file if one of that name exists; else, if it
is a bare name (no folder; with or without ``.yaml``), the shipped file of that name in
this folder (``rattle run demo`` is ``models/demo.yaml``, ``rattle sweep demo_sweep`` is
``models/demo_sweep.yaml``); else an error that lists the shipped ones (:func:`find`).
``rattle models`` lists them with one line each (:func:`catalogue`): the first sentence
of the file's first comment, up to its first colon, else its ``name:``.
"""
from pathlib import Path
import re

MODELS_DIR = Path(__file__).parent
LINE_WIDTH = 100  # a catalogue line's description, at most


def builtin(name):
    """Path of a built-in model file by name (without .yaml)."""
    return MODELS_DIR / f"{name}.yaml"


def is_study(path):
    """True if the shipped file is a study (``rattle_study:``), False for a model."""
    text = Path(path).read_text(encoding="utf-8")
    return re.search(r"^rattle_study\s*:", text, re.MULTILINE) is not None


def shipped(kind=None):
    """Names of the shipped files, sorted; ``kind`` 'model' or 'study' keeps one kind."""
    names = []
    for p in sorted(MODELS_DIR.glob("*.yaml")):
        if kind is None or (kind == "study") == is_study(p):
            names.append(p.stem)
    return names


def find(arg, kind="model", option=None):
    """The file that ``arg`` names (see the module docstring): a :class:`Path`. A name that
    is neither a file nor a shipped file is a ModelError (exit 2) that lists the shipped
    files of ``kind`` ('model' or 'study') and the closest name."""
    from ..core.errors import ModelError

    path = Path(arg)
    try:
        if path.exists():
            return path
        bare = path.parent == Path(".") and path.suffix in ("", ".yaml")
        shipped_file = bare and builtin(path.stem).is_file()
    except OSError:  # a name too long for the file system: read_text says so
        return path
    if shipped_file:
        found = builtin(path.stem)
        other = "study" if kind == "model" else "model"
        if is_study(found) != (kind == "study"):
            how = "rattle sweep" if other == "study" else "rattle run"
            raise ModelError(f"{arg!r} is a shipped {other}, not a {kind} ({how} "
                             f"{path.stem})", None, None, option or kind.upper())
        return found
    names = shipped(kind)
    import difflib

    close = difflib.get_close_matches(path.stem, names, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise ModelError(f"{arg!r}: file not found, and no shipped {kind} of that name{hint}; "
                     f"shipped {'studies' if kind == 'study' else 'models'}: {', '.join(names)} "
                     f"('rattle models' describes them)",
                     None, None, option or kind.upper())


def describe(path):
    """One line about a shipped file: the first sentence of its first comment paragraph, up
    to its first colon (at most LINE_WIDTH characters), else its ``name:``."""
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    para = []
    for line in lines:
        s = line.strip()
        if not s.startswith("#"):
            break
        s = s.lstrip("#").strip()
        if not s:
            if para:
                break
            continue
        para.append(s)
    text = " ".join(para)
    m = re.search(r":\s|(?<!Fig)(?<!Figs)(?<!e\.g)\.(\s|$)", text)
    text = text[:m.start()] if m else text
    if not text:
        name = re.search(r"^name\s*:\s*(\S.*)$", "\n".join(lines), re.MULTILINE)
        text = name.group(1).split("#")[0].strip() if name else ""
    if len(text) > LINE_WIDTH:
        text = text[:LINE_WIDTH - 3].rsplit(" ", 1)[0] + "..."
    return text


def catalogue():
    """``rattle models``: one line per shipped file, models first, then studies."""
    out = []
    for kind, title in (("model", "models (rattle run NAME, modes, campbell, ...)"),
                        ("study", "studies (rattle sweep NAME)")):
        names = shipped(kind)
        width = max((len(n) for n in names), default=0)
        out.append(f"shipped {title}:")
        out += [f"  {n:<{width}}  {describe(builtin(n))}" for n in names]
    return "\n".join(out)
