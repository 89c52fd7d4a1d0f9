"""The unit in which a study report shows each varied parameter: the parameter's own
unit as the study or its model states it (``rattle2.backlash: [0.06 mm, ...]`` is shown
in mm, ``idler.J: {linspace: [4.0e-4 kg m^2, ...]}`` in kg m^2), not the SI the archive
stores (``6e-05`` m).

Rule (:func:`display_units`): the first value with a unit among the parameter's values in
the study file's ``vary:``; else the parameter's value in the base model's text
(``blocks.BLOCK.PARAM``, or ``parameters.NAME``); else the SI unit of the archive. A unit
whose conversion is not a plain factor (a temperature in degC) stays SI.
"""
import re

_QUANTITY = re.compile(r"^\s*[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?\s*([^\d\s].*?)\s*$")


def unit_of_text(value):
    """The unit of a quantity text such as '0.06 mm' ('mm'), or None for a bare number."""
    if not isinstance(value, str):
        return None
    m = _QUANTITY.match(value)
    return m.group(1) if m else None


def first_unit(node):
    """The first unit in a YAML value: a string, a list, or a mapping (linspace, values)."""
    if isinstance(node, str):
        return unit_of_text(node)
    items = node.values() if isinstance(node, dict) else node if isinstance(node, list) \
        else ()
    for item in items:
        u = first_unit(item)
        if u:
            return u
    return None


def _stated_unit(study_text, model_text, param):
    import yaml

    try:
        study = yaml.safe_load(study_text) or {}
    except yaml.YAMLError:
        study = {}
    vary = study.get("vary") if isinstance(study, dict) else None
    if isinstance(vary, dict) and param in vary:
        u = first_unit(vary[param])
        if u:
            return u
    try:
        model = yaml.safe_load(model_text) or {}
    except yaml.YAMLError:
        return None
    head, _, tail = param.partition(".")
    for section in ("blocks", "parameters"):
        block = model.get(section) if isinstance(model, dict) else None
        node = block.get(head) if isinstance(block, dict) else None
        if section == "blocks" and isinstance(node, dict) and tail:
            u = first_unit(node.get(tail))
            if u:
                return u
        if section == "parameters" and not tail and node is not None:
            u = first_unit(node)
            if u:
                return u
    return None


def factor(unit, si_unit):
    """SI value per 1 ``unit`` (1 mm in m: 1e-3), or None if ``unit`` does not convert
    to ``si_unit`` by a factor."""
    from ..core.units import to_si

    try:
        one, two = to_si(f"1 {unit}", si_unit), to_si(f"2 {unit}", si_unit)
    except (ValueError, TypeError):
        return None
    if not one or abs(two - 2 * one) > 1e-12 * abs(one):
        return None
    return one


def display_units(path, varied):
    """{parameter: (unit text, SI value per unit)} for the archive ``path`` and the varied
    parameters {name: SI unit} (see the module docstring)."""
    import h5py

    with h5py.File(path, "r") as f:
        study_text = _text(f, "study/yaml")
        model_text = _text(f, "study/model_yaml")
    out = {}
    for param, si in varied.items():
        unit = _stated_unit(study_text, model_text, param)
        k = factor(unit, si) if unit else None
        out[param] = (unit, k) if k else (si or "1", 1.0)
    return out


def _text(f, name):
    if name not in f:
        return ""
    v = f[name][()]
    return v.decode() if isinstance(v, bytes) else str(v)


def header(name, unit):
    """A table or axis heading with its unit: 'rattle2.backlash (mm)'."""
    return f"{name} ({unit})"
