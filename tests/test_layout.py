"""The package's layers: core is the framework alone, post-processing builds on it, studies
on both; no module imports its importer."""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
LAYERS = {"core": {"core"}, "post": {"core", "post"}, "studies": {"core", "post", "studies"}}


def _imports(path):
    """The rattle subpackages a module imports (relative and absolute forms)."""
    tree = ast.parse(path.read_text())
    here = path.relative_to(ROOT).parts[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            if node.level == 1:
                out.add(here)
            elif node.level >= 2 and mod:
                out.add(mod.split(".")[0])
            elif node.level == 0 and mod.startswith("rattle."):
                out.add(mod.split(".")[1])
    return out & {"core", "post", "studies"}


@pytest.mark.parametrize("layer", sorted(LAYERS))
def test_a_layer_imports_only_the_layers_below(layer):
    for path in (ROOT / layer).rglob("*.py"):
        bad = _imports(path) - LAYERS[layer]
        assert not bad, f"{path.relative_to(ROOT)} imports {sorted(bad)}"
