"""`rattle report` on a study archive: figures and ensemble statistics."""
import numpy as np
import pytest

from rattle.cli import main
from rattle.studies.report import ensemble_stats
from rattle.studies.sweep import load_study, load_summary, run_study

from test_sweep import PAIR

STUDY = """\
name: rep
model: pair.yaml
t_end: 0.02 s
vary:
  mesh.backlash: [0.08 mm, 0.12 mm]
ensemble: {size: 3, seed: 2, perturb: {path: initial.idler.theta, scale: 1e-9 rad}}
metrics: [mesh.*]
"""


def test_study_report(tmp_path, capsys):
    (tmp_path / "pair.yaml").write_text(PAIR)
    (tmp_path / "study.yaml").write_text(STUDY)
    out = tmp_path / "rep.h5"
    run_study(load_study(tmp_path / "study.yaml"), out, workers=1, use_dask=False)
    assert main(["report", str(out), "-o", str(tmp_path / "r")]) == 0
    png = tmp_path / "r" / "study_mesh_backlash.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10000
    s = load_summary(out)
    pts, mean, std = ensemble_stats(s, "mesh.impacts")
    assert list(pts) == [0, 1]
    for p in pts:
        vals = np.asarray(s["mesh.impacts"])[np.asarray(s["point"]) == p]
        assert len(vals) == 3
        assert mean[p] == pytest.approx(vals.mean()) and std[p] == pytest.approx(vals.std())
    text = (tmp_path / "r" / "summary.md").read_text()
    assert f"{mean[0]:.4g} +- {std[0]:.2g}" in text
