"""A new system compiles on two cores: the helper's kernels reach this process's rhs through
numba's cache (core/cocompile.py)."""
import os
import subprocess
import sys
import textwrap

from numba import njit

from rattle.core import cocompile

SCRIPT = textwrap.dedent("""
    from rattle.core import cocompile
    from rattle.core.codegen import compile_system
    from rattle.core.model import load_model
    from rattle.core.run import prepare
    from rattle.models import builtin

    cocompile.cpus = lambda: 2  # a core for the helper, also on a 1-core machine
    lay, mod = prepare(load_model(builtin("demo")))
    print("marker", cocompile.done_marker(mod).exists())
    mine, theirs = cocompile.split(mod)
    compile_system(mod)
    for name in cocompile.kernel_names(mod):
        k = getattr(mod, name)
        print(name, int(name in theirs), sum(k.stats.cache_hits.values()),
              sum(k.stats.cache_misses.values()))
    print("marker", cocompile.done_marker(mod).exists())
""")


def _run(tmp_path):
    env = dict(os.environ, RATTLE_CACHE_DIR=str(tmp_path / "rattle"),
               NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    env.pop("RATTLE_NO_BACKGROUND_COMPILE", None)
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    lines = [ln.split() for ln in out.stdout.splitlines()]
    return lines[0][1] == "True", lines[-1][1] == "True", [
        (int(half), int(hits), int(misses)) for _, half, hits, misses in lines[1:-1]]


def test_the_helper_compiles_its_share_of_the_kernels(tmp_path):
    before, after, kernels = _run(tmp_path)
    assert not before and after  # a new system, marked as compiled afterwards
    assert {half for half, _, _ in kernels} == {0, 1}  # both processes had kernels
    for half, hits, misses in kernels:
        if half == 1:  # the helper's: loaded from the cache here (or not at all: a
            assert misses == 0  # clearance function, once the helper's clearances are in)
        else:  # this process's
            assert misses == 1
    assert not list((tmp_path / "rattle").rglob("*.kernels"))  # no marker left behind
    # a second run starts no helper and compiles nothing (the rhs comes whole from the cache)
    before, after, kernels = _run(tmp_path)
    assert before and after
    assert all(misses == 0 for _, _, misses in kernels)


def _helper_a(x):
    return x + 1.0


def _helper_b(x):
    return 2.0 * x


class _Module:
    """A stand-in for a system module: kernels _k0.._k3 calling jit helpers."""


def test_kernels_that_share_a_helper_go_to_one_process():
    a, b = njit(_helper_a), njit(_helper_b)
    g = {"a": a, "b": b}

    def make(src, name):
        exec(src, g)
        return njit(g[name])

    mod = _Module()
    mod._k0 = make("def k0(t, th, om, ports, p, x, dx, u, y, tau, e):\n    y[0] = a(t)", "k0")
    mod._k1 = make("def k1(t, th, om, ports, p, x, dx, u, y, tau, e):\n    y[0] = b(t)", "k1")
    mod._k2 = make("def k2(t, th, om, ports, p, x, dx, u, y, tau, e):\n    y[0] = a(b(t))",
                   "k2")
    mod._k3 = make("def k3(th, om, ports, p):\n    return 0.0, 0.0, 1.0", "k3")
    mine, theirs = cocompile.split(mod)
    # k2 calls a and b: k0, k1 and k2 are one group; the clearance function k3 is the helper's
    assert sorted(mine + theirs) == ["_k0", "_k1", "_k2", "_k3"]
    assert {"_k0", "_k1", "_k2"} <= set(mine) or {"_k0", "_k1", "_k2"} <= set(theirs)
    assert "_k3" in theirs


def test_a_kernel_with_its_own_signature_is_left_to_the_rhs():
    """A plugin kernel compiled eagerly with an explicit signature cannot be compiled again
    with the rhs's: compile_kernels skips it instead of failing the run."""
    k = njit("void(float64, float64[:], float64[:], int64[:], float64[:], float64[:], "
             "float64[:], float64[:], float64[:], float64[:], float64[:])")(
        lambda t, th, om, ports, p, x, dx, u, y, tau, e: None)
    mod = _Module()
    mod._k0 = k
    cocompile.compile_kernels(mod, ["_k0"])  # does not raise
    assert len(k.signatures) == 1


def test_a_new_system_of_compiled_kernels_starts_no_helper(tmp_path, monkeypatch):
    """The ledger of compiled kernels: once a system's kernels are marked, another system
    made of them has nothing for a helper."""
    monkeypatch.setenv("RATTLE_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("RATTLE_NO_BACKGROUND_COMPILE", raising=False)
    (tmp_path / "systems").mkdir()
    a, b = njit(_helper_a), njit(_helper_b)
    mod = _Module()
    mod.__file__ = str(tmp_path / "systems" / "sys_x.py")
    mod._k0, mod._k1 = a, b
    assert cocompile.uncompiled(mod) == ["_k0", "_k1"]
    cocompile.mark_compiled(mod)
    assert cocompile.uncompiled(mod) == [] and cocompile.done_marker(mod).exists()
    other = _Module()
    other.__file__ = str(tmp_path / "systems" / "sys_y.py")  # a new system, same kernels
    other._k0, other._k1 = b, a
    monkeypatch.setattr(cocompile, "cpus", lambda: 2)  # a core for a helper, were it needed
    helper, mine = cocompile.start(other)
    assert helper is None and mine == ["_k0", "_k1"]


def test_no_helper_without_a_core_of_its_own(tmp_path, monkeypatch):
    """A new system gets a helper only where a core is left beside this process and the
    other compiles (``busy``: the loop's, on a machine's first run)."""
    monkeypatch.setenv("RATTLE_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("RATTLE_NO_BACKGROUND_COMPILE", raising=False)
    (tmp_path / "systems").mkdir()
    mod = _Module()
    mod.__file__ = str(tmp_path / "systems" / "sys_z.py")
    mod._k0, mod._k1 = njit(_helper_a), njit(_helper_b)
    started = []
    monkeypatch.setattr(cocompile.subprocess, "Popen", lambda *a, **k: started.append(a))
    monkeypatch.setattr(cocompile, "cpus", lambda: 2)
    assert cocompile.start(mod, busy=1) == (None, ["_k0", "_k1"])
    monkeypatch.setattr(cocompile, "cpus", lambda: 1)
    assert cocompile.start(mod) == (None, ["_k0", "_k1"])
    assert not started
    monkeypatch.setattr(cocompile, "cpus", lambda: 3)
    helper, mine = cocompile.start(mod, busy=1)
    assert helper is not None and len(started) == 1 and len(mine) == 1
