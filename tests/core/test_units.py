"""Unit conversion of model input (core/units.py): closed-form values, the 2 pi between a
frequency and an angular speed, absolute temperatures, and text that must be rejected."""
import math

import pytest

from rattle.core import registry, units
from rattle.core.model import SCENARIO_FIELDS, SOLVER_FIELDS
from rattle.core.units import UnitMismatch, to_si

PI = math.pi


@pytest.fixture(autouse=True)
def fresh_cache(monkeypatch):
    """Every conversion computed here, none taken from units.json or the memory cache."""
    monkeypatch.setattr(units, "_DISK", {})
    monkeypatch.setattr(units, "_DISK_NEW", False)  # nothing of these tests is saved
    units._text_to_si.cache_clear()
    yield
    units._text_to_si.cache_clear()


@pytest.mark.parametrize("text, unit, expected", [
    # frequency <-> angular speed
    ("50 Hz", "rad/s", 100 * PI),
    ("50Hz", "rad/s", 100 * PI),
    ("3000 rpm", "Hz", 50.0),
    ("3000 rpm", "rad/s", 100 * PI),
    ("3000 rev/min", "rad/s", 100 * PI),
    ("360 deg/s", "Hz", 1.0),
    ("100 rad/s", "Hz", 50 / PI),
    ("1 cycle/s", "Hz", 1.0),
    ("1 kHz", "rad/s", 2000 * PI),
    ("10 /s", "rad/s", 10.0),  # plain 1/s: SI either way
    ("10 1/s", "Hz", 10.0),
    ("600 /min", "Hz", 10.0),
    # angles
    ("5 deg", "rad", 5 * PI / 180),
    ("90°", "rad", PI / 2),
    ("2 rev", "rad", 4 * PI),
    ("1 turn", "rad", 2 * PI),
    ("30 arcmin", "rad", PI / 360),
    ("1 Hz s", "rad", 2 * PI),  # one cycle
    # compound units with angles
    ("1 N m/rpm", "N*m*s/rad", 30 / PI),
    ("1 N m min/rev", "N*m*s/rad", 30 / PI),
    ("1 N m/Hz", "N*m*s/rad", 1 / (2 * PI)),
    ("1 N m/(rad/s)", "N*m*s/rad", 1.0),
    ("2 N m s", "N*m*s/rad", 2.0),  # no angle: SI convention
    ("1 N m/deg", "N*m/rad", 180 / PI),
    ("5 N m", "N*m/rad", 5.0),
    # temperatures
    ("80 degC", "K", 353.15),
    ("80 °C", "K", 353.15),
    ("176 degF", "K", 353.15),
    ("80 K", "K", 80.0),
    ("-20 degC", "K", 253.15),
    ("6.5e-4 1/K", "1/K", 6.5e-4),
    ("6.5e-4 1/degC", "1/K", 6.5e-4),  # in a compound unit: a difference
    ("1 /delta_degF", "1/K", 1.8),
    # lengths, inertias and the rest
    ("0.1 mm", "m", 1e-4),
    ("0.08mm", "m", 8e-5),
    ("+20 mm", "m", 0.02),
    ("-80 mN m", "N*m", -0.08),
    ("6.5e-4 kg m^2", "kg*m^2", 6.5e-4),
    ("6.5e-4 kg*m**2", "kg*m^2", 6.5e-4),
    ("6.5e-4 kg·m²", "kg*m^2", 6.5e-4),
    ("650 kg cm^2", "kg*m^2", 0.065),
    ("2 kg/(m s^2)", "Pa", 2.0),
    ("1 J/kg K", "J*K/kg", 1.0),  # left to right, as pint reads it
    ("3 m⁻¹", "1/m", 3.0),
    ("3 m^(-1)", "1/m", 3.0),
    ("15 cSt", "m^2/s", 15e-6),
    ("5 %", "1", 0.05),
    (".5 mm", "m", 5e-4),
    ("1e-3", "m", 1e-3),
    ("  7 ", "m", 7.0),
    # scenario and solver times and rates
    ("500 ms", "s", 0.5),
    ("20 us", "s", 2e-5),
    ("10 kHz", "Hz", 1e4),
])
def test_closed_form_values(text, unit, expected):
    assert to_si(text, unit) == pytest.approx(expected, rel=1e-12)


def test_plain_numbers_are_si():
    assert to_si(3, "m") == 3.0 and isinstance(to_si(3, "m"), float)
    assert to_si(2.5, "rad/s") == 2.5
    assert to_si("2.5", "Hz") == 2.5
    assert to_si(0, "K") == 0.0


@pytest.mark.parametrize("value, unit, error, word", [
    # frequency / angle powers that do not match
    ("5 rad^2/s", "rad/s", UnitMismatch, "power"),
    ("1 N m/rad^2", "N*m/rad", UnitMismatch, "power"),
    ("50Hz", "N*m/rad", UnitMismatch, "expected"),
    ("3 m", "s", UnitMismatch, "expected"),
    # temperatures
    ("80 delta_degC", "K", UnitMismatch, "difference"),
    ("80 Δ°C", "K", UnitMismatch, "difference"),
    ("80 delta_degF", "K", UnitMismatch, "difference"),
    ("-300 degC", "K", ValueError, "absolute zero"),
    ("-1 K", "K", ValueError, "absolute zero"),
    (-5, "K", ValueError, "absolute zero"),
    ("-5", "K", ValueError, "absolute zero"),
    # a unit without a value
    ("mm", "m", ValueError, "without a value"),
    ("rpm", "rad/s", ValueError, "without a value"),
    ("kg m^2", "kg*m^2", ValueError, "without a value"),
    # arithmetic and other text that is not NUMBER UNIT
    ("10**10**10 kg m^2", "kg*m^2", ValueError, "NUMBER UNIT"),
    ("2**3 m", "m", ValueError, "NUMBER UNIT"),
    ("0.2 0.3 kg m^2", "kg*m^2", ValueError, "NUMBER UNIT"),
    ("1 000 mm", "m", ValueError, "NUMBER UNIT"),
    ("1,5 mm", "m", ValueError, "NUMBER UNIT"),
    ("sqrt(2) m", "m", ValueError, "NUMBER UNIT"),
    ("2 m^0.5", "m", ValueError, "NUMBER UNIT"),
    ("2 m^2^2", "m^4", ValueError, "NUMBER UNIT"),
    ("2 (m)^2)", "m^2", ValueError, "parenthes"),
    ("2 ((m))", "m", ValueError, "parenthes"),
    ("2 (m", "m", ValueError, "parenthes"),
    ("2 m * * s", "m*s", ValueError, "NUMBER UNIT"),
    ("large", "m", ValueError, "NUMBER UNIT"),
    ("1 kg m^1000000", "kg*m^2", ValueError, "exponent"),
    ("1 m^5", "m^5", ValueError, "exponent"),
    ("1 m⁵", "m^5", ValueError, "exponent"),
    ("1 " + "m " * 150, "m", ValueError, "characters"),
    ("1" * 5000 + " kg", "kg", ValueError, "characters"),
    ("2 furlongs_per_blink", "m/s", ValueError, "unknown unit"),
    # not finite
    ("1e400 m", "m", ValueError, "finite"),
    ("1e308 km", "m", ValueError, "finite"),
    ("1e400", "m", ValueError, "finite"),
    ("inf", "m", ValueError, "finite"),
    ("nan", "m", ValueError, "finite"),
    (float("inf"), "m", ValueError, "finite"),
    (float("-inf"), "m", ValueError, "finite"),
    (float("nan"), "m", ValueError, "finite"),
    (10 ** 400, "m", ValueError, "finite"),
    # not a number at all
    (None, "m", ValueError, "null"),
    (True, "m", ValueError, "number"),
    ("", "m", ValueError, "empty"),
    ([1, 2], "m", ValueError, "number"),
])
def test_rejected(value, unit, error, word):
    with pytest.raises(error, match=word) as info:
        to_si(value, unit)
    assert not isinstance(info.value, OverflowError)


def test_arithmetic_is_never_evaluated():
    """The text that hung pint's parser is rejected at once, without pint."""
    import time

    t0 = time.perf_counter()
    for text in ("10**10**10 kg m^2", "9**9**9**9 m", "1 m^99999999999"):
        with pytest.raises(ValueError):
            to_si(text, "m")
    assert time.perf_counter() - t0 < 1.0


def test_conversions_are_cached_on_disk(monkeypatch, tmp_path):
    """A value computed once is written to units.json and read back (and checked) later."""
    monkeypatch.setenv("RATTLE_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(units, "_DISK", None)
    assert to_si("50 Hz", "rad/s") == pytest.approx(100 * PI)
    units._save_disk()
    units._DISK = None
    units._text_to_si.cache_clear()
    assert units._disk()[("50 Hz", "rad/s")] == pytest.approx(100 * PI)
    # an entry of an older parser version is not used
    (tmp_path / "units.json").write_text((tmp_path / "units.json").read_text().replace(
        f'"rattle": "{units._VERSION}"', '"rattle": "0"'))
    assert units._read_disk() == {}


# -- every unit a block declares ---------------------------------------------------------------

NUMERIC = ("scalar", "int", "list")


def declared_units():
    """Every unit of a numeric parameter or a signal input of every registered block, plus
    the scenario and solver fields and the units of body states."""
    found = set()
    for cls in registry.registry().values():
        for p in cls.params:
            if p.kind in NUMERIC:
                found.add(p.unit)
        for s in getattr(cls, "inputs", ()):
            found.add(s.unit)
    for fields in (SCENARIO_FIELDS, SOLVER_FIELDS):
        found.update(spec[0] for spec in fields.values())
    found.update(("rad", "rad/s", "m", "m/s"))
    return sorted(found)


def test_the_registry_declares_the_usual_units():
    found = declared_units()
    for unit in ("rad/s", "Hz", "K", "m", "kg*m^2", "N*m*s/rad", "1"):
        assert unit in found


@pytest.mark.parametrize("unit", declared_units())
def test_every_declared_unit_is_readable(unit):
    """'2.5 UNIT' in a field of UNIT is 2.5: every unit kind a block declares can be written."""
    if unit in ("", "1"):
        assert to_si("2.5", unit) == 2.5
        assert to_si("250 %", unit) == pytest.approx(2.5)
        return
    assert to_si(f"2.5 {unit}", unit) == pytest.approx(2.5, rel=1e-12)
    assert to_si(2.5, unit) == 2.5


def _kind(unit):
    """'angular speed', 'frequency' or None, from the declared unit string."""
    reg = units.registry()
    if not reg.Quantity(1, unit or "dimensionless").is_compatible_with("1/s"):
        return None
    return "frequency" if "Hz" in unit else "angular speed"


@pytest.mark.parametrize("unit", [u for u in declared_units() if _kind(u)])
def test_cross_conversions_of_every_speed_and_frequency_unit(unit):
    """A frequency is 2 pi f in a field of angular speed and an angular speed is
    omega / (2 pi) in a field of frequency."""
    if _kind(unit) == "angular speed":
        assert to_si("50 Hz", unit) == pytest.approx(100 * PI)
        assert to_si("3000 rpm", unit) == pytest.approx(100 * PI)
        assert to_si("180 deg/s", unit) == pytest.approx(PI)
    else:
        assert to_si("3000 rpm", unit) == pytest.approx(50.0)
        assert to_si("100 rad/s", unit) == pytest.approx(50 / PI)
        assert to_si("50 Hz", unit) == pytest.approx(50.0)
        assert to_si("2 kHz", unit) == pytest.approx(2000.0)
    assert to_si("7 /s", unit) == pytest.approx(7.0)


def test_an_absolute_temperature_field_is_declared_in_kelvin():
    """Every field in K is an absolute temperature: the rules above apply to all of them."""
    found = [u for u in declared_units()
             if units.registry().Unit(u or "dimensionless").dimensionality
             == units.registry().Unit("K").dimensionality]
    assert found == ["K"]
