"""Quantities with units in model files: ``"0.08 mm"``, ``"1000 rpm"``, ``"6.5e-4 kg m^2"``.

Plain numbers are taken as SI. Strings are parsed with pint (imported on first use, so that a
model written in SI numbers never pays for it) and converted to the SI unit that the field
declares. Angles are dimensionless in pint, so ``"5 deg"`` converts to radians and ``"1000 rpm"``
to rad/s.
"""
import functools
import math
import re

_NUMBER_UNIT = re.compile(r"^([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(deg[CF]|degree_(?:Celsius|Fahrenheit)|°[CF])$")

_UREG = None


def registry():
    """The shared pint unit registry (created lazily)."""
    global _UREG
    if _UREG is None:
        import pint

        _UREG = pint.UnitRegistry()
    return _UREG


class UnitMismatch(ValueError):
    pass


def to_si(value, unit):
    """Convert ``value`` (number or string with unit) to the SI unit ``unit`` (a pint string).

    ``unit`` of ``"1"`` or ``""`` means dimensionless. Raises ``ValueError`` for unparsable
    text and ``UnitMismatch`` for incompatible dimensions.
    """
    if isinstance(value, bool):
        raise ValueError(f"expected a number, got {value!r}")
    if isinstance(value, (int, float)):
        return float(value)
    if not isinstance(value, str):
        raise ValueError(f"expected a number or a quantity string, got {value!r}")
    text = value.strip()
    try:
        return float(text)  # "1e-3" written as a string
    except ValueError:
        pass
    return _text_to_si(text, unit)


@functools.lru_cache(maxsize=4096)
def _text_to_si(text, unit):
    """Cached: a study loads the same model (the same strings) hundreds of times."""
    ureg = registry()
    try:
        m = _NUMBER_UNIT.match(text)
        # "80 degC": offset units cannot be multiplied out of a string, so split them off
        q = ureg.Quantity(float(m.group(1)), m.group(2)) if m else ureg.Quantity(text)
    except Exception as exc:  # pint raises several types for bad text
        raise ValueError(f"cannot read {text!r} as a quantity ({exc})") from None
    target = unit if unit not in ("", "1", None) else "dimensionless"
    try:
        mag = q.to(target).magnitude
    except Exception:
        raise UnitMismatch(
            f"{text!r} has units of {q.dimensionality}, expected {unit_label(unit)}"
        ) from None
    mag = float(mag)
    if math.isnan(mag):
        raise ValueError(f"{text!r} is not a number")
    return mag


def unit_label(unit):
    """Human form of an SI unit string for messages and documentation."""
    return unit if unit not in ("", "1", None) else "1 (dimensionless)"
