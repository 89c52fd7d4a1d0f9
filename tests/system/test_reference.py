"""The built-in reference car: geometry, gear selection, and the seed's launch findings
that the model reproduces (on windowed statistics, since impacts are chaotic)."""
import math

import numpy as np
import pytest

from rattle.post.metrics import windowed_metrics
from rattle.core.graph import build_graph
from rattle.core.model import load_model
from rattle.core.run import simulate
from rattle.models import builtin

PAIRS = ("mesh1", "mesh2", "mesh3", "mesh4", "mesh5")


def test_geometry_fits_the_centre_distance():
    """Every transmission pair's base radii fit the shared centre distance of 70 mm."""
    m = load_model(builtin("reference"))
    cos_alpha = math.cos(math.radians(20.0))
    for name in PAIRS:
        v = m.blocks[name].values
        a = (v["base_radius_a"] + v["base_radius_b"]) / cos_alpha
        assert a == pytest.approx(0.070, rel=2e-4), name
    v = m.blocks["final"].values
    assert (v["base_radius_a"] + v["base_radius_b"]) / cos_alpha == pytest.approx(0.1275, rel=2e-4)


@pytest.mark.parametrize("gear", [1, 2, 3, 4, 5])
def test_gear_selection_engages_one_synchroniser(gear):
    sg = build_graph(load_model(builtin("reference"), overrides=[f"gear={gear}"]))
    # 22 bodies; one engaged synchroniser merges its gear with its hub
    assert len(sg.free_dofs) == 20
    hub = {1: "S1", 2: "S1", 3: "S2", 4: "S2", 5: "S3"}[gear]
    gear_body = {1: "G1", 2: "G2", 3: "P3", 4: "P4", 5: "P5"}[gear]
    assert sg.body_dof[hub] is sg.body_dof[gear_body]
    idle = [b for b in ("G1", "G2", "P3", "P4", "P5") if b != gear_body]
    for b in idle:
        assert len(sg.body_dof[b].bodies) == 1, b  # every other gear idles: it can rattle


@pytest.fixture(scope="module")
def launch():
    """The 1st-gear WOT launch, shortened to 1.2 s (engine about 1000 -> 3100 rpm)."""
    return simulate(load_model(builtin("reference"), overrides=["scenario.t_end=1.2",
                                                                 "scenario.sample_rate=5kHz"]))


def test_launch_accelerates_engine_and_car(launch):
    rpm = launch.signals["flywheel.omega"] * 30 / math.pi
    assert rpm[0] == pytest.approx(1000, rel=1e-9)
    assert rpm[-1] > 2800
    v = launch.signals["car.v"]
    assert v[-1] > v[0] + 3.0


def test_the_launch_is_plausible(launch):
    """No body past any driveline's speed, the energy ledger closed (core/plausible.py)."""
    assert launch.flags == [] and launch.stats["plausibility"] == "ok"


def test_finding_1_all_unloaded_pairs_rattle(launch):
    w = windowed_metrics(launch, window=0.2)
    for pair in ("mesh2", "mesh3", "mesh4", "mesh5"):
        assert np.all(w[pair]["impacts"] > 0), pair
    # the loaded 1st-gear pair stays on its drive flank after the first settling
    assert launch.events["mesh1"]["impacts_coast"] == 0
    late = launch.time > 0.1
    assert np.all(launch.signals["mesh1.contact"][late] == 1)


def test_finding_2_second_gear_force_falls_with_engine_speed(launch):
    """2nd-gear rattle force falls as the engine speeds up, as in the seed's Fig. 11.

    The model reproduces the trend, while the 2nd gear's shear and churning drag grow; the
    README explains that the fall follows the engine's 2nd-order excitation (gas and inertia
    torques cancelling near 3000 rpm) more than the drag.
    """
    w = windowed_metrics(launch, window=0.2)
    t = w["_window"]["t_mid"]
    rpm = np.interp(t, launch.time, launch.signals["flywheel.omega"]) * 30 / math.pi
    rms = w["mesh2"]["force_rms"]
    low = rms[(rpm > 1300) & (rpm < 2000)].mean()
    high = rms[(rpm > 2200) & (rpm < 3200)].mean()
    assert high < 0.8 * low
    # and the drag on the 2nd gear grows with its speed
    drag = np.abs(launch.signals["churn_G2.torque"]) + np.abs(launch.signals["shear_G2.torque"])
    assert drag[-1] > 1.5 * drag[len(drag) // 10]
