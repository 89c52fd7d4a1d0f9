"""Cold compile of the reference model: a first ``rattle run`` with empty caches.

For each ``rattle`` executable given (default: the one on PATH), ``--repeat`` runs of the
built-in reference model, each with empty rattle and numba caches of its own, the
executables alternated run by run (the shared machine's speed drifts by up to 1.5x within
a minute). It reports the compile/cache phase the run prints, the process's wall time and
its CPU time (user + system, the process and its helpers), as medians, and with two or
more executables the median of the differences within a round.

``--loop-cached``: the integration loop is compiled beforehand, so that the run compiles
only the model's system (a new model on a machine that has run rattle before).

Compare two versions by installing each in its own venv (``pip install .``) and giving
both: ``python benchmarks/bench_cold.py --repeat 7 old/bin/rattle new/bin/rattle``.
"""
import argparse
import os
from pathlib import Path
import re
import resource
import shutil
import statistics
import subprocess
import tempfile
import time


def _children_cpu():
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def cold_run(exe, loop_cached):
    """(compile, wall, cpu) seconds of one ``rattle run`` of the reference model with
    empty caches (but the loop's, with ``loop_cached``)."""
    with tempfile.TemporaryDirectory() as folder:
        env = dict(os.environ, RATTLE_CACHE_DIR=os.path.join(folder, "rattle"),
                   NUMBA_CACHE_DIR=os.path.join(folder, "numba"))
        if loop_cached:
            python = Path(exe).with_name("python")
            subprocess.run([str(python), "-c",
                            "from rattle.core import loops; loops.load('dopri5')"],
                           env=env, check=True)
        cpu0 = _children_cpu()
        t0 = time.perf_counter()
        out = subprocess.run([exe, "run", "-o", "r.h5"], cwd=folder, env=env,
                             capture_output=True, text=True)
        wall = time.perf_counter() - t0
        cpu = _children_cpu() - cpu0
    if out.returncode != 0:
        raise SystemExit(f"{exe} failed:\n{out.stdout}{out.stderr}")
    found = re.search(r"compile/cache ([\d.]+) s \((\w+)\)", out.stdout)
    if found is None:
        raise SystemExit(f"{exe}: no compile time in its output:\n{out.stdout}")
    if found.group(2) != "miss":
        raise SystemExit(f"{exe}: the run found a cache ({found.group(2)})")
    return float(found.group(1)), wall, cpu


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("rattle", nargs="*", help="rattle executables (default: on PATH)")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--loop-cached", action="store_true",
                    help="compile the loop first: time the system's compile alone")
    args = ap.parse_args()
    exes = args.rattle or [shutil.which("rattle")]
    if None in exes:
        raise SystemExit("no rattle on PATH: give the executables to compare")
    runs = {exe: [] for exe in exes}
    for _ in range(args.repeat):
        for exe in exes:
            runs[exe].append(cold_run(exe, args.loop_cached))
    for exe, rr in runs.items():
        comp = [c for c, _, _ in rr]
        print(f"{exe}: compile median {statistics.median(comp):.2f} s (best {min(comp):.2f}, "
              f"worst {max(comp):.2f}); wall median {statistics.median(w for _, w, _ in rr):.2f}"
              f" s; CPU median {statistics.median(c for _, _, c in rr):.1f} s")
    for exe in exes[1:]:
        diff = [a[0] - b[0] for a, b in zip(runs[exes[0]], runs[exe])]
        print(f"compile of {exes[0]} less that of {exe}, median within a round: "
              f"{statistics.median(diff):+.2f} s")


if __name__ == "__main__":
    main()
