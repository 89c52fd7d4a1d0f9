"""How far the CoupledClutches models are from the ideal Coulomb clutch of Modelica: the
shipped one (models/coupled_clutches.yaml, ideal_clutch: the stuck torque solved jointly)
and the bristle (models/coupled_clutches_bristle.yaml, friction_clutch), with what a
stiffer bristle costs (issue 24 item 5).

The reference is the event-based solution of the ideal law (stuck / sliding / free, exact
lock and breakaway events, scipy's solve_ivp at rtol 1e-12) of
tests/blocks/test_friction_clutch.py, imported from there. For each setting the model is
run once and compared on its 2 kHz samples:

- every clutch's relative speed w_rel = omega_b - omega_a against the ideal one, the
  largest difference over the whole run divided by the range (max - min) of the ideal
  w_rel;
- every lock of the ideal solution (a sliding clutch whose slip reaches zero): where the
  model's |w_rel| falls through 1e-3 of the range nearest to it, against where the ideal
  |w_rel| does on the same samples (linear interpolation between them), in ms (a
  bristle's slip crosses zero at the lock, an ideal clutch's stays in its stick band);
- the solver's steps and rhs evaluations (exact counts; no timing).

    python benchmarks/clutch_exactness.py            # the shipped model and the variants
    python benchmarks/clutch_exactness.py coupled_clutches_bristle "z_max=2.5e-5"
                                                     # one model, --set overrides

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


def falls_through(t, x, level):
    """Times where |x| falls through ``level`` from above, linearly interpolated."""
    g = np.abs(x) - level
    k = np.nonzero((g[:-1] > 0.0) & (g[1:] <= 0.0))[0]
    return t[k] - g[k] * (t[k + 1] - t[k]) / (g[k + 1] - g[k])


def lock_errors(t, W, ref, locks):
    """[(clutch, ideal lock time, |model - ideal| time of |w_rel| falling through 1e-3 of
    the range)] for every ideal lock."""
    out = []
    for i, t_lock in locks:
        w_ref = ref[:, i + 1] - ref[:, i]
        level = 1e-3 * np.ptp(w_ref)
        ideal_t = falls_through(t, w_ref, level)
        ideal_t = ideal_t[np.argmin(np.abs(ideal_t - t_lock))]
        model_t = falls_through(t, W[:, i + 1] - W[:, i], level)
        out.append((i, t_lock, float(np.min(np.abs(model_t - ideal_t))) if model_t.size
                    else math.inf))
    return out


def measure(segments, overrides=(), model="coupled_clutches"):
    r, W = ideal.run_coupled(overrides, model)
    t = r.time
    ref, _ = ideal.on_segments(segments, t)
    speed = []
    for i in range(3):
        w_rel, w_ref = W[:, i + 1] - W[:, i], ref[:, i + 1] - ref[:, i]
        e = np.abs(w_rel - w_ref)
        speed.append((float(e.max() / np.ptp(w_ref)), float(t[np.argmax(e)])))
    return speed, lock_errors(t, W, ref, ideal_locks(segments)), r.stats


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


B = "coupled_clutches_bristle"
VARIANTS = {  # label: (model, overrides)
    "shipped: ideal_clutch (v_stick 1e-4)": ("coupled_clutches", []),
    "ideal_clutch, v_stick 1e-6": ("coupled_clutches", ["clutchN.v_stick=1e-6"]),
    "bristle as shipped before (z_max 1e-4, v_s 0.01, breakaway 0.95, stick_damping 0.7)":
        (B, ["clutchN.v_s=0.01"]),
    "bristle, v_s 1e-3": (B, []),
    "bristle, z_max 2.5e-5, v_s 1e-3": (B, ["z_max=2.5e-5"]),
    "bristle, z_max 1e-5, v_s 1e-3": (B, ["z_max=1e-5"]),
    "bristle, z_max 2.5e-6, v_s 1e-3": (B, ["z_max=2.5e-6"]),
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
    variants = {" ".join(argv[1:]): (argv[0], argv[1:])} if argv else VARIANTS
    for label, (model, overrides) in variants.items():
        report(f"{model}: {label}", *measure(segments, expand(overrides), model))


if __name__ == "__main__":
    main(sys.argv[1:])
