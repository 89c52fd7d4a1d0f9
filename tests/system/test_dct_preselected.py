"""The dual-clutch box's pre-selected gear (README, "Driving scenarios"):
models/dct_preselected_rattle.yaml cruises in 3rd on the odd shaft (clutch K1 closed) with
4th pre-selected on the even shaft, which only the open clutch K2's viscous drag
T = c_drag (omega_basket - omega_even) drives.

Checked on two short runs (0.5 s, the same topology, compiled once), at a warm clutch's
drag (the model's c_drag, 0.01 N m s/rad) and a cold one's (0.06 N m s/rad): the
kinematics through both gears, the drag's mean torque and its path through 4th's mesh, the
energy ledger, and the onset of rattle: the even shaft stays on its flank while the drag
torque exceeds its inertia torque J alpha."""
import numpy as np
import pytest

from rattle.core.model import load_model
from rattle.core.run import simulate
from rattle.models import builtin
from rattle.post.metrics import windowed_metrics

NAME = "dct_preselected_rattle"
C_WARM, C_COLD = 0.01, 0.06   # N m s/rad
T_END, SETTLED = 0.5, 0.3      # s: the runs, and the start of the settled window


@pytest.fixture(scope="module")
def model():
    return load_model(builtin(NAME))


@pytest.fixture(scope="module")
def runs():
    out = {}
    for c in (C_WARM, C_COLD):
        out[c] = simulate(load_model(builtin(NAME), overrides=[
            f"c_drag={c}", f"scenario.t_end={T_END}", "scenario.sample_rate=10kHz"]))
    return out


def _ratio(model, mesh):
    v = model.blocks[mesh].values
    return v["base_radius_b"] / v["base_radius_a"]


def test_the_model_preselects_fourth_and_drags_the_even_shaft(model):
    assert model.blocks["drag"].values["k"] == 0.0
    assert model.blocks["drag"].values["c"] == pytest.approx(C_WARM)
    assert model.blocks["drag"].connect == {"a": "basket", "b": "P4"}
    for sync in ("sync3", "sync4"):
        assert model.blocks[sync].values["_engaged"]
    # the pure damper ties no speeds: the steady start puts the even shaft at its 4th-gear
    # speed, not at the engine's (the start would otherwise be a 500 rpm slip step)
    res = simulate(load_model(builtin(NAME), overrides=["scenario.t_end=1e-4"]))
    s = res.signals
    w_e = s["flywheel.omega"][0]
    assert w_e == pytest.approx(2000 * np.pi / 30, rel=1e-12)
    assert s["P3.omega"][0] == pytest.approx(w_e, rel=1e-12)
    assert s["out.omega"][0] == pytest.approx(w_e / _ratio(model, "mesh3"), rel=1e-12)
    assert s["P4.omega"][0] == pytest.approx(s["out.omega"][0] * _ratio(model, "mesh4"),
                                             rel=1e-12)


@pytest.mark.parametrize("c", (C_WARM, C_COLD))
def test_kinematics_and_the_drag_torque(model, runs, c):
    """In the settled window (whole firing periods average out over 0.2 s, 6.7 crank
    revolutions): the odd shaft turns at i3 x the output, the even shaft at i4 x the output
    (the backlash's play is a bounded angle: its mean speed is 0, to 1e-4); the drag torque is
    c_drag x the slip at every sample (a linear damper: 1e-12) and its mean c_drag x
    omega_out (i3 - i4) (1e-3); the mesh carries it to the output: mean force x R_a = mean
    drag torque less the even shaft's J x mean alpha (1 %)."""
    res = runs[c]
    s, t = res.signals, res.time
    late = t >= SETTLED
    i3, i4 = _ratio(model, "mesh3"), _ratio(model, "mesh4")
    w_out = s["out.omega"][late].mean()
    assert s["P3.omega"][late].mean() == pytest.approx(i3 * w_out, rel=1e-4)
    assert s["P4.omega"][late].mean() == pytest.approx(i4 * w_out, rel=1e-4)
    slip = s["basket.omega"] - s["P4.omega"]
    np.testing.assert_allclose(s["drag.torque"], c * slip, rtol=1e-12, atol=1e-12)
    drag = s["drag.torque"][late].mean()
    assert drag == pytest.approx(c * w_out * (i3 - i4), rel=1e-3)
    assert 40.0 < slip[late].mean() < 65.0  # about 500 rpm of slip across the open K2
    J4 = model.blocks["P4"].values["J"]
    tl = t[late]
    accel = (s["P4.omega"][late][-1] - s["P4.omega"][late][0]) / (tl[-1] - tl[0])
    R_a = model.blocks["mesh4"].values["base_radius_a"]
    assert s["mesh4.force"][late].mean() * R_a == pytest.approx(drag - J4 * accel, rel=0.01)


@pytest.mark.parametrize("c", (C_WARM, C_COLD))
def test_energy_ledger_closes(runs, c):
    s = runs[c].signals
    work = s["system.work_in"]
    balance = (s["system.kinetic_energy"] + s["system.stored_energy"]
               + s["system.dissipated"] - work)
    assert np.max(np.abs(work)) > 100.0
    assert np.max(np.abs(balance - balance[0])) / np.max(np.abs(work)) < 1e-6
    assert runs[c].flags == []


def test_rattle_onset_drag_against_inertia_torque(model, runs):
    """The even shaft (J_4) stays on the drive flank of 4th's mesh while the drag pushes it
    harder than its inertia torque needs: c_drag slip >= J_4 alpha_4(t). On its flank it
    moves with the output shaft, alpha_4 = i4 alpha_out, which the drag hardly changes; so
    the onset ratio R = c slip / (J_4 max alpha_4), with alpha_4 from the cold run (where it
    is on its flank), says which run rattles: R about 2.4 for the cold clutch (no entry in
    the settled window, every sample on the +1 flank), about 0.4 for the warm one (impacts
    in every 50 ms window). The onset, R = 1, is at c_drag about 0.026 N m s/rad (README)."""
    J4 = model.blocks["P4"].values["J"]
    cold, warm = runs[C_COLD], runs[C_WARM]
    late = cold.time >= SETTLED
    assert np.all(cold.signals["mesh4.contact"][late] == 1)
    alpha = np.gradient(cold.signals["P4.omega"], cold.time)[late]
    inertia_torque = J4 * alpha.max()
    assert 0.5 < inertia_torque < 3.0  # N m
    slip = (cold.signals["basket.omega"] - cold.signals["P4.omega"])[late].mean()
    R_cold = C_COLD * slip / inertia_torque
    R_warm = C_WARM * slip / inertia_torque
    assert R_cold > 1.5 and R_warm < 0.7, (R_cold, R_warm)
    w = windowed_metrics(warm, window=0.05)
    settled = np.asarray(w["_window"]["t_start"]) >= SETTLED - 1e-9
    counts = np.asarray(w["mesh4"]["impacts"])[settled]
    assert len(counts) >= 4
    assert np.all(counts > 0), counts
    assert np.mean(warm.signals["mesh4.contact"][warm.time >= SETTLED] == 1) < 0.5


def test_linear_response_predicts_the_onset(model, runs):
    """`rattle response` (post/response.py) at the run's 2000 rpm takes the even shaft P4 for
    an idle gear driven by G4 through mesh4: its drag is c_drag omega_e (1 - i4 / i3), which
    drives it forward (T_D < 0 in its sign, 1e-9), and its onset ratio J_4 |alpha_4| / |T_D|,
    the orders 2 and 4 summed, is above 1 with the warm clutch and below 1 with the cold one,
    as the time-domain runs rattle or stay on their flank. The simulated peak inertia torque
    J_4 max alpha_4 of the cold run (on its flank) lies between the largest order's term and
    the orders' sum (5 % below, 10 % above: the mesh's own vibration and what is left of
    the settling: 1.33 N m against a sum of 1.30 N m)."""
    from rattle.post.response import forced_response

    w_e = 2000 * np.pi / 30
    i3, i4 = _ratio(model, "mesh3"), _ratio(model, "mesh4")
    got = {}
    for c in (C_WARM, C_COLD):
        res = forced_response(load_model(builtin(NAME), overrides=[f"c_drag={c}"]), [2, 4],
                              np.array([w_e]))
        assert [g.name for g in res.idle] == ["P4"]
        assert res.drag[0, 0] == pytest.approx(-c * w_e * (1 - i4 / i3), rel=1e-9)
        got[c] = res
    assert got[C_WARM].ratio_sum[0, 0] > 1.5
    assert got[C_COLD].ratio_sum[0, 0] < 0.7
    terms = got[C_COLD].inertia_torque[:, 0, 0]
    cold = runs[C_COLD]
    late = cold.time >= SETTLED
    J4 = model.blocks["P4"].values["J"]
    peak = J4 * np.gradient(cold.signals["P4.omega"], cold.time)[late].max()
    assert 0.95 * terms.max() < peak < 1.10 * terms.sum(), (terms, peak)
