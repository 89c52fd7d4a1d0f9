"""Space-filling designs from scipy.stats.qmc (lhs, sobol, halton) and the global
sensitivity (PRCC) of `rattle report` on a study archive."""
import numpy as np
import pytest

from rattle.cli import main
from rattle.core.errors import ModelError
from rattle.studies import study as study_mod
from rattle.studies.report import MIN_POINTS, prcc, sensitivity
from rattle.studies.study import qmc_design
from rattle.studies.sweep import load_study, load_summary, run_study

from test_sweep import PAIR, study_file

SPACE = """\
model: pair.yaml
design: {type: KIND, n: N, seed: SEED}
vary:
  mesh.backlash: [0.06 mm, 0.12 mm]
  idler.J: [4e-4, 9e-4]
  mesh.c: [300 N s/m, 900 N s/m]
"""
LO = np.array([6e-5, 4e-4, 300.0])
HI = np.array([1.2e-4, 9e-4, 900.0])


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("qmc")
    (d / "pair.yaml").write_text(PAIR)
    return d


def _load(folder, kind, n, seed, name="s.yaml"):
    text = SPACE.replace("KIND", kind).replace("N,", f"{n},").replace("SEED", str(seed))
    return load_study(study_file(folder, text, name))


@pytest.mark.parametrize("kind, n", [("lhs", 12), ("sobol", 16), ("halton", 12)])
def test_space_filling_designs_ranges_seed_and_resume(folder, kind, n):
    s = _load(folder, kind, n, 3)
    pts = np.array(s.points)
    assert s.design == kind and pts.shape == (n, 3) and s.n_runs == n
    assert np.all(pts >= LO) and np.all(pts <= HI)
    assert len({tuple(p) for p in s.points}) == n
    again, other = _load(folder, kind, n, 3), _load(folder, kind, n, 4)
    assert again.points == s.points and other.points != s.points
    # a resumed study regenerates the same points: same fingerprint; another seed differs
    assert again.fingerprint() == s.fingerprint() != other.fingerprint()
    if kind in ("lhs", "sobol"):  # one point per stratum of every range (Sobol: n = 2^m)
        strata = np.floor((pts - LO) / (HI - LO) * n).astype(int)
        for j in range(3):
            assert sorted(strata[:, j]) == list(range(n))
    assert s.options == {"n": n, "seed": 3, "ranges": [tuple(r) for r in zip(LO, HI)]} or \
        np.allclose(np.array(s.options["ranges"]), np.column_stack([LO, HI]))


def test_qmc_design_is_the_scipy_engine_scaled():
    from scipy.stats import qmc

    u = qmc.Halton(2, rng=np.random.default_rng(5)).random(7) if "rng" in \
        qmc.Halton.__init__.__code__.co_varnames else \
        qmc.Halton(2, seed=np.random.default_rng(5)).random(7)
    got = qmc_design("halton", [(1.0, 3.0), (-1.0, -1.0)], 7, 5)
    assert np.allclose(got[:, 0], 1.0 + 2.0 * u[:, 0]) and np.all(got[:, 1] == -1.0)


def test_sobol_needs_a_power_of_two(folder):
    with pytest.raises(ModelError) as info:
        _load(folder, "sobol", 12, 1, "bad.yaml")
    e = info.value
    assert e.field == "design.n" and e.line == 2 and "2^m" in e.message
    assert "n: 8" in e.message and "n: 16" in e.message
    assert _load(folder, "sobol", 1, 1).n_points == 1


def test_missing_scipy_names_the_study_file_and_field(folder, monkeypatch):
    def no_scipy():
        raise ImportError("No module named 'scipy'")

    monkeypatch.setattr(study_mod, "_qmc", no_scipy)
    path = study_file(folder, SPACE.replace("KIND", "halton").replace("N,", "8,")
                      .replace("SEED", "1"), "noscipy.yaml")
    with pytest.raises(ModelError) as info:
        load_study(path)
    e = info.value
    assert e.file == str(path) and e.field == "design.type" and "scipy" in e.message
    # a grid does not need scipy
    grid = study_file(folder, "model: pair.yaml\nvary: {mesh.c: [300, 900]}\n", "g.yaml")
    assert load_study(grid).n_points == 2


def test_prcc_oracle():
    """y = 3 a - 0.5 b + noise, c irrelevant: |PRCC| orders a > b > c, signs + and -."""
    rng = np.random.default_rng(0)
    X = qmc_design("sobol", [(0, 1), (0, 1), (0, 1)], 128, 1)
    y = 3 * X[:, 0] - 0.5 * X[:, 1] + 0.05 * rng.standard_normal(128)
    coef, p = prcc(X, y)
    assert coef[0] > 0.9 and coef[1] < -0.5 and abs(coef[2]) < 0.2
    assert abs(coef[0]) > abs(coef[1]) > abs(coef[2])
    assert p[0] < 1e-6 and p[1] < 1e-6 and p[2] > 0.01
    # a monotonic transform of the response changes no rank, so no PRCC
    lin = 3 * X[:, 0] - 0.5 * X[:, 1]
    assert np.allclose(prcc(X, np.exp(4 * lin))[0], prcc(X, lin)[0])
    # correlated columns (a list design): PRCC gives b no share of a's effect
    a = np.linspace(0, 1, 40)
    b = a + 0.3 * rng.standard_normal(40)
    coef, _ = prcc(np.column_stack([a, b]), a + 0.01 * rng.standard_normal(40))
    assert coef[0] > 0.9 and abs(coef[1]) < 0.4
    # a constant column: NaN, no crash
    coef, _ = prcc(np.column_stack([a, np.ones(40)]), a)
    assert coef[0] == pytest.approx(1.0) and np.isnan(coef[1])


def _synthetic_summary(n, d=2):
    X = qmc_design("halton", [(0, 1)] * d, n, 2)
    return {"status": np.array(["ok"] * n), "point": np.arange(n), "member": np.zeros(n),
            "run_id": np.arange(n), **{f"p{j}": X[:, j] for j in range(d)},
            "g.impacts": 5 * X[:, 0] - X[:, 1]}


def test_sensitivity_rule():
    rows, note = sensitivity(_synthetic_summary(MIN_POINTS), ["p0", "p1"], ["g"])
    assert note is None and [r[0] for r in rows] == ["g.impacts"]
    assert rows[0][1][0] > 0.9 and rows[0][1][1] < 0 and rows[0][3] == MIN_POINTS
    rows, note = sensitivity(_synthetic_summary(MIN_POINTS - 1), ["p0", "p1"], ["g"])
    assert rows == [] and "at least" in note and str(MIN_POINTS) in note
    rows, note = sensitivity(_synthetic_summary(MIN_POINTS), ["p0"], ["g"])
    assert rows == [] and "two or more" in note
    rows, note = sensitivity(_synthetic_summary(12, d=10), [f"p{j}" for j in range(10)],
                             ["g"])
    assert rows == [] and "13" in note  # d + 3 = 13 > 12 points


REAL = """\
name: sens
model: pair.yaml
t_end: 0.02 s
vary:
  mesh.backlash: [0.06 mm, 0.14 mm]
  mesh.c: [300 N s/m, 900 N s/m]
design: {type: halton, n: 10, seed: 1}
metrics: [mesh.*]
"""


def test_report_shows_the_sensitivity_of_a_real_study(folder, capsys):
    path = study_file(folder, REAL, "sens.yaml")
    out = folder / "sens.h5"
    run_study(load_study(path), out, workers=1, use_dask=False)
    assert main(["report", str(out), "-o", str(folder / "r")]) == 0
    png = folder / "r" / "sensitivity.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000
    text = (folder / "r" / "summary.md").read_text()
    assert "## Global sensitivity" in text and "![sensitivity](sensitivity.png)" in text
    assert "| metric | mesh.backlash | mesh.c |" in text
    s = load_summary(out)
    X = np.column_stack([np.asarray(s["mesh.backlash"]), np.asarray(s["mesh.c"])])
    coef, pval = prcc(X, np.asarray(s["mesh.impacts"], dtype=float))
    star = lambda c, q: f"{c:+.2f}{'*' if q < 0.05 else ''}"  # noqa: E731
    assert f"| mesh.impacts | {star(coef[0], pval[0])} | {star(coef[1], pval[1])} |" in text
    # a one-parameter grid: skipped, with a note
    (folder / "one.yaml").write_text("name: one\nmodel: pair.yaml\nt_end: 0.02 s\n"
                                     "vary: {mesh.backlash: [0.08 mm, 0.12 mm]}\n"
                                     "metrics: [mesh.*]\n")
    run_study(load_study(folder / "one.yaml"), folder / "one.h5", workers=1, use_dask=False)
    assert main(["report", str(folder / "one.h5"), "-o", str(folder / "r1")]) == 0
    assert "sensitivity skipped" in (folder / "r1" / "summary.md").read_text()
    assert not (folder / "r1" / "sensitivity.png").exists()
