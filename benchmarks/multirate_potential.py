"""Would a multirate scheme pay on the reference launch? What limits the step, measured.

Issue 23's stretch item asks whether stepping each idle gear at its own rate (or an exact
impact law for its free flights) could give the same rattle statistics at a fraction of the
steps. Before building one, this measures on the reference launch (``--t-end``, default
0.8 s):

1. which states limit the step: the share of tried steps whose error each state dominated
   (the loop's count, ``wk[WK_WORST]``), summed over the idle gears' states and over the
   rest of the driveline;
2. the steps the rest of the driveline needs on its own: the same run with the idle gears'
   states taken out of the error norm (their atol set to inf), so that the driveline, the
   tyres and the car set the step alone. This is the slow rate of a multirate scheme (its
   idle gears, integrated at that rate, are then wrong: the rattle figures of this run are
   printed to show it, not to be used);
3. the same with both gears of every rattling pair out of the norm (the smallest fast
   group that holds the contacts), and how many kernels act on them: what a fast group
   would evaluate at the contact rate on top of the slow group's steps.

    python benchmarks/multirate_potential.py [--t-end 0.8]
"""
import argparse

import numpy as np

from rattle.core import run as R
from rattle.core.model import load_model
from rattle.core.solvers import loop as L
from rattle.core.system import recorded_signals
from rattle.models import builtin


def integrate(model, lay, mod, loop, t_end, free=()):
    """A run of the loop; ``free``: state indices taken out of the error norm."""
    run = R.Integration(lay, mod, loop, model.solver, 0.0, t_end,
                        1.0 / model.scenario["sample_rate"], recorded_signals(lay, model.record))
    atol = run.args[10]
    for i in free:
        atol[i] = np.inf
    run.ctx[L.CTX_NCTRL] = max(int(np.sum(np.isfinite(atol))), 1)
    records = []
    while True:
        status = run.advance()
        if status == L.STATUS_YIELD:
            run.check_progress(True)
        records.append(run.take_chunk()[1])
        if status not in (L.STATUS_BUFFER, L.STATUS_EVENTS_FULL, L.STATUS_YIELD):
            break
    if status != L.STATUS_DONE:
        raise SystemExit(f"the run stopped with status {status}")
    return run, records


def rattle_figures(lay, records):
    """Contacts per clearance element (all records of the run)."""
    pairs = np.concatenate([r[1] for r in records]) if records else np.zeros(0, int)
    return {lay.kernels[c].name: int(np.sum(pairs == k)) for k, c in enumerate(lay.clearances)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=0.8)
    args = ap.parse_args()
    model = load_model(builtin("reference"))
    lay, mod = R.prepare(model)
    loop, _, _ = R.compile_model(mod, model.solver["method"], lay.ndof)
    # the idle gears: the bodies of a rattling pair that an open synchroniser would lock
    # (each its own DOF, driven by nothing but its mesh, drags and synchroniser drag)
    idle_bodies = {lay.bodies[b] for c in lay.clearances for b in lay.kernels[c].ports
                   if any(b in k.ports and k.spec.cls.name == "synchronizer"
                          for k in lay.kernels)}
    idle_dofs = sorted({lay.body_dof[lay.body_index[b]] for b in idle_bodies})
    idle_states = [*idle_dofs, *(lay.ndof + d for d in idle_dofs)]
    print(f"reference launch, {args.t_end} s; idle gears: {', '.join(sorted(idle_bodies))} "
          f"({len(idle_states)} of {lay.n_states} states)")

    run, records = integrate(model, lay, mod, loop, args.t_end)
    worst = run.wk[L.WK_WORST]
    tried = worst.sum()
    idle_share = worst[idle_states].sum() / tried
    print(f"\n1. single rate: {int(run.istat[L.ST_STEPS])} steps "
          f"({int(run.istat[L.ST_REJECTED])} rejected), {int(run.istat[L.ST_RHS])} rhs "
          f"evaluations")
    print(f"   steps whose error an idle gear's state dominated: {idle_share:.1%}")
    top = np.argsort(worst)[::-1][:8]
    print("   the states that limit most steps: " + ", ".join(
        f"{lay.state_names[i]} {worst[i] / tried:.1%}" for i in top if worst[i]))
    single = rattle_figures(lay, records)

    slow, slow_records = integrate(model, lay, mod, loop, args.t_end, free=idle_states)
    ratio = slow.istat[L.ST_STEPS] / run.istat[L.ST_STEPS]
    print(f"\n2. the rest of the driveline alone sets the step: "
          f"{int(slow.istat[L.ST_STEPS])} steps ({ratio:.2f} of the single-rate run)")
    print("   contacts per pair, single rate / idle gears out of the norm (these are wrong):")
    fast = rattle_figures(lay, slow_records)
    for name in single:
        print(f"     {name:<8} {single[name]:6d} / {fast[name]:6d}")
    # the rattling pairs whole: the idle gears and the shaft gears they mesh with
    pair_bodies = {lay.bodies[b] for c in lay.clearances for b in lay.kernels[c].ports
                   if any(lay.bodies[o] in idle_bodies for o in lay.kernels[c].ports)}
    pair_dofs = sorted({lay.body_dof[lay.body_index[b]] for b in pair_bodies})
    pairs_out, _ = integrate(model, lay, mod, loop, args.t_end,
                             free=[*pair_dofs, *(lay.ndof + d for d in pair_dofs)])
    ratio2 = pairs_out.istat[L.ST_STEPS] / run.istat[L.ST_STEPS]
    w2 = pairs_out.wk[L.WK_WORST]
    print(f"\n3. both gears of every rattling pair ({', '.join(sorted(pair_bodies))}) out of "
          f"the norm: {int(pairs_out.istat[L.ST_STEPS])} steps ({ratio2:.2f}); then limiting: "
          + ", ".join(f"{lay.state_names[i]} {w2[i] / w2.sum():.0%}"
                      for i in np.argsort(w2)[::-1][:4]))
    fast = [kb for kb in lay.kernels if any(lay.bodies[b] in pair_bodies for b in kb.ports)]
    print(f"   kernels acting on those gears: {len(fast)} of {len(lay.kernels)}: a fast "
          f"group stepped at the single-rate pace would cost about {len(fast) / len(lay.kernels):.2f} "
          f"of an evaluation per step on top of the slow group's {ratio2:.2f} (by kernel "
          f"count): about {ratio2 + len(fast) / len(lay.kernels):.2f} of the single-rate work")


if __name__ == "__main__":
    main()
