"""One rule finds the shipped models and studies in every command (rattle.models.find);
``rattle models`` lists them, one line each."""
import pytest

from rattle import cli
from rattle.models import MODELS_DIR, catalogue, describe, find, shipped


def test_find_takes_a_bare_name_for_a_model_and_for_a_study(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert find("demo", "model") == MODELS_DIR / "demo.yaml"
    assert find("demo_sweep", "study") == MODELS_DIR / "demo_sweep.yaml"
    assert find("demo_sweep.yaml", "study") == MODELS_DIR / "demo_sweep.yaml"
    (tmp_path / "demo.yaml").write_text("x")  # a file of that name wins
    assert find("demo.yaml", "model").read_text() == "x"


@pytest.mark.parametrize("argv, kind, listed", [
    (["run", "no_such_model"], "model", "tip_in_out_2nd"),
    (["validate", "refrence"], "model", "did you mean 'reference'?"),
    (["sweep", "no_such_study"], "study", "shipped studies: demo_sweep, "),
])
def test_a_wrong_name_lists_the_shipped_files(tmp_path, monkeypatch, capsys, argv, kind,
                                               listed):
    monkeypatch.chdir(tmp_path)
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert f"no shipped {kind} of that name" in err and listed in err
    assert "Traceback" not in err


def test_a_model_given_to_sweep_says_what_it_is(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["sweep", "demo"]) == 2
    assert "'demo' is a shipped model, not a study (rattle run demo)" in capsys.readouterr().err
    assert cli.main(["run", "demo_sweep"]) == 2
    assert "shipped study, not a model (rattle sweep demo_sweep)" in capsys.readouterr().err


def test_rattle_models_lists_every_shipped_file_once_with_a_description(capsys):
    assert cli.main(["models"]) == 0
    out = capsys.readouterr().out
    names = shipped()
    assert set(shipped("model")) | set(shipped("study")) == set(names)
    assert "demo_sweep" in shipped("study") and "reference" in shipped("model")
    rows = [l.split()[0] for l in out.splitlines() if l.startswith("  ")]
    assert sorted(rows) == sorted(names)
    for n in names:
        d = describe(MODELS_DIR / f"{n}.yaml")
        assert 3 < len(d) <= 100, (n, d)
    assert describe(MODELS_DIR / "tip_in_out_2nd.yaml") == "Tip-in / tip-out in 2nd gear"
    assert out == catalogue() + "\n"
