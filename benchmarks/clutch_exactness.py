"""How far the shipped CoupledClutches model (models/coupled_clutches.yaml) is from the ideal
Coulomb clutch of Modelica, and what a stiffer bristle costs (issue 24 item 5).

The reference is the event-based solution of the ideal law (stuck / sliding / free, exact
lock and breakaway events, scipy's solve_ivp at rtol 1e-12) of
tests/blocks/test_friction_clutch.py, imported from there. For each setting the model is
run once and compared on its 2 kHz samples:

- every clutch's relative speed w_rel = omega_b - omega_a against the ideal one, the
  largest difference over the whole run divided by the range (max - min) of the ideal
  w_rel;
- every lock of the ideal solution (a sliding clutch whose slip reaches zero): the model's
  lock time is where its w_rel crosses zero nearest to it (linear interpolation between
  samples), the error in ms;
- the solver's steps and rhs evaluations (exact counts; no timing).

    python benchmarks/clutch_exactness.py                 # the shipped model and variants
    python benchmarks/clutch_exactness.py "z_max=2.5e-5"  # one setting (--set overrides)

Results: benchmarks/README.md, "Clutch exactness".
"""
import math
from pathlib import Path
import sys

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests" / "blocks"))
import test_friction_clutch as ideal  # noqa: E402  (the event-based reference)

GOAL_SPEED, GOAL_LOCK_MS = 1e-3, 1.0


def ideal_locks(segments):
    """[(clutch index, time)] of every lock of the ideal solution."""
    out = []
    for (sol, m), (_, m2) in zip(segments, segments[1:]):
        out += [(i, float(sol.t[-1])) for i in range(3)
                if m[i] == ideal.SLIP and m2[i] == ideal.STUCK]
    return out


def zero_crossings(t, x):
    """Times where x changes sign (or reaches zero), linearly interpolated."""
    s = np.sign(x)
    k = np.nonzero((s[:-1] != s[1:]) | (s[1:] == 0))[0]
    return t[k] - x[k] * (t[k + 1] - t[k]) / np.where(x[k + 1] != x[k], x[k + 1] - x[k], 1.0)


def measure(segments, overrides=()):
    r, W = ideal.run_coupled(overrides)
    t = r.time
    ref, _ = ideal.on_segments(segments, t)
    speed = []
    for i in range(3):
        w_rel, w_ref = W[:, i + 1] - W[:, i], ref[:, i + 1] - ref[:, i]
        e = np.abs(w_rel - w_ref)
        speed.append((float(e.max() / np.ptp(w_ref)), float(t[np.argmax(e)])))
    locks = []
    for i, t_lock in ideal_locks(segments):
        z = zero_crossings(t, W[:, i + 1] - W[:, i])
        locks.append((i, t_lock, float(np.min(np.abs(z - t_lock))) if z.size else math.inf))
    return speed, locks, r.stats


def report(label, speed, locks, stats):
    worst = max(s for s, _ in speed)
    lock_ms = max(e for _, _, e in locks) * 1e3
    ok = worst <= GOAL_SPEED and lock_ms <= GOAL_LOCK_MS
    print(f"{label}\n  w_rel error / range per clutch: "
          + ", ".join(f"{s:.2e} (at {at:.4f} s)" for s, at in speed)
          + "\n  lock time errors: " + ", ".join(f"clutch{i + 1} {tl:.4f} s: {e * 1e3:.2f} ms"
                                                 for i, tl, e in locks)
          + f"\n  steps {stats['steps']}, rhs evaluations {stats['rhs_evaluations']}"
          + f"\n  goal (<= {GOAL_SPEED:g} of range, <= {GOAL_LOCK_MS:g} ms): "
          + ("met" if ok else f"not met (worst {worst:.2e}, {lock_ms:.2f} ms)"), flush=True)


VARIANTS = {
    "shipped (z_max 1e-4, v_s 0.01, breakaway 0.95, stick_damping 0.7)": [],
    "v_s 1e-3": ["clutchN.v_s=1e-3"],
    "z_max 2.5e-5, v_s 1e-3": ["z_max=2.5e-5", "clutchN.v_s=1e-3"],
    "z_max 1e-5, v_s 1e-3": ["z_max=1e-5", "clutchN.v_s=1e-3"],
    "z_max 2.5e-6, v_s 1e-3": ["z_max=2.5e-6", "clutchN.v_s=1e-3"],
}


def expand(overrides):
    """``clutchN.X=V`` stands for the same override of clutch1, clutch2 and clutch3."""
    out = []
    for o in overrides:
        out += [o.replace("clutchN", f"clutch{i}") for i in (1, 2, 3)] if "clutchN" in o \
            else [o]
    return out


def main(argv):
    segments, _ = ideal.coupled_clutches_reference()
    variants = {" ".join(argv): list(argv)} if argv else VARIANTS
    for label, overrides in variants.items():
        report(label, *measure(segments, expand(overrides)))


if __name__ == "__main__":
    main(sys.argv[1:])
