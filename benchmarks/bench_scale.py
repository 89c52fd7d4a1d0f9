"""rattle at any size: a generated driveline from a few to thousands of degrees of freedom.

For each size (``--sections N``: 2 N + 2 DOF, N rattling idle gears; the model of
``tests/system/scale_model.py``) a fresh process runs ``rattle.simulate`` to a file with an
empty numba cache (the cold compile), then a second one with the cache (the warm run), and
reports: cold compile (s) and the cold run's wall time (s, from the import of rattle on),
ns per rhs evaluation (solve / rhs evaluations), steps, solve and
write time (s; the writer works beside the solver), file size (MB), samples x series, the
peak resident memory of the warm run (MB, ``ru_maxrss``) against the bytes recorded, and
whether ``xarray.open_datatree`` opens the file (with the time it takes).

    python benchmarks/bench_scale.py --sections 2 8 32 128 512 1024 [--t-end 0.02]
        [--no-cold] [--no-xarray] [--irregular]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

CHILD = r"""
import json, resource, sys, time
t0 = time.perf_counter()
import rattle
sys.path.insert(0, {tests!r})
from scale_model import scale_model
path, out, sections, t_end = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
open(path, "w").write(scale_model(sections, t_end=t_end, irregular=sys.argv[5] == "1"))
model = rattle.load_model(path)
res = rattle.simulate(model, out=out, keep=False)
st = res.stats
print(json.dumps({{"dofs": res.layout.ndof, "states": res.layout.n_states,
    "signals": len(res.signals) if res.signals else None,
    "steps": st["steps"], "rhs": st["rhs_evaluations"], "solve": st["solve_time"],
    "write": st.get("write_time", 0.0), "compile": st["compile_time"],
    "cache": st["cache"], "wall": time.perf_counter() - t0,
    "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}}))
"""


def child(sections, t_end, folder, cache, irregular=False):
    """One run in a fresh process; ``cache``: numba's cache folder (None: the user's)."""
    env = dict(os.environ)
    if cache is not None:
        env.update(RATTLE_CACHE_DIR=str(cache), NUMBA_CACHE_DIR=str(cache))
    code = CHILD.format(tests=str(HERE.parent / "tests" / "system"))
    out = Path(folder) / f"chain{sections}.h5"
    proc = subprocess.run([sys.executable, "-c", code, str(Path(folder) / "m.yaml"), str(out),
                           str(sections), str(t_end), "1" if irregular else "0"], env=env, capture_output=True,
                          text=True)
    if proc.returncode != 0:
        raise SystemExit(f"{sections} sections: {proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1]), out


def file_facts(out):
    import h5py

    with h5py.File(out, "r") as f:
        n = f["time"].shape[0]
        series = 0

        def count(name, obj):
            nonlocal series
            if isinstance(obj, h5py.Dataset) and obj.shape == (n,) and name != "time":
                series += 1
        for g in ("signals", "states"):
            f[g].visititems(count)
    return n, series, out.stat().st_size / 1e6


def open_tree(out):
    import xarray as xr

    t0 = time.perf_counter()
    with xr.open_datatree(out, engine="netcdf4") as dt:
        nodes = sum(1 for _ in dt.subtree)
    return time.perf_counter() - t0, nodes


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sections", type=int, nargs="+", default=[2, 8, 32, 128, 512, 1024])
    ap.add_argument("--t-end", type=float, default=0.02, help="simulated time (s)")
    ap.add_argument("--no-cold", action="store_true",
                    help="no empty cache: the user's numba cache, the cold compile not shown")
    ap.add_argument("--no-xarray", action="store_true", help="skip open_datatree")
    ap.add_argument("--irregular", action="store_true",
                    help="drags of alternating table lengths: called from the index table")
    args = ap.parse_args(argv)
    head = (f"{'DOF':>6} {'cold s':>7} {'wall s':>7} {'ns/rhs':>8} {'steps':>7} {'solve s':>8} "
            f"{'write s':>8} {'MB':>7} {'samples x series':>18} {'rss MB':>7} "
            f"{'data MB':>8} {'xarray s':>8}")
    print(head)
    for n in args.sections:
        with tempfile.TemporaryDirectory() as tmp:
            # an empty cache for the cold compile; without it, the user's (compiled once)
            cache = None if args.no_cold else Path(tmp) / "cache"
            first, _ = child(n, args.t_end, tmp, cache, args.irregular)
            cold = None if args.no_cold else first["compile"]
            warm, out = child(n, args.t_end, tmp, cache, args.irregular)
            samples, series, mb = file_facts(out)
            xs = "-" if args.no_xarray else f"{open_tree(out)[0]:8.2f}"
            ns = 1e9 * warm["solve"] / max(warm["rhs"], 1)
            data_mb = samples * (series + 1) * 8 / 1e6
            print(f"{warm['dofs']:>6} {cold if cold is not None else float('nan'):7.2f} "
                  f"{first['wall']:7.2f} "
                  f"{ns:8.0f} {warm['steps']:7d} {warm['solve']:8.3f} {warm['write']:8.3f} "
                  f"{mb:7.2f} {f'{samples} x {series}':>18} {warm['rss_mb']:7.0f} "
                  f"{data_mb:8.1f} {xs:>8}", flush=True)


if __name__ == "__main__":
    main()
