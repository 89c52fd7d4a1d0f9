"""The system graphs kept in the cache directory (core/graphcache.py)."""
import pytest

from rattle.core import graph, graphcache
from rattle.core.errors import ModelError
from rattle.core.model import load_model
from rattle.models import builtin


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("RATTLE_CACHE_DIR", str(tmp_path))
    return tmp_path / "graphs"


def _facts(sg):
    return ([(d.index, d.bodies, d.ratios, d.inertia, d.kind) for d in sg.dofs],
            {b: d.index for b, d in sg.body_dof.items()}, sg.order, sorted(sg.movable))


def test_a_model_analysed_before_is_loaded_not_analysed(cache, monkeypatch):
    model = load_model(builtin("reference"))
    first = graph.build_graph(model)
    assert len(list(cache.glob("*.pkl"))) == 1

    def analysed(*args):
        raise AssertionError("analysed again")

    monkeypatch.setattr(graph, "_merge_bodies", analysed)
    again = graph.build_graph(load_model(builtin("reference")))
    assert _facts(again) == _facts(first)
    # the DOFs shared by their bodies, as built
    assert all(again.body_dof[b] is d for d in again.dofs for b in d.bodies)


def test_another_inertia_or_gear_is_analysed_afresh_another_backlash_is_not(cache):
    base = graph.build_graph(load_model(builtin("reference")))
    heavier = graph.build_graph(load_model(builtin("reference"),
                                           overrides=["J_G2=1e-3"]))
    g2 = base.body_dof["G2"]
    assert heavier.body_dof["G2"].inertia == pytest.approx(g2.inertia - 6.5e-4 + 1e-3)
    second = graph.build_graph(load_model(builtin("reference"), overrides=["gear=2"]))
    assert _facts(second) != _facts(base)
    assert len(list(cache.glob("*.pkl"))) == 3
    # a value the graph does not depend on finds the same graph
    graph.build_graph(load_model(builtin("reference"), overrides=["mesh2.backlash=0.2 mm"]))
    assert len(list(cache.glob("*.pkl"))) == 3


_DISCS = """\
from rattle.core.block import ROT, Body, Param


def _disc(type_name, factor):
    class Disc(Body):
        name = type_name
        summary = "A disc of mass m and radius r (test plugin)."
        equation = "J = factor m r^2"
        kind = ROT
        params = (Param("m", "kg", "mass", low=0.0), Param("r", "m", "radius", low=0.0))

        @classmethod
        def inertia(cls, values):
            return factor * values["m"] * values["r"] ** 2
    return Disc


BLOCKS = [_disc("solid_disc", 0.5), _disc("ring_disc", 1.0)]
"""


def test_two_block_types_of_one_source_are_told_apart(cache, tmp_path):
    """Classes made by one factory share a module, a name and a source file: the key is
    what the graph reads of them (their type's name, their inertia), not where they are."""
    (tmp_path / "discs.py").write_text(_DISCS)
    demo = load_model(builtin("demo")).text
    inertias = {}
    for kind in ("solid_disc", "ring_disc"):
        text = demo.replace("flywheel: {type: inertia, J: 0.12 kg m^2}",
                            f"flywheel: {{type: {kind}, m: 0.48 kg, r: 0.5 m}}")
        text = "plugins: [discs.py]\n" + text
        path = tmp_path / f"{kind}.yaml"
        path.write_text(text)
        inertias[kind] = graph.build_graph(load_model(path)).body_dof["flywheel"].inertia
    assert inertias == {"solid_disc": pytest.approx(0.06), "ring_disc": pytest.approx(0.12)}


def test_a_model_with_an_error_is_never_kept(cache, tmp_path):
    path = tmp_path / "loop.yaml"
    path.write_text(load_model(builtin("demo")).text + "\n")
    model = load_model(path)
    model.blocks.pop(next(n for n, s in model.blocks.items() if s.cls.name == "gear_mesh"))
    for _ in range(2):
        with pytest.raises(ModelError):
            graph.build_graph(model)  # an idle gear left on its own
    assert not list(cache.glob("*.pkl"))


def test_a_damaged_file_is_rebuilt(cache):
    model = load_model(builtin("demo"))
    first = graph.build_graph(model)
    (file,) = cache.glob("*.pkl")
    file.write_bytes(b"not a pickle")
    assert _facts(graph.build_graph(model)) == _facts(first)


def test_the_cache_keeps_a_bounded_number_of_graphs(cache, monkeypatch):
    monkeypatch.setattr(graphcache, "MAX_FILES", 4)
    for k in range(7):
        graph.build_graph(load_model(builtin("demo"), overrides=[f"car.J={100 + k}"]))
    assert len(list(cache.glob("*.pkl"))) <= 4


def test_the_neighbours_are_the_graphs_adjacency():
    sg = graph.build_graph(load_model(builtin("reference")))
    g = graph.bipartite_graph(sg.model)
    for body in sg.model.bodies():
        assert sg.neighbors(body) == list(g.neighbors(body))
