"""The documentation travels with the code: the block reference is current, the README's
examples run, and nothing points outside the repository."""
import re
import runpy
from pathlib import Path

import pytest

from rattle.cli import block_reference, main
from rattle.core import registry

ROOT = Path(__file__).parents[1]
README = (ROOT / "README.md").read_text()


def _blocks(lang):
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


def test_block_reference_is_current():
    expected = block_reference(registry.registry())
    actual = (ROOT / "docs" / "blocks.md").read_text()
    assert actual == expected, "docs/blocks.md is stale: rattle blocks --markdown > docs/blocks.md"


def test_every_block_parameter_has_a_unit_and_a_doc():
    for name, cls in registry.registry().items():
        for prm in cls.params:
            assert prm.doc.strip(), f"{name}.{prm.name} has no description"
            assert isinstance(prm.unit, str), f"{name}.{prm.name} has no unit"


def test_readme_model_runs_and_its_python_reads_it(tmp_path, monkeypatch, capsys):
    models = [b for b in _blocks("yaml") if b.startswith("rattle: 1")]
    assert models, "the README shows a model file"
    monkeypatch.chdir(tmp_path)
    for text in models:  # saved under its name, as the README's Python expects
        path = tmp_path / (re.search(r"^name: (\S+)", text, flags=re.M).group(1) + ".yaml")
        path.write_text(text)
        assert main(["run", str(path), "--quiet"]) == 0, capsys.readouterr().err
    for i, code in enumerate(_blocks("python")):  # as files: numba caches by file
        script = tmp_path / f"readme_{i}.py"
        script.write_text(code)
        runpy.run_path(str(script))


def test_nothing_points_outside_the_repository():
    outside = re.compile(r"\.\./shared|shared/(PHYSICS|LITERATURE|REFERENCE_CASES|seed)")
    files = [ROOT / "README.md", *ROOT.glob("docs/**/*.md"), *ROOT.glob("models/*.yaml"),
             *ROOT.glob("blocks/*.py"), *ROOT.glob("core/**/*.py"), ROOT / "cli.py"]
    found = [f"{f.relative_to(ROOT)}:{n}" for f in files
             for n, line in enumerate(f.read_text().splitlines(), 1) if outside.search(line)]
    assert not found, found


@pytest.mark.parametrize("name", sorted(registry.registry()))
def test_rattle_blocks_documents_every_type(name, capsys):
    assert main(["blocks", name]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{name}: ") and "Equation:" in out


def test_the_paths_the_docs_name_exist():
    """A path such as `core/block.py` or `models/demo.yaml` in the README or docs/ is a file
    of the repository (whose root is the package: no `rattle/` in front)."""
    path = re.compile(r"`((?:rattle/)?(?:core|post|studies|blocks|models|docs|benchmarks|tests)"
                      r"/[\w/.-]+\.(?:py|yaml|md))")
    files = [ROOT / "README.md", *ROOT.glob("docs/*.md")]
    missing = [f"{f.name}: {m}" for f in files for m in path.findall(f.read_text())
               if not (ROOT / m).is_file()]
    assert not missing, missing


def test_docs_readme_lists_every_physics_section():
    sections = re.findall(r"^## (\d+)\. ", (ROOT / "docs/physics.md").read_text(), re.M)
    listed = (ROOT / "docs/README.md").read_text()
    assert len(sections) >= 16
    for n in sections:
        assert re.search(rf"\b{n} [a-z]", listed), f"section {n} not listed"
