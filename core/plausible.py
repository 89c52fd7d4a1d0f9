"""Plausibility: values that pass every hard bound but that no real driveline has.

A bare number is SI, so ``base_radius_a: 25`` meant in millimetres is a 25 m gear: valid,
and absurd. Two checks catch such slips without refusing anything a user may mean:

* **Inputs.** A parameter may declare ``typical=(lo, hi)`` (SI, :class:`Param`): the range
  where real drivelines live, generous by design. A value given outside it (0 excepted: it
  switches a term off) is a warning naming the value, the range and, where one exists, the
  unit that brings the written number into the range ("25 m ...; did you mean 25 mm?").
  A parameter without ``typical`` (every plugin parameter unless its author gives one) is
  not checked. ``--strict`` makes these warnings errors.
* **Results.** After a run, :func:`result_flags` names what no driveline produces: a body
  faster than :data:`MAX_SPEED` of its kind, and an energy ledger that does not close
  (:func:`ledger_flag`).

Imports nothing heavy: the model loader calls it for every given value.
"""
import math
import re

#: other units a number is often meant in, per SI unit of a parameter: (unit as written in
#: a model file, SI value of one of it[, offset of the scale]), most likely first
ALTERNATIVES = {
    "m": (("mm", 1e-3), ("um", 1e-6), ("cm", 1e-2)),
    "m^2": (("mm^2", 1e-6), ("cm^2", 1e-4)),
    "m^3": (("L", 1e-3), ("cm^3", 1e-6), ("mm^3", 1e-9)),
    "kg": (("g", 1e-3), ("t", 1e3)),
    "kg*m^2": (("kg cm^2", 1e-4), ("kg mm^2", 1e-6), ("g cm^2", 1e-7), ("g mm^2", 1e-9)),
    "N": (("kN", 1e3),),
    "N*m": (("kN m", 1e3),),
    "N/m": (("N/um", 1e6), ("N/mm", 1e3)),
    "N*s/m": (("N s/mm", 1e3), ("kN s/m", 1e3)),
    "N*m/rad": (("kN m/rad", 1e3), ("N m/deg", 180 / math.pi)),
    "N*m*s/rad": (("mN m s/rad", 1e-3), ("N m/rpm", 30 / math.pi)),
    "rad": (("deg", math.pi / 180),),
    "rad/s": (("rpm", math.pi / 30),),
    "Hz": (("rpm", 1 / 60), ("kHz", 1e3)),
    "Pa": (("bar", 1e5), ("kPa", 1e3), ("MPa", 1e6), ("GPa", 1e9)),
    "Pa*s/m": (("bar s/m", 1e5), ("kPa s/m", 1e3)),
    "Pa*s^2/m^2": (("bar s^2/m^2", 1e5), ("kPa s^2/m^2", 1e3)),
    "m^2/s": (("cSt", 1e-6),),
    "kg/m^3": (("g/cm^3", 1e3),),
    "K": (("degC", 1.0, 273.15), ("degF", 5 / 9, 273.15 - 32 * 5 / 9)),
    "m/s": (("km/h", 1 / 3.6),),
    "s": (("ms", 1e-3),),
    "1": (("%", 1e-2),),
}

#: the fastest a body of a driveline turns or moves. Rotational: 50,000 rpm, beyond the
#: fastest electric-drive rotors (about 20,000-30,000 rpm) and any engine or gearbox shaft
#: (turbocharger rotors are no driveline bodies); translational: 150 m/s (540 km/h),
#: beyond any road vehicle
MAX_SPEED = {"rotational": 50_000 * math.pi / 30, "translational": 150.0}

#: the energy ledger closes to this fraction of the run's energy scale, or to
#: LEDGER_PER_RTOL x rtol where that is larger: the shipped models close to 4e-5 at the
#: default rtol 1e-7 (the ledger is outside the error norm, so its error follows rtol)
LEDGER_TOLERANCE = 1e-3
LEDGER_PER_RTOL = 1e4

_NUMBER = re.compile(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)")


def unit_text(unit):
    """A unit as a model file writes it: ``N*m/rad`` -> ``N m/rad``; '' if dimensionless."""
    return "" if unit in ("", "1", None) else unit.replace("*", " ")


def num(value):
    """A number as a person writes it: ``1e6``, ``0.001``, ``25``."""
    text = f"{value:g}"
    return text.replace("e+0", "e").replace("e+", "e").replace("e-0", "e-")


def _quantity(value, unit):
    u = unit_text(unit)
    return f"{num(value)} {u}" if u else num(value)


def written(given, value, unit):
    """(number, its text, the value as shown) of a value as the user wrote it: ``25`` of
    ``25`` or of ``"25 m"``; a text in another unit is shown with its SI value,
    ``"25000 mm (25 m)"``. Without a written form (None), the SI value."""
    if isinstance(given, str):
        text = given.strip()
        m = _NUMBER.match(text)
        if m:  # YAML reads 1e5 as text: a number all the same
            number, digits = float(m.group(1)), m.group(1).lstrip("+")
            shown = text if text[m.end():].strip() else _quantity(number, unit)
            if number != value:
                shown += f" ({_quantity(value, unit)})"
            return number, digits, shown
    if isinstance(given, (int, float)) and not isinstance(given, bool):
        return float(given), num(float(given)), _quantity(value, unit)
    return value, num(value), _quantity(value, unit)


def inside(typical, value):
    """True if ``value`` (SI) lies in ``typical`` (lo, hi), or is 0 (a term switched off)."""
    lo, hi = typical
    return value == 0 or lo <= value <= hi


def suggestion(prm, numbers, text=None):
    """``"25 mm"``: the first alternative unit of ``prm.unit`` that brings every written
    number of ``numbers`` into ``prm.typical`` (several: ``"0.06..0.12 mm"``), or None.
    ``text``: the one number as the user wrote it."""
    for name, factor, *offset in ALTERNATIVES.get(prm.unit, ()):
        shift = offset[0] if offset else 0.0
        if all(inside(prm.typical, n * factor + shift) for n in numbers):
            lo, hi = min(numbers), max(numbers)
            shown = text or (num(lo) if lo == hi else f"{num(lo)}..{num(hi)}")
            return f"{shown} {name}"
    return None


def range_text(prm):
    lo, hi = prm.typical
    return f"{num(lo)}..{_quantity(hi, prm.unit)}"


def outside(label, prm, value, given=None):
    """A warning text if ``value`` (SI) of parameter ``prm`` (called ``label``) lies outside
    ``prm.typical``, else None. ``given``: the value as the user wrote it (number or text),
    whose number the suggested unit rescales (None: no suggestion)."""
    if prm.typical is None or not isinstance(value, (int, float)) or isinstance(value, bool) \
            or inside(prm.typical, value):
        return None
    number, text, shown = written(given, value, prm.unit)
    hint = suggestion(prm, [number], text) if given is not None else None
    return (f"{label} = {shown} is outside the typical range {range_text(prm)} of "
            f"{_doc(prm)}" + (f"; did you mean {hint}?" if hint else ""))


def outside_values(label, prm, values, bare=True):
    """A warning text if any of ``values`` (SI; a study's values of one parameter) lies
    outside ``prm.typical``, else None. ``bare``: the values were written as bare numbers
    (SI), so a unit that brings those outside in is suggested."""
    if prm.typical is None:
        return None
    nums = [v for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)]
    bad = [v for v in nums if not inside(prm.typical, v)]
    if not bad:
        return None
    if len(nums) == 1:
        return outside(label, prm, nums[0], nums[0] if bare else None)
    lo, hi = min(bad), max(bad)
    shown = _quantity(lo, prm.unit) if lo == hi else f"{num(lo)}..{_quantity(hi, prm.unit)}"
    verb = "is" if len(bad) == 1 else "are"
    hint = suggestion(prm, bad) if bare else None
    return (f"{label}: {len(bad)} of its {len(nums)} values, {shown}, {verb} outside the "
            f"typical range {range_text(prm)} of {_doc(prm)}"
            + (f"; did you mean {hint}?" if hint else ""))


def _doc(prm):
    """The parameter's description up to its first parenthesis or semicolon."""
    doc = re.split(r"[;(]", prm.doc, maxsplit=1)[0].strip().rstrip(",:")
    return doc or prm.name


# -- results ---------------------------------------------------------------------------------

def speed_flags(lay, peak):
    """Flags for the bodies whose speed exceeded :data:`MAX_SPEED`; ``peak`` is the largest
    |speed| of each free degree of freedom over the run's samples (rad/s or m/s). Of the
    bodies of one degree of freedom, the fastest of each kind is named."""
    flags = []
    for d in lay.dofs:
        if d.index < 0:
            continue
        fastest = {}  # kind -> (body, speed)
        for b in d.bodies:
            kind, w = lay.body_kind[b], abs(d.ratios[b]) * float(peak[d.index])
            if kind not in fastest or not w <= fastest[kind][1]:  # NaN wins too
                fastest[kind] = (b, w)
        flags += [_speed_text(b, kind, w) for kind, (b, w) in fastest.items()
                  if not w <= MAX_SPEED[kind]]
    return flags


def _speed_text(body, kind, w):
    if kind == "rotational":
        return (f"body {body!r} reached {w * 30 / math.pi:,.0f} rpm, beyond any driveline "
                f"({MAX_SPEED[kind] * 30 / math.pi:,.0f} rpm): look for a value in the wrong "
                f"unit (a radius in m, a stiffness too high for its inertia)")
    return (f"body {body!r} reached {w:,.1f} m/s ({w * 3.6:,.0f} km/h), beyond any driveline "
            f"({MAX_SPEED[kind]:g} m/s): look for a value in the wrong unit")


def ledger_flag(start, end, rtol):
    """A flag if the energy ledger does not close, else None. ``start``, ``end``: (kinetic,
    stored, work in, dissipated) in J at the run's first and last state. The balance
    kinetic + stored - work in + dissipated stays constant in a correct run; its change is
    measured against the energy scale, the largest of the energies at either end."""
    k0, s0, w0, d0 = start
    k1, s1, w1, d1 = end
    change = (k1 + s1 - w1 + d1) - (k0 + s0 - w0 + d0)
    scale = max(abs(k0 + s0), abs(k1 + s1), abs(w1 - w0), abs(d1 - d0))
    tol = max(LEDGER_TOLERANCE, LEDGER_PER_RTOL * rtol)
    if scale == 0.0 or abs(change) <= tol * scale:
        return None
    return (f"the energy ledger does not close: kinetic + stored - work in + dissipated "
            f"changed by {change:.4g} J, {abs(change) / scale:.3g} of the energy scale "
            f"{scale:.4g} J (tolerance {tol:g}): a block's energy entries are wrong (a plugin "
            f"kernel's e[0..2]), or the integration is too coarse for this model")


def result_flags(lay, peak_speed, energy_start, energy_end, rtol):
    """Every flag of a finished run (an empty list: plausible)."""
    flags = speed_flags(lay, peak_speed)
    ledger = ledger_flag(energy_start, energy_end, rtol)
    return flags + ([ledger] if ledger else [])
