"""Quantities with units in model files: ``"0.08 mm"``, ``"1000 rpm"``, ``"6.5e-4 kg m^2"``.

Plain numbers are taken as SI. Strings are parsed with pint and converted to the SI unit
that the field declares. Angles are dimensionless in pint, so ``"5 deg"`` converts to radians
and ``"1000 rpm"`` to rad/s.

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


_DISK = None  # (text, unit) -> SI value, as read from and written to units.json
_DISK_NEW = False
#: changes of this module's parsing invalidate the file
_VERSION = "1"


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
                and isinstance(v, (int, float)) and math.isfinite(v)}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return {}  # no cache, or an unreadable one: start afresh


def _disk():
    global _DISK
    if _DISK is None:
        _DISK = _read_disk()
    return _DISK


@atexit.register
def _save_disk():
    if not _DISK_NEW:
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
    known = _disk().get((text, unit or ""))
    if known is not None:
        return known
    mag = _pint_to_si(text, unit)
    if len(_DISK) < 100_000:
        _DISK[(text, unit or "")] = mag
        _DISK_NEW = True
    return mag


def _pint_to_si(text, unit):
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
