"""The typed public API: what ``rattle`` exports (load_model, simulate, load) and the classes
they return are annotated, the package ships ``py.typed``, and mypy finds the modules clean
(the configuration is ``[tool.mypy]`` in pyproject.toml)."""
import ast
import inspect
import os
import shutil
import subprocess
import sys
import textwrap
import typing
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).parents[1]

#: the modules mypy checks: the package top and the modules of what it exports
MODULES = ("rattle", "rattle.core.model", "rattle.core.run", "rattle.core.reading",
           "rattle.studies.loaded")


def _package_dir(where):
    """A folder holding the repository as the package ``rattle`` (the repository root is the
    package, and an editable install's import hook is no path mypy can search)."""
    where.mkdir()
    try:
        os.symlink(ROOT, where / "rattle", target_is_directory=True)
    except OSError:  # no symbolic links here: a copy of the sources
        shutil.copytree(ROOT, where / "rattle", ignore=shutil.ignore_patterns(
            ".git", "__pycache__", "*.egg-info", "*.h5", "*.part", "build", ".ci-venv"))
    return where


@pytest.fixture(scope="module")
def mypy(tmp_path_factory):
    """Runs ``python -m mypy ARGS`` with this repository as the package ``rattle`` (one
    cache for the module's calls); returns (exit status, output)."""
    pytest.importorskip("mypy", reason="mypy is in the test extra: pip install -e '.[test]'")
    tmp = tmp_path_factory.mktemp("mypy")
    path = _package_dir(tmp / "path")
    env = {**os.environ, "MYPYPATH": str(path)}

    def run(*args):
        cmd = [sys.executable, "-m", "mypy", "--config-file", str(ROOT / "pyproject.toml"),
               "--cache-dir", str(tmp / "cache"), "--no-error-summary", "--show-error-codes",
               *args]
        r = subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True, timeout=300)
        return r.returncode, (r.stdout + r.stderr).replace(str(path / "rattle"), "rattle")

    return run


def test_mypy_finds_the_public_modules_clean(mypy):
    args = [a for m in MODULES for a in ("-m", m)]
    status, out = mypy(*args)
    assert status == 0 and not out.strip(), f"mypy {' '.join(args)}:\n{out}"


def test_a_caller_gets_the_types_of_the_api(mypy, tmp_path):
    """What a user's code sees: the return types, numpy arrays of float64, and the mistakes
    a checker catches (a path given for a model, an unknown ``keep``)."""
    client = tmp_path / "client.py"
    client.write_text(textwrap.dedent("""\
        import rattle
        from rattle.core.reading import Results

        model = rattle.load_model("car.yaml", overrides=["gear=2"], t_end=0.5)
        reveal_type(model)
        result = rattle.simulate(model, out="car.h5", keep="signals")
        reveal_type(result)
        reveal_type(result.time)
        r = rattle.load("car.h5")
        reveal_type(r)
        if isinstance(r, Results):
            reveal_type(r.signals)
        rattle.simulate("car.yaml")
        rattle.simulate(model, keep="states")
        """))
    status, out = mypy(str(client))
    lines = out.splitlines()
    reveals = [ln.split("Revealed type is ", 1)[1].replace("builtins.", "")  # mypy < 2
               for ln in lines if "Revealed type" in ln]
    errors = [ln for ln in lines if ": error:" in ln]
    assert reveals[:2] == ['"rattle.core.model.Model"', '"rattle.core.run.RunResult"'], out
    f64 = ("numpy.float64", "_64Bit")  # numpy 2, numpy 1
    assert "numpy.ndarray" in reveals[2] and any(f in reveals[2] for f in f64), out
    assert all(c in reveals[3] for c in ("rattle.core.reading.Results", "StudyResults",
                                         "rattle.core.reading.Analyses")), out  # a union
    assert reveals[4].startswith('"dict[str, numpy.ndarray'), out
    assert any(f in reveals[4] for f in f64), out
    assert [e.split(":")[1] for e in errors] == ["13", "14"], out
    assert all("[arg-type]" in e for e in errors), out
    assert status == 1


def _type_namespace(module):
    """The module's globals with the names its ``if TYPE_CHECKING:`` block imports (its
    annotations are strings that name them)."""
    ns = dict(vars(module))
    for node in ast.parse(inspect.getsource(module)).body:
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            exec(compile(ast.Module(body=node.body, type_ignores=[]), module.__file__, "exec"),
                 ns)
    return ns


def _public_api():
    import rattle
    from rattle.core import model, reading, run
    from rattle.studies import loaded

    functions = [(model, rattle.load_model), (run, run.simulate), (loaded, rattle.load),
                 (reading, reading.load_results), (loaded, loaded.load_study_archive),
                 (model, model.check_samples)]
    classes = [(model, model.Model), (model, model.BlockSpec), (run, run.RunResult),
               (run, run.FileSeries), (reading, reading.Results), (reading, reading.Analyses),
               (loaded, loaded.StudyResults)]
    return functions, classes


#: annotations too loose to say anything: a bare container or array
_LOOSE = (dict, list, tuple, set, object, type, np.ndarray, typing.Any)


def test_the_exported_callables_and_classes_are_annotated():
    import rattle

    functions, classes = _public_api()
    for module, cls in classes:
        ns = _type_namespace(module)
        for name, hint in typing.get_type_hints(cls, globalns=ns).items():
            assert hint not in _LOOSE, f"{cls.__name__}.{name}: {hint}"
        for name, member in vars(cls).items():
            if inspect.isfunction(member) and member.__code__.co_filename == module.__file__ \
                    and (not name.startswith("_") or name in (
                        "__init__", "__getitem__", "__iter__", "__len__", "__repr__")):
                functions.append((module, member))
            elif isinstance(member, property):
                functions.append((module, member.fget))
    assert len(functions) > 15
    for module, func in functions:
        sig = inspect.signature(func)
        where = f"{func.__module__}.{func.__qualname__}"
        assert sig.return_annotation is not inspect.Signature.empty, f"{where}: no return type"
        for p in sig.parameters.values():
            assert p.name == "self" or p.annotation is not inspect.Parameter.empty, \
                f"{where}: parameter {p.name} has no annotation"
        hints = typing.get_type_hints(func, globalns=_type_namespace(module))
        assert set(hints) == {p for p in sig.parameters if p != "self"} | {"return"}, where
    # the lazily imported exports are the annotated functions themselves
    hints = typing.get_type_hints(rattle.simulate, globalns=_type_namespace(
        sys.modules["rattle.core.run"]))
    assert hints["return"].__name__ == "RunResult"
    assert typing.get_type_hints(rattle.load_model, globalns=_type_namespace(
        sys.modules["rattle.core.model"]))["return"].__name__ == "Model"


def test_the_types_cost_the_import_nothing():
    """``import rattle`` imports rattle alone (the types live in ``TYPE_CHECKING`` blocks)."""
    code = ("import sys; before = set(sys.modules); import rattle; "
            "print(sorted(set(sys.modules) - before))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "['rattle']"


def test_py_typed_is_in_the_package_and_the_wheel(tmp_path):
    """The marker is at the package root, declared as package data, and a build of the
    package (setuptools' build_py, what a wheel holds) has it."""
    assert (ROOT / "py.typed").is_file()
    text = (ROOT / "pyproject.toml").read_text()
    try:
        import tomllib
    except ImportError:  # Python 3.10
        assert '"rattle" = ["py.typed"]' in text
    else:
        data = tomllib.loads(text)["tool"]["setuptools"]["package-data"]
        assert "py.typed" in data["rattle"]
    from importlib.resources import files

    assert files("rattle").joinpath("py.typed").is_file()  # as installed
    pytest.importorskip("setuptools")
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        ".git", "__pycache__", "*.egg-info", "*.h5", "*.part", "build", "dist", "tests",
        "benchmarks", "docs", ".ci*", ".pytest_cache"))
    lib = tmp_path / "lib"
    r = subprocess.run([sys.executable, "-c", "import setuptools; setuptools.setup()", "-q",
                        "build_py", "--build-lib", str(lib)], cwd=src, capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    assert (lib / "rattle" / "py.typed").is_file()
    assert (lib / "rattle" / "core" / "reading.py").is_file()
