"""The compiled code: no reference counting in the rhs or the step, one system for all gears.

numba's reference counts (NRT_incref / NRT_decref, atomic operations on every array a call
passes) were most of the cost of the kernel calls; the rhs, the kernels and the loop are
compiled without them. The LLVM IR is inspected in a fresh process with empty caches (numba
gives no IR for code loaded from its cache).
"""
import os
import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent("""
    import re
    from numba import njit
    from rattle.core.model import load_model
    from rattle.core.run import compile_model, prepare
    from rattle.models import builtin

    lay, mod = prepare(load_model(builtin("reference")))
    loop, _, _ = compile_model(mod, "dopri5", lay.ndof)
    # the step and the check of the contacts are inlined into advance; the sub-step to an
    # entry (another inlined step) and the location of crossings are out of line
    for name, f in [("rhs", mod.rhs), ("clearances", mod.clearances),
                    ("advance", loop.advance), ("impact_velocity", loop._impact_velocity),
                    ("crossings", loop._crossings)]:
        ir = f.inspect_llvm(f.signatures[0])
        print(name, len(ir), ir.count("NRT_incref"), ir.count("NRT_decref"),
              "lugre_tire_kernel" in ir or "clutch_damper" in ir)

    # the detector itself: the same kind of function with reference counting has them
    @njit
    def counted(a, i):
        return a[i:i + 3].sum()

    counted(lay.p, 0)
    ir = counted.inspect_llvm(counted.signatures[0])
    print("control", len(ir), ir.count("NRT_incref"), ir.count("NRT_decref"), True)
""")


def test_no_reference_counting_in_the_rhs_and_the_step(tmp_path):
    env = dict(os.environ, RATTLE_CACHE_DIR=str(tmp_path / "rattle"),
               NUMBA_CACHE_DIR=str(tmp_path / "numba"), RATTLE_NO_BACKGROUND_COMPILE="1")
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    rows = {line.split()[0]: line.split()[1:] for line in out.stdout.splitlines()}
    assert set(rows) == {"rhs", "clearances", "advance", "impact_velocity", "crossings",
                         "control"}
    for name, (size, incref, decref, _) in rows.items():
        assert int(size) > 1000, name  # real IR, not the placeholder of cached code
        if name == "control":
            assert int(incref) + int(decref) > 0  # the check can fail
        else:
            assert (int(incref), int(decref)) == (0, 0), name
    # the kernels are linked into the rhs: the IR checked is theirs too
    assert rows["rhs"][3] == "True"


def test_all_gears_and_names_share_one_compiled_system():
    """Engaging another synchroniser, renaming a block or the model keeps the generated
    text (and so the compiled system); another block does not."""
    from rattle.core.codegen import generate_source
    from rattle.core.graph import build_graph
    from rattle.core.model import load_model
    from rattle.core.system import build_layout
    from rattle.models import builtin

    def digest(path, overrides=()):
        return generate_source(build_layout(build_graph(load_model(path, overrides=list(
            overrides)))))[1]

    ref = builtin("reference")
    gears = {digest(ref, [f"gear={g}"]) for g in (1, 2, 3, 4, 5)}
    assert len(gears) == 1
    text = open(ref).read()
    renamed = text.replace("name: reference", "name: another_car").replace(
        "mesh2", "second_gear_mesh")
    assert renamed != text
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "renamed.yaml")
        with open(path, "w") as fh:
            fh.write(renamed)
        assert digest(path) in gears
        demo = digest(builtin("demo"))
    assert demo not in gears


def test_one_process_compiles_a_new_loop(tmp_path, monkeypatch):
    """A lock held by a live process makes a second one wait instead of compiling too; a
    lock left by a dead process is taken over."""
    from rattle.core import loops

    monkeypatch.setenv("RATTLE_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("RATTLE_NO_BACKGROUND_COMPILE", raising=False)
    monkeypatch.setattr(loops, "_loaded", {})
    _, _, ok = loops._paths("rk4")
    lock = ok.with_suffix(".lock")
    lock.parent.mkdir(parents=True)
    lock.write_text(str(os.getpid()))  # alive: this very process
    waiter = loops.start_background("rk4")
    assert waiter is not None and waiter.process is None and not waiter.owner
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    lock.write_text(dead)
    owner = loops.start_background("rk4")
    try:
        assert owner is not None and owner.owner and owner.process is not None
        assert lock.read_text() == str(os.getpid())
    finally:
        owner.kill()
    assert not lock.exists()


def test_every_view_of_the_generated_text_lies_inside_its_array():
    """abi.view_at checks no bounds, so the generator checks each view (all loop indices of a
    group) against the array's size; the built-in models' views all fit."""
    import pytest

    from rattle.core import codegen
    from rattle.core.model import load_model
    from rattle.core.run import prepare
    from rattle.models import builtin

    for name in ("reference", "demo"):
        lay, mod = prepare(load_model(builtin(name)))
        assert "view_at(p_at, " in open(mod.__file__).read()
    assert codegen._view("p_at", 10, 3, 3, size=19, count=3) == "view_at(p_at, 10 + 3 * j, 3)"
    with pytest.raises(RuntimeError, match="leaves p_at"):
        codegen._view("p_at", 10, 3, 3, size=18, count=3)  # the last member's view ends at 19
    with pytest.raises(RuntimeError):
        codegen._view("W_at", -1, None, 2, size=5)
