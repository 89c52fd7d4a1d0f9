"""Benchmark of the reference launch (the built-in model, 1st-gear WOT launch).

Measures, in fresh processes:
- a cold ``rattle run`` (empty rattle and numba caches: everything compiles),
- warm ``rattle run``s (same topology, cached machine code), median of ``--repeat``;
and reports the solve time, the compile/cache phase, steps and rhs evaluations.

Run: ``python benchmarks/bench_reference.py [--repeat 3] [--t-end 1.6]``
"""
import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time


def run_cli(args, env):
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "rattle", "run", *args], env=env,
                         capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise SystemExit(out.stdout + out.stderr)
    text = out.stdout
    solve = float(re.search(r"solve ([\d.]+) s", text).group(1))
    comp = float(re.search(r"compile/cache ([\d.]+) s", text).group(1))
    steps = int(re.search(r"(\d+) steps", text).group(1))
    rhs = int(re.search(r"(\d+) rhs evaluations", text).group(1))
    return dict(wall=wall, solve=solve, compile=comp, steps=steps, rhs=rhs)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--t-end", default="1.6")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, RATTLE_CACHE_DIR=os.path.join(tmp, "rattle"),
                   NUMBA_CACHE_DIR=os.path.join(tmp, "numba"))
        cli = ["-o", os.path.join(tmp, "ref.h5"), "--t-end", args.t_end]
        cold = run_cli(cli, env)
        print(f"cold  run: wall {cold['wall']:.1f} s (compile {cold['compile']:.1f} s, "
              f"solve {cold['solve']:.2f} s), {cold['steps']} steps, {cold['rhs']} rhs")
        warm = [run_cli(cli, env) for _ in range(args.repeat)]
        med = {k: statistics.median(w[k] for w in warm) for k in warm[0]}
        print(f"warm runs (median of {args.repeat}): wall {med['wall']:.2f} s, cache phase "
              f"{med['compile']:.2f} s, solve {med['solve']:.2f} s "
              f"({med['solve'] / med['rhs'] * 1e6:.2f} us per rhs evaluation incl. the loop)")


if __name__ == "__main__":
    main()
