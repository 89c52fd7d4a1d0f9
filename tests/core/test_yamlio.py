"""core/yamlio.py: the parse of a text seen before comes from a kept copy, never shared."""
import pytest

from rattle.core import yamlio
from rattle.core.errors import ModelError

TEXT = "name: m\nblocks:\n  J1: {type: inertia, J: 1}\n  J2:\n    type: inertia\n    J: 2\n"


def test_a_text_parsed_again_gives_an_equal_tree_of_its_own_with_its_lines():
    first = yamlio.load_text(TEXT, "m.yaml")
    first["blocks"]["J1"]["J"] = 99  # what _load_model does when it applies overrides
    del first["name"]
    again = yamlio.load_text(TEXT, "m.yaml")
    assert again == {"name": "m", "blocks": {"J1": {"type": "inertia", "J": 1},
                                             "J2": {"type": "inertia", "J": 2}}}
    assert isinstance(again["blocks"], yamlio.LineDict)
    assert again.line_of("blocks") == 2
    assert again["blocks"].line_of("J2") == 4 and again["blocks"]["J2"].line_of("J") == 6


def test_a_text_that_fails_fails_every_time_naming_its_file():
    for _ in range(2):
        with pytest.raises(ModelError) as err:
            yamlio.load_text("blocks:\n  J1: {type: inertia\n", "bad.yaml")
        assert err.value.file == "bad.yaml" and err.value.line is not None


def test_a_text_seen_before_is_not_parsed_again(monkeypatch):
    """The second load of a text comes from the kept pickle (the parser is not called), and
    a caller's changes to one load never reach the next."""
    text = TEXT.replace("name: m", "name: kept")
    first = yamlio.load_text(text, "k.yaml")
    assert ("k.yaml", text) in yamlio._parsed

    def no_parse(*args):
        raise AssertionError("parsed again")

    monkeypatch.setattr(yamlio, "_parse", no_parse)
    second = yamlio.load_text(text, "k.yaml")
    assert second == first and second is not first
    second["blocks"]["J2"]["J"] = -1
    assert yamlio.load_text(text, "k.yaml")["blocks"]["J2"]["J"] == 2
