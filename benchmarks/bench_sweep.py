"""Benchmark of ``rattle sweep`` (issue 5): study throughput with 1 and 2 workers, the per-run
overhead beyond the solve, and the memory of each worker process.

The study runs the demo driveline driven by the ``engine`` block (40 N m mean, 2nd and 4th
order firing harmonics), over a grid of rattle2 backlash and idle-gear inertia. The end
time is calibrated so that one solve takes about ``--solve`` seconds (0.4 s by default),
so that the fixed cost of a run does not dominate.

For each executor (dask LocalCluster and the process pool) and each worker count, it reports

- throughput: runs per minute between the first submission and the last row written
  (``Outcome.run_time``), and end to end (start of the workers and warm-up included);
- overhead per run: wall time of the run in the worker minus its solve time (loading the
  model, building the graph and layout, metrics), and the client's share: the time per run
  the workers were not busy running (scheduling, result transfer, the archive row);
- memory: resident set (VmRSS) of each worker process after its runs, and the client's.

A control first runs the same solve alone and two at once in two plain processes: on a
shared machine it tells how many cores were actually free, i.e. the best speed-up possible.

Target of issue 5: 2 workers give at least 1.8x the throughput of 1 (on this 2-core
machine, with nothing else running on it).

Each configuration is measured ``--repeat`` times (2) and the best kept: the machine is
shared, and another process computing during a measurement halves it.

Run: ``python benchmarks/bench_sweep.py [--runs 24] [--solve 0.4] [--executors dask,pool]
[--repeat 2]``
"""
import argparse
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from rattle.studies import sweep
from rattle.models import builtin

STUDY = """\
name: bench_sweep
model: bench_model.yaml
t_end: {t_end!r}
vary:
  rattle2.backlash: {{linspace: [0.06 mm, 0.12 mm], num: {n_b}}}
  idler.J: [5.0e-4 kg m^2, 8.0e-4 kg m^2]
metrics: [rattle2.*, final.*]
"""


def bench_model():
    """The demo model with the engine block instead of its 40 ms torque table."""
    text = builtin("demo").read_text().replace("name: demo", "name: bench_sweep", 1)
    start, end = text.index("  engine:"), text.index("  clutch:")
    engine = ("  engine: {type: engine, connect: {flange: flywheel}, torque: 40 N m, "
              "cylinders: 4, amplitudes: [60 N m, 20 N m]}\n")
    return text[:start] + engine + text[end:]


def calibrate(folder, target):
    """End time that makes one solve take about ``target`` seconds (compiles the model)."""
    from rattle.core.model import load_model
    from rattle.core.run import simulate

    model = load_model(folder / "bench_model.yaml")
    simulate(model, t_end=0.01)  # compile or load from the cache
    probe = 0.5
    solve = min(simulate(model, t_end=probe).stats["solve_time"] for _ in range(2))
    return round(probe * target / solve, 2), solve / probe


def _solve(path, t_end):
    from rattle.core.model import load_model
    from rattle.core.run import simulate

    return simulate(load_model(path), t_end=t_end).stats["solve_time"]


def control(folder, t_end, repeat=3):
    """Effective cores now: the same solve alone and two at once in two plain processes
    (no sweep machinery). 2.0 on an idle 2-core machine; less when others use the CPUs."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    path = folder / "bench_model.yaml"
    with ProcessPoolExecutor(2, mp_context=mp.get_context("spawn")) as ex:
        [f.result() for f in [ex.submit(_solve, path, 0.01) for _ in range(2)]]
        alone = min(ex.submit(_solve, path, t_end).result() for _ in range(repeat))
        pairs = [[f.result() for f in [ex.submit(_solve, path, t_end) for _ in range(2)]]
                 for _ in range(repeat)]
    together = min(max(p) for p in pairs)
    return alone, together, 2 * alone / together


def proc_rss(pid):
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None


def measure(folder, study_path, executor, workers):
    study = sweep.load_study(study_path)
    out = folder / f"bench_{executor}_{workers}.h5"
    for p in (out, Path(str(out) + ".part")):
        if p.exists():
            p.unlink()
    res = sweep.run_study(study, out, workers=workers, use_dask=executor == "dask")
    s = sweep.load_summary(out)
    ok = s["status"] == "ok"
    n = int(ok.sum())
    wall, solve = s["wall_time"][ok], s["solve_time"][ok]
    busy = float(np.sum(wall))
    rss = {}
    for pid, r in zip(s["worker"], s["worker_rss"]):
        rss[int(pid)] = max(rss.get(int(pid), 0), int(r))
    return {
        "executor": executor, "workers": workers, "runs": n,
        "failed": int((~ok).sum()),
        "per_min": 60.0 * n / res.run_time,
        "per_min_total": 60.0 * n / res.elapsed,
        "startup": res.elapsed - res.run_time,
        "solve": float(np.mean(solve)),
        "overhead": float(np.mean(wall - solve)),
        "client": max(0.0, (res.run_time * workers - busy) / n),
        "rss": [rss[k] / 2 ** 20 for k in sorted(rss)],
        "client_rss": proc_rss(os.getpid()) / 2 ** 20,
    }


def table(rows):
    head = (f"{'executor':<8} {'wrk':>3} {'runs':>4} {'runs/min':>9} {'(total)':>8} "
            f"{'start s':>7} {'solve s':>7} {'ovh/run':>8} {'client/run':>10} "
            f"{'worker RSS MiB':>16}")
    lines = [head, "-" * len(head)]
    for r in rows:
        rss = "/".join(f"{v:.0f}" for v in r["rss"])
        lines.append(
            f"{r['executor']:<8} {r['workers']:>3} {r['runs']:>4} {r['per_min']:>9.1f} "
            f"{r['per_min_total']:>8.1f} {r['startup']:>7.1f} {r['solve']:>7.3f} "
            f"{1e3 * r['overhead']:>6.0f}ms {1e3 * r['client']:>8.0f}ms {rss:>16}")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=24, help="runs per measurement (even)")
    ap.add_argument("--solve", type=float, default=0.4, help="target solve time per run, s")
    ap.add_argument("--executors", default="dask,pool")
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--repeat", type=int, default=2,
                    help="measurements per configuration; the best is kept (noisy machines)")
    a = ap.parse_args()
    executors = [e for e in a.executors.split(",") if e]
    if "dask" in executors and not sweep.have_dask():
        print("dask.distributed not installed: process pool only", file=sys.stderr)
        executors = [e for e in executors if e != "dask"]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "bench_model.yaml").write_text(bench_model())
        t_end, solve_rate = calibrate(folder, a.solve)
        study_path = folder / "bench_sweep.yaml"
        study_path.write_text(STUDY.format(t_end=t_end, n_b=max(1, a.runs // 2)))
        print(f"study: {2 * max(1, a.runs // 2)} runs of the demo driveline with an engine, "
              f"t_end {t_end} s (solve {solve_rate:.3f} s per simulated s, in process); "
              f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
        alone, together, cores = control(folder, t_end)
        print(f"control (plain processes, no sweep): one solve alone {alone:.3f} s, two at "
              f"once {together:.3f} s each -> {cores:.2f} effective cores now")
        rows = []
        for ex in executors:
            for w in [int(x) for x in a.workers.split(",")]:
                tries = []
                for _ in range(max(1, a.repeat)):
                    tries.append(measure(folder, study_path, ex, w))
                    print(f"  {ex} x{w}: {tries[-1]['per_min']:.1f} runs/min",
                          file=sys.stderr)
                rows.append(max(tries, key=lambda r: r["per_min"]))
        print(table(rows))
        print(f"client process RSS (numba, h5py, dask client): "
              f"{max(r['client_rss'] for r in rows):.0f} MiB")
        for ex in executors:
            r = {x["workers"]: x["per_min"] for x in rows if x["executor"] == ex}
            sv = {x["workers"]: x["solve"] for x in rows if x["executor"] == ex}
            if 1 in r and 2 in r:
                print(f"{ex}: 2 workers / 1 worker = {r[2] / r[1]:.2f}x (target >= 1.8x; "
                      f"the machine offered {cores:.2f} effective cores in the control; "
                      f"solve time per run with 2 workers / with 1: {sv[2] / sv[1]:.2f}, "
                      f"above 1 where the CPUs were shared with other work)")
        print(f"load average after: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
