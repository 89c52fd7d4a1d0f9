"""A new system compiles on two cores: the helper's kernels reach this process's rhs through
numba's cache (core/cocompile.py)."""
import os
import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent("""
    from rattle.core import cocompile
    from rattle.core.codegen import compile_system
    from rattle.core.model import load_model
    from rattle.core.run import prepare
    from rattle.models import builtin

    lay, mod = prepare(load_model(builtin("demo")))
    print("marker", cocompile.done_marker(mod).exists())
    compile_system(mod)
    for i, name in enumerate(cocompile.kernel_names(mod)):
        k = getattr(mod, name)
        print(name, i % 2, sum(k.stats.cache_hits.values()), sum(k.stats.cache_misses.values()))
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


def test_the_helper_compiles_every_other_kernel(tmp_path):
    before, after, kernels = _run(tmp_path)
    assert not before and after  # a new system, marked as compiled afterwards
    assert len(kernels) >= 2
    for half, hits, misses in kernels:
        if half == 1:  # the helper's: loaded from the cache here (or not at all: a
            assert misses == 0  # clearance kernel when the helper's clearances are ready)
        else:  # this process's
            assert misses == 1
    # a second run starts no helper and compiles nothing (the rhs comes whole from the cache)
    before, after, kernels = _run(tmp_path)
    assert before and after
    assert all(misses == 0 for _, _, misses in kernels)
