"""Warm ``rattle run`` of a shipped model: the whole process against the solve.

For each ``rattle`` executable given (default: the one on PATH), ``--repeat`` warm runs of
the built-in ``--model`` (default: the reference) in a scratch folder, the executables alternated run by run
(the shared machine's speed drifts by up to 1.5x within a minute). For each run the
overhead is the process's wall time less the solve time it prints; the figures are
medians, and with two or more executables the median of the differences within a round
(run after run, so at one speed of the machine).

Compare two versions by installing each in its own venv (``pip install .``) and giving
both: ``python benchmarks/bench_warm.py --repeat 25 old/bin/rattle new/bin/rattle``.
"""
import argparse
import re
import shutil
import statistics
import subprocess
import tempfile
import time


def warm_run(exe, folder, model="reference"):
    """(wall, solve) seconds of one ``rattle run`` of a shipped model."""
    t0 = time.perf_counter()
    out = subprocess.run([exe, "run", model, "-o", "r.h5"], cwd=folder, capture_output=True,
                         text=True)
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise SystemExit(f"{exe} failed:\n{out.stdout}{out.stderr}")
    return wall, float(re.search(r"solve ([\d.]+) s", out.stdout).group(1))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("rattle", nargs="*", help="rattle executables (default: on PATH)")
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--model", default="reference", help="a shipped model (rattle models)")
    args = ap.parse_args()
    exes = args.rattle or [shutil.which("rattle")]
    runs = {exe: [] for exe in exes}
    with tempfile.TemporaryDirectory() as folder:
        for exe in exes:
            warm_run(exe, folder, args.model)  # compiles or loads: later runs are warm
        for _ in range(args.repeat):
            for exe in exes:
                runs[exe].append(warm_run(exe, folder, args.model))
    for exe, rr in runs.items():
        over = [w - s for w, s in rr]
        print(f"{exe}: overhead (wall - solve) median {statistics.median(over):.3f} s, "
              f"best {min(over):.3f} s; wall median {statistics.median(w for w, _ in rr):.3f} "
              f"s, solve median {statistics.median(s for _, s in rr):.3f} s")
    for exe in exes[1:]:
        diff = [(a[0] - a[1]) - (b[0] - b[1]) for a, b in zip(runs[exes[0]], runs[exe])]
        print(f"overhead of {exes[0]} less that of {exe}, median within a round: "
              f"{statistics.median(diff):+.3f} s")


if __name__ == "__main__":
    main()
