"""Convergence study of rattle's error control: which solver settings reproduce the impact
statistics of a tight reference, and at what cost in rhs evaluations.

Method
------
Rattle impacts are chaotic: any perturbation (a tolerance, the step-size controller, a
nanoradian of initial angle) changes the individual impacts after a few tens of
milliseconds, so two settings cannot be compared run against run. They are compared as
ensembles instead: K runs whose initial angle of the 2nd-gear idler differs by a few
nanoradians (``initial.G2.theta = k * 1e-9 rad`` for member k = 1..K, the model starts it
at 0), and the ensemble statistics are compared.

Case: the built-in reference model, its 1st-gear wide-open-throttle launch shortened to
``--t-end`` (0.8 s), sampled at 2 kHz (enough for the RMS mesh force).

Metrics, for each unloaded (rattling) pair mesh2..mesh5: the impact count (drive + coast
flank) and the RMS of the sampled mesh force over the run, ``sqrt(mean(F**2))``. The
loaded pairs (mesh1, final) are reported but not tested.

Reference: ``--k-ref`` (12) members at rtol 1e-10 with the most conservative settings
(speeds controlled absolutely, the energy ledger in the error norm, I controller
``beta = 0``, contact step cap 0.2). Whether rtol 1e-10 is itself converged is checked
first on ``--k-check`` (2) members against rtol 1e-11: the difference of the member means
is set against the reference ensemble's spread, ``z = (m11 - m10) / (s_ref sqrt(2/Kc))``,
and the time at which each pair's impact sequence first differs (by more than 0.1 ms)
between the two tolerances is shown: the horizon of the chaos.

Candidates: every combination of ``solver.speed_error`` {relative, absolute} x
``solver.ledger_error`` {excluded, in_norm} x ``solver.beta`` {0, 0.04} x
``solver.max_step_fraction`` {0.2, 0} at rtol 1e-6, then the ``--n-best`` (3) cheapest
passing ones (by mean rhs evaluations) again at each of ``--extra-rtols`` (1e-5, 1e-7);
``--k`` (8) members each. For every (pair, metric)

    z = (mean_cand - mean_ref) / sqrt(s_ref**2 / K_ref + s_cand**2 / K)

(sample standard deviations, Welch). A candidate passes when |z| < 3 for all 8 values.
Member k of every ensemble uses the same offset k * 1e-9 rad; the settings differ, so the
trajectories decorrelate long before t_end and the ensembles are treated as independent.
With 8 tests per candidate and Welch degrees of freedom near 15, a statistically
equivalent candidate still fails now and then (about 7 % per candidate): a single
marginal failure (|z| just above 3 in one metric) is weaker evidence than a consistent
drift of one metric across related candidates. The per-candidate test only detects large
drifts (about 3 standard errors: some 8 % of an impact count, 20-30 % of an RMS force
with the default sizes), so two pooled checks with more power follow: all grid runs
against the reference, and each setting's main effect (the half of the full-factorial
grid at one level against the other half, 64 runs against 64 with the default sizes).
The RMS force is intermittent (a few hard impacts dominate it) and its z understates the
real scatter: two 36-member reference ensembles of the same settings (members 1-36 and
37-72) once differed by z = 4.2 in the mesh5 RMS force, while their impact counts agreed
within |z| < 1. Impact counts are the sharper test; read an RMS failure near |z| = 3 as
noise unless related candidates drift the same way.

Cost: rhs evaluations, steps and the rejected fraction (rejected / attempted steps) are
exact counts, unaffected by the load of a shared machine; solve times are stored in the
raw results but not used.

Runs go to a pool of ``--workers`` (2) processes. The parent first compiles (or loads
from the caches) the model's system once with a very short run, so the workers only load
machine code. Every run's overrides, stats and metrics are saved as JSON (``--json``,
/tmp/convergence_results.json) and the tables as markdown (``--md``,
/tmp/convergence_table.md).

Run:
    python benchmarks/convergence.py [--t-end 0.8] [--k-ref 12] [--k 8] [--workers 2]
    python benchmarks/convergence.py --quick        # smoke test: tiny ensembles, 0.1 s
"""
import argparse
import itertools
import json
import math
import multiprocessing as mp
import os
import platform
import subprocess
import sys
import time

import numpy as np

RATTLING = ("mesh2", "mesh3", "mesh4", "mesh5")
LOADED = ("mesh1", "final")
METRICS = ("impacts", "rms_force")
Z_LIMIT = 3.0
PERTURB_PATH = "initial.G2.theta"
PERTURB_STEP = 1e-9  # rad per member index

OLD_DEFAULT = dict(speed_error="absolute", ledger_error="in_norm", beta=0.0, cap=0.2)
CONSERVATIVE = OLD_DEFAULT


# --------------------------------------------------------------------------- runs

def settings_overrides(s):
    return [f"solver.rtol={s['rtol']!r}", f"solver.speed_error={s['speed_error']}",
            f"solver.ledger_error={s['ledger_error']}", f"solver.beta={s['beta']!r}",
            f"solver.max_step_fraction={s['cap']!r}"]


def label(s):
    return (f"{s['speed_error']}/{s['ledger_error']}/beta {s['beta']:g}/cap {s['cap']:g}"
            f"/rtol {s['rtol']:.0e}")


def run_one(task):
    """Worker: one simulation; returns a JSON-ready record (never raises)."""
    from rattle.core.model import load_model
    from rattle.core.run import simulate
    from rattle.models import builtin

    t0 = time.perf_counter()
    theta = task["member"] * PERTURB_STEP
    overrides = [f"scenario.t_end={task['t_end']!r}", "scenario.sample_rate=2000",
                 f"{PERTURB_PATH}={theta!r}", *settings_overrides(task["settings"])]
    rec = dict(task, theta=theta, overrides=overrides)
    try:
        res = simulate(load_model(builtin("reference"), overrides=overrides))
    except Exception as exc:  # a failed run fails its candidate; keep going
        rec.update(ok=False, error=f"{type(exc).__name__}: {exc}",
                   wall=time.perf_counter() - t0)
        return rec
    st = res.stats
    pairs = {}
    for pair in RATTLING + LOADED:
        ev = res.events[pair]
        force = res.signals[f"{pair}.force"]
        pairs[pair] = dict(
            impacts_drive=ev["impacts_drive"], impacts_coast=ev["impacts_coast"],
            impacts=ev["impacts_drive"] + ev["impacts_coast"],
            rms_force=float(np.sqrt(np.mean(force ** 2))))
        if task.get("keep_events"):
            pairs[pair]["event_time"] = ev["time"].tolist()
            pairs[pair]["event_flank"] = ev["flank"].tolist()
    rec.update(ok=True, pairs=pairs, wall=time.perf_counter() - t0,
               stats={k: st[k] for k in ("rhs_evaluations", "steps", "rejected", "events",
                                         "event_locator_evaluations", "solve_time",
                                         "compile_time", "cache", "max_step",
                                         "shortest_contact", "t_final")})
    return rec


def warm_up(t_end):
    """Compile (or load) the system and loop once in this process, so the workers load."""
    t0 = time.perf_counter()
    rec = run_one(dict(group="warm-up", member=0, t_end=min(t_end, 1e-3),
                       settings=dict(CONSERVATIVE, rtol=1e-6)))
    if not rec["ok"]:
        raise SystemExit(f"warm-up run failed: {rec['error']}")
    print(f"warm-up: compile/cache {rec['stats']['compile_time']:.1f} s "
          f"({rec['stats']['cache']}), {time.perf_counter() - t0:.1f} s in all", flush=True)


def check_perturbation_path():
    from rattle.core.model import load_model
    from rattle.models import builtin

    m = load_model(builtin("reference"), overrides=[f"{PERTURB_PATH}=1e-9"])
    body = PERTURB_PATH.split(".")[1]
    got = m.initial.get(body, {}).get("theta")
    if got != 1e-9:
        raise SystemExit(f"{PERTURB_PATH} was not applied (initial[{body!r}] = "
                         f"{m.initial.get(body)})")


def run_batch(pool, tasks, done_so_far, total_hint):
    """Run tasks (longest first) on the pool, printing progress; returns the records."""
    out = []
    t0 = time.perf_counter()
    for rec in pool.imap_unordered(run_one, tasks):
        out.append(rec)
        n = done_so_far + len(out)
        if rec["ok"]:
            what = (f"{rec['stats']['rhs_evaluations']:>9,d} rhs, "
                    f"{rec['stats']['solve_time']:.2f} s solve")
        else:
            what = f"FAILED: {rec['error']}"
        print(f"[{n:>4}/{total_hint}] {time.perf_counter() - t0:7.1f} s  {rec['group']:<46} "
              f"k={rec['member']:<3} {what}", flush=True)
    return out


# --------------------------------------------------------------------------- statistics

def values(records, pair, metric):
    return np.array([r["pairs"][pair][metric] for r in records if r["ok"]], dtype=float)


def mean_sd(x):
    return (float(np.mean(x)), float(np.std(x, ddof=1)) if len(x) > 1 else float("nan"))


def welch_z(ref, cand):
    (mr, sr), (mc, sc) = mean_sd(ref), mean_sd(cand)
    den = math.sqrt(sr ** 2 / len(ref) + sc ** 2 / len(cand))
    if den == 0.0 or not math.isfinite(den):
        return 0.0 if mc == mr else math.copysign(math.inf, mc - mr)
    return (mc - mr) / den


def summarise(group, records, ref, k_expected):
    ok = [r for r in records if r["ok"]]
    z = {f"{p}.{m}": welch_z(values(ref, p, m), values(ok, p, m))
         for p in RATTLING for m in METRICS} if ok else {}
    worst = max(z, key=lambda key: abs(z[key])) if z else None
    steps = sum(r["stats"]["steps"] for r in ok)
    rejected = sum(r["stats"]["rejected"] for r in ok)
    complete = len(ok) == k_expected
    return dict(
        group=group, settings=records[0]["settings"], members=len(ok),
        failed=[r["error"] for r in records if not r["ok"]],
        passed=complete and all(abs(v) < Z_LIMIT for v in z.values()),
        z=z, worst=worst, worst_z=abs(z[worst]) if worst else None,
        means={f"{p}.{m}": mean_sd(values(ok, p, m))[0]
               for p in RATTLING + LOADED for m in METRICS} if ok else {},
        rhs=float(np.mean([r["stats"]["rhs_evaluations"] for r in ok])) if ok else None,
        steps=steps / len(ok) if ok else None,
        rejected_fraction=rejected / (steps + rejected) if ok else None)


def first_divergence(a, b, tol=1e-4):
    """Time of the first impact that differs (time by > tol s, or flank) between two runs."""
    out = {}
    for pair in RATTLING:
        ta, fa = a["pairs"][pair]["event_time"], a["pairs"][pair]["event_flank"]
        tb, fb = b["pairs"][pair]["event_time"], b["pairs"][pair]["event_flank"]
        t = None
        for i in range(min(len(ta), len(tb))):
            if abs(ta[i] - tb[i]) > tol or fa[i] != fb[i]:
                t = min(ta[i], tb[i])
                break
        if t is None and len(ta) != len(tb):
            t = (ta if len(ta) > len(tb) else tb)[min(len(ta), len(tb))]
        out[pair] = t
    return out


# --------------------------------------------------------------------------- report

def fmt_z(s):
    if s["worst"] is None:
        return "n/a"
    return f"{s['worst_z']:.2f} ({s['worst']})"


def markdown(meta, ref, ref_sum, check, cands, rtol_ref, rtol_check, pooled):
    L = []
    L.append(f"# rattle convergence study ({meta['date']})\n")
    L.append(f"Reference model, 1st-gear WOT launch, t_end {meta['t_end']:g} s, 2 kHz; "
             f"ensembles perturb `{PERTURB_PATH}` by k * 1e-9 rad. Reference: "
             f"{meta['k_ref']} members at rtol {rtol_ref:g}, {label(ref[0]['settings'])}. "
             f"Candidates: {meta['k']} members; pass = |z| < {Z_LIMIT:g} for all "
             f"{len(RATTLING) * len(METRICS)} (pair, metric). rattle {meta['rattle']}, "
             f"git {meta['git']}.\n")
    old = next((c for c in cands if c["settings"] == dict(OLD_DEFAULT, rtol=1e-6)), None)
    L.append("## Candidates\n")
    L.append("| speed_error | ledger_error | beta | cap | rtol | pass | worst \\|z\\| (pair.metric)"
             " | rhs evaluations | vs old default | steps | rejected | mesh1 / final impacts |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for c in sorted(cands, key=lambda c: (c["rhs"] is None, c["rhs"] or 0)):
        s = c["settings"]
        rel = f"{c['rhs'] / old['rhs']:.2f}x" if old and c["rhs"] else ""
        mark = " (old default)" if s == dict(OLD_DEFAULT, rtol=1e-6) else ""
        fail = f" ({len(c['failed'])} runs failed)" if c["failed"] else ""
        L.append(f"| {s['speed_error']}{mark} | {s['ledger_error']} | {s['beta']:g} | "
                 f"{s['cap']:g} | {s['rtol']:.0e} | {'yes' if c['passed'] else '**no**'}{fail} "
                 f"| {fmt_z(c)} | {c['rhs']:,.0f} | {rel} | {c['steps']:,.0f} | "
                 f"{100 * c['rejected_fraction']:.1f} % | "
                 f"{c['means']['mesh1.impacts']:.1f} / {c['means']['final.impacts']:.1f} |"
                 if c["rhs"] else f"| {label(s)} | all runs failed: {c['failed'][0]} |")
    passing = [c for c in cands if c["passed"]]
    if passing:
        best = min(passing, key=lambda c: c["rhs"])
        L.append(f"\nCheapest passing candidate: **{label(best['settings'])}**, "
                 f"{best['rhs']:,.0f} rhs evaluations (worst |z| {fmt_z(best)}).\n")
    else:
        L.append("\nNo candidate passed.\n")
    L.append("## z per (pair, metric)\n")
    keys = [f"{p}.{m}" for p in RATTLING for m in METRICS]
    L.append("| candidate | " + " | ".join(k.replace("rms_force", "rms") for k in keys) + " |")
    L.append("|---|" + "---|" * len(keys))
    for c in sorted(cands, key=lambda c: (c["settings"]["rtol"], label(c["settings"]))):
        if c["z"]:
            L.append(f"| {label(c['settings'])} | " +
                     " | ".join(f"{c['z'][k]:+.2f}" for k in keys) + " |")
    L.append(f"\n## Pooled drift checks (rtol {meta['rtol']:g} grid)\n")
    L.append("z (Welch) and, in brackets, the relative difference of the means. By chance "
             "alone, a row of 8 values has a |z| above 2.5 about one time in ten (more often "
             "where the small reference ensemble dominates the denominator).\n")
    L.append("| comparison | " + " | ".join(k.replace("rms_force", "rms") for k in keys) + " |")
    L.append("|---|" + "---|" * len(keys))
    for what, row in pooled:
        L.append(f"| {what} | " + " | ".join(f"{row[k][0]:+.2f} ({100 * row[k][1]:+.1f} %)"
                                            for k in keys) + " |")
    L.append("\n## Reference ensemble\n")
    L.append(f"rtol {rtol_ref:g}, {len(ref)} members: mean {ref_sum['rhs']:,.0f} rhs "
             f"evaluations, {ref_sum['steps']:,.0f} steps, rejected "
             f"{100 * ref_sum['rejected_fraction']:.1f} %, solve "
             f"{np.mean([r['stats']['solve_time'] for r in ref]):.2f} s per run "
             f"(shared machine).\n")
    L.append("| pair | impacts mean | impacts sd | rms force mean (N) | rms force sd (N) |")
    L.append("|---|---|---|---|---|")
    for p in RATTLING + LOADED:
        mi, si = mean_sd(values(ref, p, "impacts"))
        mf, sf = mean_sd(values(ref, p, "rms_force"))
        L.append(f"| {p} | {mi:.1f} | {si:.1f} | {mf:.2f} | {sf:.2f} |")
    if check:
        L.append(f"\n## Is rtol {rtol_ref:g} converged? ({check['members']} members vs rtol "
                 f"{rtol_check:g})\n")
        L.append(f"Cost: {check['rhs_ref']:,.0f} rhs evaluations at {rtol_ref:g}, "
                 f"{check['rhs_check']:,.0f} at {rtol_check:g} (solve "
                 f"{check['solve_check']:.2f} s per run). z = difference of the member means "
                 f"/ (reference sd * sqrt(2/{check['members']})).\n")
        L.append(f"| pair | metric | rtol {rtol_ref:g} members | rtol {rtol_check:g} members "
                 f"| z |")
        L.append("|---|---|---|---|---|")
        for key, row in check["rows"].items():
            p, m = key.split(".")
            f = "{:.0f}" if m == "impacts" else "{:.2f}"
            L.append(f"| {p} | {m} | " + ", ".join(f.format(v) for v in row["ref"]) + " | " +
                     ", ".join(f.format(v) for v in row["check"]) + f" | {row['z']:+.2f} |")
        L.append("\nFirst impact that differs (by more than 0.1 ms, or its flank) between the two "
                 "tolerances, same member, s:\n")
        L.append("| member | " + " | ".join(RATTLING) + " |")
        L.append("|---|" + "---|" * len(RATTLING))
        for m, div in check["divergence"].items():
            L.append(f"| {m} | " + " | ".join("none" if div[p] is None else f"{div[p]:.4f}"
                                               for p in RATTLING) + " |")
    return "\n".join(L) + "\n"


FACTORS = (("speed_error", "absolute", "relative"), ("ledger_error", "in_norm", "excluded"),
           ("beta", 0.0, 0.04), ("cap", 0.2, 0.0))


def pooled_effects(ref, grid_runs):
    """Drift checks with more power than one candidate's: every grid run (rtol --rtol)
    pooled against the reference, and each factor's main effect (the half of the grid at
    one level against the other half; the grid is a full factorial, so the other factors
    are balanced). Returns rows of (what, {pair.metric: (z, relative difference)})."""
    def row(a, b):
        out = {}
        for p in RATTLING:
            for m in METRICS:
                va, vb = values(a, p, m), values(b, p, m)
                out[f"{p}.{m}"] = (welch_z(va, vb), float(vb.mean() / va.mean() - 1.0))
        return out

    ok = [r for r in grid_runs if r["ok"]]
    rows = [(f"all {len(ok)} grid runs vs reference", row(ref, ok))]
    for name, a, b in FACTORS:
        ra = [r for r in ok if r["settings"][name] == a]
        rb = [r for r in ok if r["settings"][name] == b]
        if len(ra) > 1 and len(rb) > 1:
            rows.append((f"{name} {a} -> {b} ({len(ra)} vs {len(rb)} runs)", row(ra, rb)))
    return rows


def convergence_check(ref_recs, chk_ref, chk, ref_sd):
    rows = {}
    kc = len(chk)
    for p in RATTLING:
        for m in METRICS:
            a, b = values(chk_ref, p, m), values(chk, p, m)
            den = ref_sd[f"{p}.{m}"] * math.sqrt(2.0 / kc)
            z = (b.mean() - a.mean()) / den if den > 0 else 0.0
            rows[f"{p}.{m}"] = dict(ref=a.tolist(), check=b.tolist(), z=float(z))
    by_member = {r["member"]: r for r in chk_ref}
    divergence = {r["member"]: first_divergence(by_member[r["member"]], r)
                  for r in sorted(chk, key=lambda r: r["member"])}
    return dict(members=kc, rows=rows, divergence=divergence,
                rhs_ref=float(np.mean([r["stats"]["rhs_evaluations"] for r in chk_ref])),
                rhs_check=float(np.mean([r["stats"]["rhs_evaluations"] for r in chk])),
                solve_check=float(np.mean([r["stats"]["solve_time"] for r in chk])))


def git_state():
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=here,
                              capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=here, capture_output=True, text=True).stdout.strip()
        return head + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


# --------------------------------------------------------------------------- main

def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--t-end", type=float, default=0.8, help="simulated time, s (0.8)")
    ap.add_argument("--k-ref", type=int, default=12, help="reference members (12)")
    ap.add_argument("--k", type=int, default=8, help="members per candidate (8)")
    ap.add_argument("--k-check", type=int, default=2,
                    help="members of the reference-rtol check (2; 0 skips it)")
    ap.add_argument("--rtol-ref", type=float, default=1e-10)
    ap.add_argument("--rtol-check", type=float, default=1e-11)
    ap.add_argument("--rtol", type=float, default=1e-6, help="rtol of the full grid (1e-6)")
    ap.add_argument("--extra-rtols", type=float, nargs="*", default=[1e-5, 1e-7])
    ap.add_argument("--n-best", type=int, default=3,
                    help="cheapest passing grid candidates rerun at --extra-rtols (3)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--quick", action="store_true",
                    help="smoke test: t_end 0.1 s, 3 reference members, 2 per candidate, "
                         "1 best; writes *_quick files")
    ap.add_argument("--json", default=None, help="raw results (/tmp/convergence_results.json)")
    ap.add_argument("--md", default=None, help="tables (/tmp/convergence_table.md)")
    args = ap.parse_args()
    if args.quick:
        args.t_end, args.k_ref, args.k, args.n_best = 0.1, 3, 2, 1
        args.k_check = min(args.k_check, 2)
    suffix = "_quick" if args.quick else ""
    args.json = args.json or f"/tmp/convergence{suffix}_results.json"
    args.md = args.md or f"/tmp/convergence{suffix}_table.md"
    if args.k_ref < 2 or args.k < 2:
        ap.error("ensembles need at least 2 members (sample standard deviations)")
    if args.k_check > args.k_ref:
        ap.error("--k-check compares reference members 1..K_CHECK: it cannot exceed --k-ref")

    import numba

    import rattle

    meta = dict(date=time.strftime("%Y-%m-%d %H:%M"), t_end=args.t_end, k_ref=args.k_ref,
                k=args.k, k_check=args.k_check, rtol_ref=args.rtol_ref,
                rtol_check=args.rtol_check, rtol=args.rtol, extra_rtols=args.extra_rtols,
                n_best=args.n_best, workers=args.workers, rattle=rattle.__version__,
                numba=numba.__version__, python=platform.python_version(), git=git_state(),
                perturb=f"{PERTURB_PATH} = k * {PERTURB_STEP:g} rad", z_limit=Z_LIMIT)
    print(f"convergence study: t_end {args.t_end:g} s, K_ref {args.k_ref}, K {args.k}, "
          f"{args.workers} workers, git {meta['git']}", flush=True)
    check_perturbation_path()
    warm_up(args.t_end)

    def ensemble(group, settings, k, keep_events=False):
        return [dict(group=group, member=m, t_end=args.t_end, settings=settings,
                     keep_events=keep_events) for m in range(1, k + 1)]

    ref_settings = dict(CONSERVATIVE, rtol=args.rtol_ref)
    tasks = []
    if args.k_check:
        tasks += ensemble("check", dict(CONSERVATIVE, rtol=args.rtol_check), args.k_check,
                          keep_events=True)
    # reference members 1..k_check keep their events for the divergence check
    tasks += [dict(t, keep_events=t["member"] <= args.k_check)
              for t in ensemble("reference", ref_settings, args.k_ref)]
    grid = [dict(speed_error=se, ledger_error=le, beta=b, cap=c, rtol=args.rtol)
            for se, le, b, c in itertools.product(("relative", "absolute"),
                                                  ("excluded", "in_norm"), (0.0, 0.04),
                                                  (0.2, 0.0))]
    for s in grid:
        tasks += ensemble(label(s), s, args.k)
    n_extra = args.n_best * len(args.extra_rtols) * args.k
    total = len(tasks) + n_extra
    ctx = mp.get_context("spawn")
    t_start = time.perf_counter()
    with ctx.Pool(args.workers) as pool:
        records = run_batch(pool, tasks, 0, total)
        ref = sorted((r for r in records if r["group"] == "reference"), key=lambda r: r["member"])
        bad = [r for r in ref if not r["ok"]]
        if bad:
            raise SystemExit(f"reference runs failed: {bad[0]['error']}")
        by_group = {}
        for r in records:
            by_group.setdefault(r["group"], []).append(r)
        cands = [summarise(label(s), by_group[label(s)], ref, args.k) for s in grid]
        passing = sorted((c for c in cands if c["passed"]), key=lambda c: c["rhs"])
        chosen = passing[:args.n_best]
        if len(chosen) < args.n_best:  # too few passed: fill with the cheapest others
            others = sorted((c for c in cands if not c["passed"] and c["rhs"]),
                            key=lambda c: c["rhs"])
            chosen += others[:args.n_best - len(chosen)]
        extra = []
        for c in chosen:
            for rt in args.extra_rtols:
                s = dict(c["settings"], rtol=rt)
                extra += ensemble(label(s), s, args.k)
        print(f"grid done; rerunning at rtol {args.extra_rtols}: "
              + "; ".join(label(c["settings"]) for c in chosen), flush=True)
        more = run_batch(pool, extra, len(records), total)
    records += more
    for r in more:
        by_group.setdefault(r["group"], []).append(r)
    seen = {c["group"] for c in cands}
    for r in more:
        if r["group"] not in seen:
            seen.add(r["group"])
            cands.append(summarise(r["group"], by_group[r["group"]], ref, args.k))
    ref_sum = summarise("reference", ref, ref, args.k_ref)
    check = None
    if args.k_check:
        ref_sd = {f"{p}.{m}": mean_sd(values(ref, p, m))[1] for p in RATTLING for m in METRICS}
        chk = sorted(by_group["check"], key=lambda r: r["member"])
        if all(r["ok"] for r in chk):
            check = convergence_check(ref, [r for r in ref if r["member"] <= args.k_check],
                                      chk, ref_sd)
        else:
            print("rtol check runs failed: " + "; ".join(r["error"] for r in chk if not r["ok"]))
    grid_runs = [r for s in grid for r in by_group[label(s)]]
    pooled = pooled_effects(ref, grid_runs)
    meta["wall_time"] = time.perf_counter() - t_start
    with open(args.json, "w") as f:
        json.dump(dict(meta=meta, runs=records, candidates=cands, reference=ref_sum,
                       check=check, pooled=pooled), f, indent=1)
    text = markdown(meta, ref, ref_sum, check, cands, args.rtol_ref, args.rtol_check, pooled)
    with open(args.md, "w") as f:
        f.write(text)
    print("\n" + text)
    print(f"{len(records)} runs in {meta['wall_time']:.0f} s; wrote {args.json} and {args.md}")


if __name__ == "__main__":
    sys.exit(main())
