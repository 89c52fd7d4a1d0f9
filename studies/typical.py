"""Plausibility of a study's values (core/plausible.py), before anything runs.

Two sources of values, each warned about once per parameter: the base model with the
study's fixed ``set:`` overrides (their warnings placed on the study's lines), and every
value the design gives a varied parameter (a grid's list, a list design's rows, the points
of a space-filling design), checked at once against the parameter's typical range.
"""
from ..core import plausible
from ..core.errors import ImplausibleValue
from ..core.model import INITIAL_SPEED


def _uses(model, raw_model, path):
    """(label, Param) of each parameter with a typical range that a varied ``path`` sets:
    ``BLOCK.PARAM`` itself, an initial speed, or every block parameter written ``$path``
    for a model parameter."""
    parts = path.split(".")
    if len(parts) == 2 and parts[0] in model.blocks:
        spec = model.blocks[parts[0]]
        prm = next((p for p in spec.cls.params if p.name == parts[1]), None)
        return [(path, prm)] if prm is not None else []
    if len(parts) == 3 and parts[0] == "initial" and parts[2] in ("omega", "v"):
        body = model.initial["steady"][0] if parts[1] == "steady" else parts[1]
        spec = model.blocks.get(body)
        kind = getattr(spec.cls, "kind", None) if spec is not None else None
        return [(path, INITIAL_SPEED[kind])] if kind in INITIAL_SPEED else []
    if len(parts) != 1:
        return []  # scenario and solver settings have no typical range
    out = []
    for name, blk in (raw_model.get("blocks") or {}).items():
        spec = model.blocks.get(str(name))
        if spec is None or not isinstance(blk, dict):
            continue
        for prm in spec.cls.params:
            if blk.get(prm.name) == f"${path}":
                out.append((f"{name}.{prm.name} = ${path}", prm))
    return out


def _from_set(w, file, set_lines):
    """A base-model warning caused by a ``set:`` override, placed on its study line."""
    if w.file != "--set":
        return w
    key = (w.field or "").removeprefix("blocks.").removeprefix("parameters.")
    message = w.message.split(" (from --set ")[0]
    return ImplausibleValue(message, file, set_lines.get(key), f"set.{key}")


def _with_units(raw):
    """True if a value written in ``raw`` (a number, a list, a mapping such as
    ``{linspace: [lo, hi], num: N}``) is a quantity with a unit: then the design's SI
    values are not the numbers the user wrote, and no unit is suggested for them."""
    if isinstance(raw, str):
        try:
            float(raw)
        except ValueError:
            return True
        return False
    if isinstance(raw, dict):
        return any(_with_units(v) for v in raw.values())
    if isinstance(raw, list):
        return any(_with_units(v) for v in raw)
    return False


def _written(data, path, j):
    """What the study file writes for varied parameter number ``j`` (``path``): its entry
    under ``vary``, or its column of a list design's rows."""
    vary = data.get("vary")
    if isinstance(vary, dict):
        return vary.get(path)
    design = data.get("design")
    rows = design.get("rows") if isinstance(design, dict) else None
    return [r.get(path) if isinstance(r, dict) else r[j] if isinstance(r, list) and
            j < len(r) else None for r in rows or ()]


def study_warnings(model, raw_model, data, params, points, file, set_lines):
    """Every plausibility warning of a study (ImplausibleValue), in the order of its file
    (``data``, its YAML tree): the base model's (with ``set:``), then one per varied
    parameter whose design values reach outside its typical range."""
    out = [_from_set(w, file, set_lines) for w in model.warnings]
    for j, p in enumerate(params):
        if p.kind != "number":
            continue
        values = sorted({pt[j] for pt in points if isinstance(pt[j], (int, float))})
        bare = not _with_units(_written(data, p.path, j))
        for label, prm in _uses(model, raw_model, p.path):
            message = plausible.outside_values(label, prm, values, bare)
            if message:
                out.append(ImplausibleValue(message, file, p.line, f"vary.{p.path}"))
                break  # one warning per varied parameter
    return out
