"""Quantities with units in model files: ``"0.08 mm"``, ``"1000 rpm"``, ``"6.5e-4 kg m^2"``.

Plain numbers are taken as SI. Strings are converted to the SI unit that the field declares.

What a string may be (anything else is a ``ValueError``; nothing in it is evaluated):

* ``NUMBER [UNITS]``: a decimal or scientific literal with an optional sign (``-80``,
  ``.5``, ``6.5e-4``), then unit names joined by spaces, ``*``, ``·``, ``/`` (left to right,
  as pint reads them: ``J/kg K`` is J K/kg), each with an optional integer exponent of at
  most 4 (``^2``, ``**2``, ``^-1``, ``²``, ``⁻¹``), one level of parentheses, and a leading
  ``1/`` or ``/`` (``6.5e-4 1/K``). At most 200 characters; the value must be finite.
* A unit without a number (``"mm"``) is not a value.

Angles and cycles. pint treats the radian as 1 and the hertz as 1/s, which is right for
SI consistency but loses the 2 pi between a frequency and an angular speed. So:

* a frequency given for an angular speed is ``omega = 2 pi f`` (``"50 Hz"`` in rad/s is
  100 pi), an angular speed given for a frequency is ``f = omega / (2 pi)`` (``"3000 rpm"``
  in Hz is 50). In general, where both the text and the field's unit contain angle units
  (rad, deg, turn/rev/cycle, rpm, arcmin, ...) or cycle units (Hz), the angle powers count a
  hertz as one cycle, 2 pi rad, per second: ``"1 N m/Hz"`` in N m s/rad is 1/(2 pi). If the
  net powers differ (``"5 rad^2/s"`` for rad/s) the text is rejected.
* where either side has no angle or cycle unit, the SI convention holds (rad = 1,
  Hz = 1/s): ``"10 /s"`` is 10 rad/s or 10 Hz, ``"5 N m"`` is 5 N m/rad, ``"5 deg"`` in a
  dimensionless field is 0.0873.
* ``rev`` is a turn (2 pi rad) and ``°`` a degree.

Temperatures. ``"80 degC"`` and ``"176 degF"`` are absolute (353.15 K); inside a compound
unit an offset unit is a difference (``"6.5e-4 1/degC"`` = 6.5e-4 1/K). A field in K is
an absolute temperature: a temperature difference (``delta_degC``, ``Δ°C``) is rejected, and
so is anything below absolute zero.

pint needs about half a second to start, so conversions are remembered: in memory, and on
disk in the cache directory (``units.json``, keyed by the text, the target unit and pint's
version). A model whose strings were all read before never imports pint.
"""
import atexit
import functools
import json
import math
import os
import re

from .cachedir import cache_root

_UREG = None

#: longest quantity string read; largest |exponent| of a unit
MAX_LENGTH = 200
MAX_EXPONENT = 4

_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
_SUPERSCRIPTS = "⁰¹²³⁴⁵⁶⁷⁸⁹"
_SUP_VALUE = {c: str(i) for i, c in enumerate(_SUPERSCRIPTS)}
# a unit name: a letter (or °, Δ°), then letters, digits and _; or % ; never a superscript
_NAME = re.compile(rf"(?:Δ?°)?[^\W\d_{_SUPERSCRIPTS}][^\W{_SUPERSCRIPTS}]*|Δ?°|%")
_EXPONENT = re.compile(r"\s*(?:\^|\*\*)\s*(?:\(\s*([-+]?\d+)\s*\)|([-+]?\d+))(?![\d.])")
_SUP_EXPONENT = re.compile(rf"([⁻⁺]?)([{_SUPERSCRIPTS}]+)")
_OPERATOR = re.compile(r"\s*([*/·⋅×])\s*|\s+")
_ONE_OVER = re.compile(r"1\s*(?=/)")
_SPACES = re.compile(r"\s*")
_KELVIN = ("K", "kelvin")


class UnitMismatch(ValueError):
    pass


class _Syntax(ValueError):
    """The text is not NUMBER UNITS (message: what is wrong, without the text)."""


def registry():
    """The shared pint unit registry (created lazily)."""
    global _UREG
    if _UREG is None:
        import pint

        ureg = pint.UnitRegistry()
        ureg.define("@alias turn = rev")
        ureg.define("@alias degree = °")
        _UREG = ureg
    return _UREG


def to_si(value, unit):
    """Convert ``value`` (number or string with unit) to the SI unit ``unit`` (a pint string).

    ``unit`` of ``"1"`` or ``""`` means dimensionless. Raises ``ValueError`` for unparsable
    text and values that are not finite, ``UnitMismatch`` for incompatible dimensions.
    """
    if isinstance(value, bool):
        raise ValueError(f"expected a number, got {value!r}")
    if value is None:
        raise ValueError("expected a number, got null (no value)")
    if isinstance(value, (int, float)):
        try:
            v = float(value)
        except OverflowError:
            raise ValueError(f"expected a finite number, got an integer of {len(str(abs(value)))}"
                             " digits (too large)") from None
        return _checked(v, value, unit)
    if not isinstance(value, str):
        raise ValueError(f"expected a number or a quantity string, got {value!r}")
    text = value.strip()
    if len(text) > MAX_LENGTH:
        raise ValueError(f"cannot read {_short(text)} as a quantity: longer than "
                         f"{MAX_LENGTH} characters")
    if not text:
        raise ValueError("expected a number, got an empty string")
    try:
        v = float(text)  # "1e-3" written as a string
    except ValueError:
        pass
    else:
        return _checked(v, text, unit)
    return _text_to_si(text, unit or "")


def _checked(v, shown, unit):
    """A plain number ``v`` (given as ``shown``) in SI, or ValueError."""
    if not math.isfinite(v):
        raise ValueError(f"expected a finite number, got {shown}")
    if v < 0 and unit in _KELVIN:
        raise ValueError(f"{shown} K is below absolute zero")
    return v


def _short(text):
    return repr(text if len(text) <= 40 else text[:37] + "...")


_DISK = None  # (text, unit) -> SI value, as read from and written to units.json
_DISK_NEW = False
#: changes of this module's parsing invalidate the file
_VERSION = "2"


def _disk_path():
    return cache_root() / "units.json"


def _pint_version():
    from importlib import metadata

    try:
        return metadata.version("pint")
    except metadata.PackageNotFoundError:  # pragma: no cover
        return "?"


def _read_disk():
    """The conversions in units.json, if it was written by this pint and rattle; else {}."""
    try:
        data = json.loads(_disk_path().read_text())
        if data.get("pint") != _pint_version() or data.get("rattle") != _VERSION:
            return {}
        return {(t, u): float(v) for t, u, v in data["values"]
                if isinstance(t, str) and isinstance(u, str)
                and isinstance(v, (int, float)) and not isinstance(v, bool)
                and math.isfinite(v)}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return {}  # no cache, or an unreadable one: start afresh


def _disk():
    global _DISK
    if _DISK is None:
        _DISK = _read_disk()
    return _DISK


@atexit.register
def _save_disk():
    if not _DISK_NEW or _DISK is None:
        return
    try:
        merged = {**_read_disk(), **_DISK}  # keep what another process added meanwhile
        path = _disk_path()
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps({"pint": _pint_version(), "rattle": _VERSION,
                                   "values": [[t, u, v] for (t, u), v in merged.items()]}))
        os.replace(tmp, path)  # atomic: concurrent runs never read half a file
    except OSError:
        pass  # a read-only home: the cache is an optimisation only


@functools.lru_cache(maxsize=4096)
def _text_to_si(text, unit):
    """Cached: a study loads the same model (the same strings) hundreds of times."""
    global _DISK_NEW
    known = _disk().get((text, unit))
    if known is not None:
        return known
    mag = _pint_to_si(text, unit)
    if len(_DISK) < 100_000:
        _DISK[(text, unit)] = mag
        _DISK_NEW = True
    return mag


# -- reading the text, without pint ----------------------------------------------------------

def _parse_quantity(text):
    """``"0.08 mm"`` -> (0.08, [("mm", 1)]); raises _Syntax."""
    m = _NUMBER.match(text)
    if not m:
        raise _Syntax("expected NUMBER UNIT, e.g. '0.08 mm'")
    factors = _parse_units(text, m.end())
    if not factors:  # a number that float() did not read: cannot happen, but be safe
        raise _Syntax("expected NUMBER UNIT, e.g. '0.08 mm'")
    return float(m.group()), factors


def _parse_units(text, pos=0):
    """Unit names with their exponents from ``text[pos:]`` (the whole rest); raises _Syntax."""
    factors, pos = _units_expr(text, pos, 0)
    if pos != len(text):
        raise _Syntax(_cannot(text, pos))
    return factors


def _units_expr(text, pos, depth):
    """Parse from ``pos``: units joined by operators; stops at ')' or the end."""
    factors = []
    pos = _SPACES.match(text, pos).end()
    m = _ONE_OVER.match(text, pos)  # "1/K"
    if m:
        pos = m.end()
    first = True
    while pos < len(text) and text[pos] != ")":
        sign = 1
        if not first or text[pos] == "/":  # "10 /s": a leading "/"
            op = _OPERATOR.match(text, pos)
            if not op:
                raise _Syntax(_cannot(text, pos))
            if op.end() < len(text) and text[op.end()] == ")" and op.group(1) is None:
                pos = op.end()  # "(m s )"
                break
            if first and op.group(1) != "/":
                raise _Syntax(_cannot(text, pos))
            sign = -1 if op.group(1) == "/" else 1
            pos = op.end()
        first = False
        if pos < len(text) and text[pos] == "(":
            if depth:
                raise _Syntax("nested parentheses in a unit")
            inner, pos = _units_expr(text, pos + 1, depth + 1)
            if pos >= len(text) or text[pos] != ")" or not inner:
                raise _Syntax("unbalanced or empty parentheses in a unit")
            exp, pos = _exponent(text, pos + 1)
            factors += [(n, e * exp * sign) for n, e in inner]
            continue
        name = _NAME.match(text, pos)
        if not name:
            raise _Syntax(_cannot(text, pos))
        exp, pos = _exponent(text, name.end())
        factors.append((name.group(), exp * sign))
    if depth == 0 and pos < len(text):
        raise _Syntax("unbalanced parentheses in a unit")
    return factors, pos


def _cannot(text, pos):
    return f"expected NUMBER UNIT, e.g. '0.08 mm' (cannot read {_short(text[pos:])})"


def _exponent(text, pos):
    m = _EXPONENT.match(text, pos)
    if m:
        digits = m.group(1) or m.group(2)
    else:
        m = _SUP_EXPONENT.match(text, pos)
        if not m:
            return 1, pos
        digits = ("-" if m.group(1) == "⁻" else "") + "".join(_SUP_VALUE[c] for c in m.group(2))
    if len(digits.lstrip("+-")) > 3 or not 0 < abs(int(digits)) <= MAX_EXPONENT:
        raise _Syntax(f"a unit's exponent must be a whole number from 1 to {MAX_EXPONENT} "
                      f"(or -1 to -{MAX_EXPONENT}), got {digits}")
    return int(digits), m.end()


# -- converting, with pint -------------------------------------------------------------------

def _pint_to_si(text, unit):
    try:
        number, factors = _parse_quantity(text)
    except _Syntax as exc:
        _raise_unreadable(text, exc)
    if not math.isfinite(number):
        raise ValueError(f"{_short(text)} is not a finite number")
    ureg = registry()
    source = _canonical(ureg, factors, text)
    tfactors = _target_factors(unit)
    target = _canonical(ureg, tfactors, unit)
    tunit = _make_unit(ureg, target)
    absolute = (tunit.dimensionality == ureg.Unit("kelvin").dimensionality
                and not any(_info(ureg, n)[2] for n in target))
    offset = [n for n in source if _info(ureg, n)[3]]
    if len(source) == 1 and offset and source[offset[0]] == 1:
        q = ureg.Quantity(number, ureg.Unit(offset[0]))  # "80 degC": an absolute temperature
    else:  # inside a compound unit "degC" is a difference: "1/degC" = "1/K"
        for n in offset:
            source[_delta(ureg, n)] = source.get(_delta(ureg, n), 0) + source.pop(n)
        q = ureg.Quantity(number, _make_unit(ureg, source))
    if absolute and any(_info(ureg, n)[2] for n in source):
        raise UnitMismatch(f"{text!r} is a temperature difference, expected an absolute "
                           f"temperature in {unit}: write e.g. '80 degC' or '353.15 K'")
    import pint

    try:
        mag = q.to(tunit).magnitude
    except pint.DimensionalityError:
        raise UnitMismatch(
            f"{text!r} has units of {q.dimensionality}, expected {unit_label(unit)}"
        ) from None
    except Exception as exc:  # pint raises several types
        raise ValueError(f"cannot convert {text!r} to {unit_label(unit)} ({exc})") from None
    mag = float(mag) * _cycle_factor(ureg, text, source, unit, target)
    if not math.isfinite(mag):
        raise ValueError(f"{_short(text)} is not a finite number (in {unit_label(unit)})")
    if absolute and mag < 0:
        raise ValueError(f"{text!r} is below absolute zero ({mag:g} {unit})")
    return mag


def _raise_unreadable(text, exc):
    """ValueError for text that is not NUMBER UNITS; a bare unit gets its own message."""
    if not _NUMBER.match(text):
        try:
            factors = _parse_units(text)
            _canonical(registry(), factors, text)
        except ValueError:
            pass
        else:
            raise ValueError(f"{text!r} is a unit without a value; write e.g. '0.1 {text}'") \
                from None
    raise ValueError(f"cannot read {_short(text)} as a quantity: {exc}") from None


@functools.lru_cache(maxsize=256)
def _target_factors(unit):
    if unit in ("", "1", "dimensionless"):
        return ()
    try:
        return tuple(_parse_units(unit))
    except _Syntax:  # not our syntax: an internal unit string, trusted to pint
        return tuple(registry().parse_units(unit)._units.items())


def _canonical(ureg, factors, text):
    """{pint's name: exponent} for the unit names of ``text``."""
    units = {}
    for name, exp in factors:
        try:
            canon = ureg.get_name(name)
        except Exception:
            raise ValueError(f"cannot read {_short(text)} as a quantity: unknown unit "
                             f"{name!r}") from None
        units[canon] = units.get(canon, 0) + exp
    return {n: e for n, e in units.items() if e}


def _make_unit(ureg, units):
    u = ureg.Unit("dimensionless")
    for name, exp in units.items():
        u = u * ureg.Unit(name) ** exp
    return u


@functools.lru_cache(maxsize=1024)
def _info(ureg, name):
    """(power of radian, is a hertz, is a temperature difference, has an offset) of a unit."""
    root = ureg.get_root_units(name)[1]
    rad = dict(root._units.items()).get("radian", 0)
    base = [u for _, u, _ in ureg.parse_unit_name(name)]
    hertz = "hertz" in base
    delta = any(u.startswith("delta_") for u in base)
    offset = not getattr(ureg.Quantity(1, ureg.Unit(name)), "_is_multiplicative", True)
    return rad, hertz, delta, offset


def _delta(ureg, name):
    prefix, base, suffix = ureg.parse_unit_name(name)[0]
    return ureg.get_name(f"{prefix}delta_{base}{suffix}")


def _angles(ureg, units):
    """(net power of angles, net power of hertz, has any angle or cycle unit)."""
    a = c = 0
    has = False
    for name, exp in units.items():
        rad, hertz, _, _ = _info(ureg, name)
        a += rad * exp
        c += exp if hertz else 0
        has = has or bool(rad) or hertz
    return a, c, has


def _cycle_factor(ureg, text, source, unit, target):
    """The 2 pi that pint's rad = 1, Hz = 1/s leaves out, where both sides name angles or
    cycles: a hertz counts as one cycle (2 pi rad) per second."""
    a_s, c_s, has_s = _angles(ureg, source)
    a_t, c_t, has_t = _angles(ureg, target)
    if not (has_s and has_t):
        return 1.0  # SI convention: rad = 1, Hz = 1/s
    if a_s + c_s != a_t + c_t:
        raise UnitMismatch(
            f"{text!r} has angles (or cycles, Hz) to the power {a_s + c_s}, expected "
            f"{unit_label(unit)} with angles to the power {a_t + c_t}")
    return (2 * math.pi) ** (c_s - c_t)


def unit_label(unit):
    """Human form of an SI unit string for messages and documentation."""
    return unit if unit not in ("", "1", None) else "1 (dimensionless)"
