"""Command-line values read as one mechanism each: counts within bounds, and speeds in the
kind of the body whose speed they set.

- :func:`count` makes the argparse type of every count option (``--points``,
  ``--max-runs``, ``--max-samples``, ``--workers``): a whole number (``1e6`` is accepted)
  from a lower to an upper limit, so that ``--points 1e9`` or ``--max-runs inf`` is a clear
  message (exit 2), never a MemoryError or OverflowError.
- :func:`body_speed` and :func:`speed_range` read ``--at`` and ``--speed`` in the units of
  the body they set: rpm or rad/s for a rotational body, km/h or m/s for a translational
  one (a bare number is rad/s or m/s); a speed of the other kind is refused, naming the
  body and the units that fit.
"""
import argparse
import math

from .errors import ModelError
from .units import UnitMismatch, to_si

#: SI unit and the units a user may give, per kind of body
SPEED_UNITS = {"rotational": ("rad/s", "rpm or rad/s"),
               "translational": ("m/s", "km/h or m/s")}


def count(what, low, high):
    """The argparse type of a count option: a whole number in [low, high] (``what``: what
    it counts, for the message)."""

    def parse(text):
        try:
            n = float(text)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(
                f"expected a whole number of {what}, got {text!r}") from None
        if not (math.isfinite(n) and n == int(n) and low <= n <= high):
            raise argparse.ArgumentTypeError(
                f"expected a whole number of {what} from {low:,} to {high:,}, got {text!r}")
        return int(n)

    parse.__name__ = what  # argparse names the type in some of its own messages
    return parse


def body_speed(text, body, kind, option):
    """``text`` (``2000rpm``, ``36km/h``, a bare number in SI) as a speed of ``body``, whose
    ``kind`` is rotational or translational: rad/s or m/s. ModelError naming ``option``."""
    unit, units = SPEED_UNITS.get(kind, SPEED_UNITS["rotational"])
    try:
        return to_si(text, unit)
    except UnitMismatch:
        raise ModelError(f"{text!r} is not a speed of the {kind} body {body!r}: give it in "
                         f"{units} (a bare number is {unit})", None, None, option) from None
    except ValueError as exc:
        raise ModelError(str(exc), None, None, option) from None


def speed_range(text, body, kind, option, low_zero):
    """``LOW..HIGH`` as two speeds of ``body`` (see :func:`body_speed`); needs
    0 < LOW < HIGH, or 0 <= LOW with ``low_zero``, and a finite HIGH."""
    lo, sep, hi = str(text).partition("..")
    if not sep:
        raise ModelError(f"expected a range LOW..HIGH such as 800rpm..6000rpm, got "
                         f"{text!r}", None, None, option)
    w0, w1 = body_speed(lo, body, kind, option), body_speed(hi, body, kind, option)
    if not ((0 <= w0 if low_zero else 0 < w0) and w0 < w1 and math.isfinite(w1)):
        unit, units = SPEED_UNITS.get(kind, SPEED_UNITS["rotational"])
        raise ModelError(f"need {'0 <=' if low_zero else '0 <'} LOW < HIGH ({units}; a bare "
                         f"number is {unit}), got {text!r}", None, None, option)
    return w0, w1
