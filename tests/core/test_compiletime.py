"""The compile notice's estimate (core/compiletime.py)."""
from rattle.core import compiletime as ct


def test_the_estimate_adds_the_system_and_overlaps_the_loop():
    s = ct.SECONDS
    system = 3 * s["kernel"] + s["rhs"] + 200 * s["line"]
    assert ct.base_estimate(3, 200, True, False) == system + s["start"]
    assert ct.base_estimate(3, 200, True, True) == max(s["loop"], system) + s["start"]
    assert ct.base_estimate(0, 200, False, False) == s["start"]  # all in the caches
    # the text's length, not the model's size, sets the rhs's part
    assert ct.base_estimate(0, 400, True, False) > ct.base_estimate(0, 200, True, False)


def test_the_machine_factor_is_learnt_from_compiles(tmp_path, monkeypatch):
    monkeypatch.setenv("RATTLE_CACHE_DIR", str(tmp_path))
    assert ct.factor() == 1.0
    ct.learn(5.0, 10.0)  # this machine took twice the estimate
    assert ct.factor() == 2.0
    ct.learn(5.0, 5.0)
    assert ct.factor() == 1.5  # half the old, half the new
    ct.learn(1.0, 100.0)
    assert ct.factor() <= 4.0  # one odd compile (a machine busy with others) is bounded
    (tmp_path / "compile_times.json").write_text("not json")
    assert ct.factor() == 1.0


def test_the_notice_says_what_compiles_and_how_long():
    text = ct.describe(7, 1026, True, True, 12.4)
    assert "7 block kernels, the system of 1026 DOF and the integration loop" in text
    assert "about 12 s" in text
    assert "1 block kernel and the system of 20 DOF," in ct.describe(1, 20, True, False, 0.2)
    assert "about 1 s" in ct.describe(0, 20, True, False, 0.2)
    # a new method's loop alone: the system is not named
    assert "compiling the integration loop, new" in ct.describe(0, 20, False, True, 6.0)
    assert ct.describe(0, 20, False, False, 0.6).startswith("loading the compiled system")
