"""core/jit.py: a cache load without numba's target refresh, and a miss that still compiles.

Each case runs in a fresh interpreter with its own numba cache: the refresh under test
happens once per process, so only a new process shows whether it was skipped.
"""
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

DEMO = Path(__file__).parents[2] / "models" / "demo.yaml"

KERNEL = textwrap.dedent("""
    import math

    from numba import njit

    @njit(cache=True)
    def total(x):
        s = 0.0
        for v in x:
            s += math.tanh(v)  # numba's lowering registries are needed to compile it
        return s
""")

SCRIPT = textwrap.dedent("""
    import json, sys
    import numpy as np
    sys.path.insert(0, sys.argv[1])
    from numba import float64
    from rattle.core.jit import compile_cached
    import lean_kernel
    compile_cached(lean_kernel.total, (float64[::1],))
    stats = lean_kernel.total.stats
    print(json.dumps({
        "hits": sum(stats.cache_hits.values()),
        "misses": sum(stats.cache_misses.values()),
        "value": lean_kernel.total(np.linspace(0.0, 2.0, 7)),
        # imported by numba's refresh alone (random numbers, datetimes)
        "registries_loaded": any(m in sys.modules for m in
                                 ("numba.np.random.legacy", "numba.np.npdatetime")),
    }))
""")


def _run(folder, cache):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(folder)], env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_miss_compiles_and_hit_loads_without_the_refresh(tmp_path):
    (tmp_path / "lean_kernel.py").write_text(KERNEL)
    expected = float(np.sum(np.tanh(np.linspace(0.0, 2.0, 7))))

    cold = _run(tmp_path, tmp_path / "cache")
    assert (cold["hits"], cold["misses"]) == (0, 1)
    assert abs(cold["value"] - expected) < 1e-12

    warm = _run(tmp_path, tmp_path / "cache")
    assert (warm["hits"], warm["misses"]) == (1, 0)
    assert warm["value"] == cold["value"]
    assert not warm["registries_loaded"], (
        "a cache hit loaded numba's lowering registries: compile_cached no longer skips "
        "the target refresh with this numba (0.15-0.2 s of every warm run)")


RUN = textwrap.dedent("""
    import json, sys
    from rattle.core.model import load_model
    from rattle.core.run import simulate
    res = simulate(load_model(sys.argv[1]), t_end=0.05)
    print(json.dumps({
        "cache": res.stats["cache"],
        "final": [float(res.states[name][-1]) for name in sorted(res.states)],
        "registries_loaded": any(m in sys.modules for m in
                                 ("numba.np.random.legacy", "numba.np.npdatetime")),
    }))
""")


def test_a_warm_run_loads_lean_and_gives_the_same_numbers():
    """The demo (clearances, drag, damper): a fresh process that loads the system and the
    loop without the refresh ends bit-for-bit where this process (refreshed) ends."""
    from rattle.core.model import load_model
    from rattle.core.run import simulate

    res = simulate(load_model(DEMO), t_end=0.05)  # compiles or loads: the cache is warm
    here = [float(res.states[name][-1]) for name in sorted(res.states)]

    out = subprocess.run([sys.executable, "-c", RUN, str(DEMO)], capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    there = json.loads(out.stdout.strip().splitlines()[-1])
    assert there["cache"] == "hit"
    assert not there["registries_loaded"]
    assert there["final"] == here
