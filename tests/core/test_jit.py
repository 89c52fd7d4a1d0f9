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
    import ctypes
    import math

    from numba import float64, njit
    from numba.core.types import WrapperAddressProtocol

    @njit(cache=True)
    def total(x):
        s = 0.0
        for v in x:
            s += math.tanh(v)  # numba's lowering registries are needed to compile it
        return s

    @njit(cache=True)
    def apply(f, x):
        return f(x)

    _TWICE = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_double)(lambda x: 2.0 * x)


    class Twice(WrapperAddressProtocol):  # a C function pointer handed in from Python
        def __wrapper_address__(self):
            return ctypes.cast(_TWICE, ctypes.c_void_p).value

        def signature(self):
            return float64(float64)
""")

SCRIPT = textwrap.dedent("""
    import json, sys
    import numpy as np
    sys.path.insert(0, sys.argv[1])
    from numba import float64, types
    from rattle.core.jit import compile_cached
    import lean_kernel
    compile_cached(lean_kernel.total, (float64[::1],))
    compile_cached(lean_kernel.apply, (types.FunctionType(float64(float64)), float64))
    twice = lean_kernel.apply(lean_kernel.Twice(), 3.0)
    stats = lean_kernel.total.stats
    print(json.dumps({
        "hits": sum(stats.cache_hits.values()),
        "misses": sum(stats.cache_misses.values()),
        "value": lean_kernel.total(np.linspace(0.0, 2.0, 7)),
        "twice": twice,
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
    assert (cold["hits"], cold["misses"]) == (0, 1)  # of total
    assert abs(cold["value"] - expected) < 1e-12

    warm = _run(tmp_path, tmp_path / "cache")
    assert (warm["hits"], warm["misses"]) == (1, 0)
    assert warm["value"] == cold["value"]
    assert cold["twice"] == warm["twice"] == 6.0
    assert not warm["registries_loaded"], (
        "a cache hit loaded numba's lowering registries: compile_cached no longer skips "
        "the target refresh with this numba (0.15-0.2 s of every warm run)")


RUN = textwrap.dedent("""
    import json, sys
    if sys.argv[2] == "refreshed":  # numba's own state before a load: every registry
        from numba.core.registry import cpu_target
        cpu_target.target_context.refresh()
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


def _run_demo(how):
    out = subprocess.run([sys.executable, "-c", RUN, str(DEMO), how], capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_warm_run_loads_lean_and_gives_the_same_numbers():
    """The demo (clearances, drag, damper): a fresh process that loads the system and the
    loop without the refresh ends bit-for-bit where one refreshed beforehand ends."""
    from rattle.core.model import load_model
    from rattle.core.run import simulate

    simulate(load_model(DEMO), t_end=0.05)  # compiles or loads: the cache is warm
    refreshed = _run_demo("refreshed")
    lean = _run_demo("lean")
    assert refreshed["cache"] == lean["cache"] == "hit"
    assert refreshed["registries_loaded"] and not lean["registries_loaded"]
    assert lean["final"] == refreshed["final"]


def test_anything_but_numbas_disk_cache_keeps_numbas_own_load():
    from numba import njit
    from numba.core.caching import NullCache

    from rattle.core.jit import _lean_load_applies

    assert _lean_load_applies(_disk_cached()._cache)
    assert not _lean_load_applies(njit(lambda x: x)._cache)  # no cache=True
    assert isinstance(njit(lambda x: x)._cache, NullCache)
    assert not _lean_load_applies(None)

    class OtherCache(type(_disk_cached()._cache)):
        def load_overload(self, sig, target_context):  # a subclass's own load
            return None

    assert not _lean_load_applies(OtherCache.__new__(OtherCache))


def _disk_cached():
    from rattle.blocks.mesh import dead_zone
    from rattle.core.jit import materialize

    return materialize(dead_zone)


def test_entry_point_is_the_compiled_overload_for_those_types_else_the_dispatcher():
    """entry_point skips numba's dispatch only for arguments of a compiled signature: the
    same result as the dispatcher; other types get the dispatcher (which then types them)."""
    from numba import njit

    from rattle.core.jit import entry_point

    @njit
    def scaled(x, a):
        return a * x.sum()

    x = np.arange(4.0)
    assert scaled(x, 2.0) == 12.0  # compiles (float64[::1], float64)
    fast = entry_point(scaled, (x, 2.0))
    assert fast is not scaled and fast(x, 3.0) == scaled(x, 3.0) == 18.0
    assert entry_point(scaled, (np.arange(4), 2.0)) is scaled  # int64 array: not compiled
    assert entry_point(scaled, (x[::2], 2.0)) is scaled  # a strided view: another layout
