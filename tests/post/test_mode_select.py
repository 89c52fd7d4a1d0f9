"""rattle modes --plot: which modes are drawn (post/mode_select.py) and how each panel is
titled (post/mode_plot.py), on the shipped demo (a loaded and an idle mesh) and the
reference car."""
import numpy as np
import pytest

from rattle.cli import main
from rattle.core.errors import ModelError
from rattle.core.model import load_model
from rattle.models import builtin
from rattle.post.mode_plot import panel_title
from rattle.post.mode_select import (GEARBOX_SHARE, gearbox, gearbox_share, parse_numbers,
                                     select)
from rattle.post.modes import analyse


@pytest.fixture(scope="module")
def demo():
    return analyse(load_model(builtin("demo")))


def test_the_demo_gearbox_is_its_gears_and_meshes(demo):
    bodies, blocks = gearbox(demo.model)
    assert bodies == {"input", "output", "idler"}
    assert {"mesh1", "rattle2"} <= blocks and "clutch" not in blocks
    share = gearbox_share(demo)
    # mode 1 (flywheel on the clutch spring) and 2 (the car on its halfshaft) are not
    # gearbox modes; 3 (mesh1) and 4 (the idle mesh) are
    assert share[0] < GEARBOX_SHARE and share[2] > 0.9 and share[3] > 0.9


def test_default_is_the_gearbox_modes(demo):
    idx, caption = select(demo)
    assert 2 in idx and 3 in idx and 0 not in idx
    assert "gearbox takes part" in caption


def test_by_number_band_and_block(demo):
    assert select(demo, modes="1,3-4")[0] == [0, 2, 3]
    assert select(demo, band=(50.0, 2000.0))[0] == [1, 2]
    assert select(demo, block=["rattle*"])[0] == [3]
    assert select(demo, block=["flywheel"])[0] == [0]  # by the dominant DOF
    assert select(demo, block=["gearbox"])[0] == select(demo)[0]
    assert select(demo, band=(50.0, 2000.0), block=["mesh1"])[0] == [2]  # intersect
    idx, caption = select(demo, modes="1-4", limit=2)
    assert idx == [0, 1] and "the lowest 2 of 4" in caption


def test_bad_choices_are_named(demo):
    with pytest.raises(ModelError, match="--modes.*not among the modes 1-4"):
        select(demo, modes="5")
    with pytest.raises(ModelError, match="--modes.*expected mode numbers"):
        parse_numbers("x", 4)
    with pytest.raises(ModelError, match="--block.*names no block.*did you mean"):
        select(demo, block=["mesh9"])


def test_panel_title_has_frequency_damping_dominant_block_and_gearbox(demo):
    t = panel_title(demo, 3, 0.95)
    assert t.startswith(f"mode 4: f_n = {demo.f_n[3]:.4g} Hz, zeta = {demo.zeta[3]:.3g}, ")
    assert "dominant rattle2 (" in t and t.endswith("gearbox 95%")


def test_reference_default_shows_gearbox_modes_not_the_tyres():
    res = analyse(load_model(builtin("reference")), at=2000 / 30 * np.pi)
    idx, caption = select(res)
    assert idx and len(idx) <= 8
    dominant = [res.dominant_block(m) for m in idx]
    assert not any(d.startswith("tire") or d == "halfshafts" for d in dominant)
    assert all(gearbox_share(res)[m] >= GEARBOX_SHARE for m in idx)
    assert "of 15" in caption  # 15 gearbox modes, the lowest 8 drawn


def test_cli_options(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    png = tmp_path / "m.png"
    assert main(["modes", "demo", "--plot", str(png), "--band", "1kHz..5kHz"]) == 0
    assert png.stat().st_size > 5000
    capsys.readouterr()
    assert main(["modes", "demo", "--band", "5kHz..1kHz"]) == 2
    assert "--band" in capsys.readouterr().err
    assert main(["modes", "demo", "--modes", "9"]) == 2
    assert "--modes: mode 9 is not among the modes 1-4" in capsys.readouterr().err
