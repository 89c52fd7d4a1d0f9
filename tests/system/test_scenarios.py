"""The driving scenarios (README, "Driving scenarios"): creep in 1st, idle in neutral,
tip-in / tip-out in 2nd, coast in 3rd, and a gear change driven by time tables.

Each scenario is checked on its defining property over windows (rattle is chaotic: no
single impact is compared). The runs are short (t_end overrides); the models share one
topology of blocks, so they compile once."""
import math

import numpy as np
import pytest

from rattle.core.graph import build_graph
from rattle.core.model import load_model
from rattle.core.run import simulate
from rattle.models import builtin
from rattle.post.metrics import pair_metrics, windowed_metrics

from conftest import run_text

SCENARIOS = ("creep_1st", "idle_neutral", "tip_in_out_2nd", "coast_3rd")
PAIRS = ("mesh1", "mesh2", "mesh3", "mesh4", "mesh5")
IDLE_BODY = {1: "G1", 2: "G2", 3: "P3", 4: "P4", 5: "P5"}  # the gear each synchro engages
RPM = math.pi / 30.0


def _run(name, t_end, rate="5kHz"):
    return simulate(load_model(builtin(name), overrides=[f"scenario.t_end={t_end}",
                                                         f"scenario.sample_rate={rate}"]))


def _ratios(model):
    """1st-gear and final-drive ratios from the base radii of the model's meshes."""
    def ratio(mesh):
        v = model.blocks[mesh].values
        return v["base_radius_b"] / v["base_radius_a"]
    return ratio("mesh1"), ratio("final")


def _governor_speed(model, load):
    """The idle governor's equilibrium crank speed (rad/s) against engine friction
    T_c + c omega plus a constant load (N m at the crank): its full-load table falls
    linearly from T_0 at omega_0 to 0 at omega_1 (the model's values)."""
    gov = model.blocks["idle"].values
    xs, ys = gov["_full_x"], gov["_full_y"]
    i = int(np.argmax(ys == 0.0))  # first speed with no fuel
    w0, w1, T0 = xs[i - 1], xs[i], ys[i - 1]
    fr = model.blocks["engine_friction"].values
    # T0 (w1 - w) / (w1 - w0) = T_c + c w + load
    slope = T0 / (w1 - w0)
    return (T0 * w1 / (w1 - w0) - fr["T_c"] - load) / (slope + fr["c"])


@pytest.mark.parametrize("name", SCENARIOS)
def test_scenario_model_loads_and_selects_its_gear(name):
    model = load_model(builtin(name))
    sg = build_graph(model)
    gear = {"creep_1st": 1, "idle_neutral": None, "tip_in_out_2nd": 2, "coast_3rd": 3}[name]
    for g, body in IDLE_BODY.items():
        merged = len(sg.body_dof[body].bodies) > 1
        assert merged == (g == gear), (name, body)
    assert len(sg.free_dofs) == (21 if gear is None else 20)


def test_creep_in_first_at_the_governed_idle_speed():
    """The car creeps at omega_e r / (i_1 i_fd), omega_e the idle governor's equilibrium
    against engine friction and the rolling resistance referred to the crank.

    Tolerance 1 %: the prediction leaves out the idle gears' drags and the aerodynamic drag
    (together under 0.3 N m at the crank: under 1 rpm on the governor's 0.4 N m/rpm slope,
    0.1 %), the tires' slip (below 1e-3 at this force) and the rectified firing harmonics;
    the mean is over 0.2 s, 6 crank revolutions (the speed's 2nd-order ripple, about
    +-6 rpm, averages out)."""
    model = load_model(builtin("creep_1st"))
    i1, ifd = _ratios(model)
    car = model.blocks["car"].values["m"]
    g = model.blocks["body"].values["g"]
    tire = model.blocks["tire_front"].values
    rolling = tire["f_rr"] * car * g * tire["r"] / (i1 * ifd)  # N m at the crank
    w_e = _governor_speed(model, rolling)
    assert 800 * RPM < w_e < 900 * RPM
    v_creep = w_e * tire["r"] / (i1 * ifd)
    assert 1.0 < v_creep < 3.0  # a few km/h (about 7)

    res = _run("creep_1st", 0.5)
    late = res.time > 0.3
    assert res.signals["flywheel.omega"][late].mean() == pytest.approx(w_e, rel=0.01)
    assert res.signals["car.v"][late].mean() == pytest.approx(v_creep, rel=0.01)
    # 1st gear and the final drive carry the load on their drive flanks; the other pairs
    # rattle in every window
    assert np.all(res.signals["mesh1.contact"][late] == 1)
    assert np.all(res.signals["final.contact"][late] == 1)
    w = windowed_metrics(res, window=0.1)
    for pair in ("mesh2", "mesh3", "mesh4", "mesh5"):
        assert np.all(w[pair]["impacts"] > 0), pair


def test_idle_in_neutral_no_pair_loaded():
    """Neutral at idle: no synchroniser engaged, no pair transmits more than an idle gear's
    drag, the engine at the governor's equilibrium against its friction alone, the 1st and
    2nd wheels (driven by the input shaft's pinions) rattle in every window.

    The 3rd-5th pinions idle on the input shaft and mesh with the wheels of the output
    shaft, which the standing car holds: their bearing drag presses them on one flank, so
    they have entries only while settling (the first 0.25 s of the 2 s README run) and then
    stay in contact; that is asserted too."""
    model = load_model(builtin("idle_neutral"))
    w_e = _governor_speed(model, 0.0)
    res = _run("idle_neutral", 0.6)
    late = res.time > 0.3
    assert res.signals["flywheel.omega"][late].mean() == pytest.approx(w_e, rel=0.01)
    m = pair_metrics(res)
    for pair in PAIRS:
        assert m[pair]["entries"] > 0, pair
        # an idle gear's drag is below 0.1 N m (docs/sources.md: 0.02-0.07 N m per dipped
        # gear), below 5 N at these base radii (15-50 mm) - a loaded 1st gear carries 220 N
        # at creep
        assert abs(res.signals[f"{pair}.force"][late].mean()) < 5.0, pair
    assert abs(res.signals["final.force"][late].mean()) < 5.0
    assert abs(res.signals["car.v"]).max() < 0.01  # the car stands
    w = windowed_metrics(res, window=0.1)
    for pair in ("mesh1", "mesh2"):
        assert np.all(w[pair]["impacts"] > 0), pair
    for pair in ("mesh3", "mesh4", "mesh5"):
        assert np.mean(res.signals[f"{pair}.contact"][late] != 0) > 0.95, pair


def _whole_revolution_means(res, signal, t0, t1):
    """Mean of a signal over the whole crank revolutions that start after t0 and end
    before t1 (the orders 2, 4, 6 of the crank angle average out over each)."""
    t = res.time
    theta = res.states["flywheel.theta"]
    s = (t >= t0) & (t <= t1)
    ts, th, y = t[s], theta[s], res.signals[signal][s] if isinstance(signal, str) else signal[s]
    revs = np.floor((th - th[0]) / (2 * math.pi))
    out = []
    for k in range(int(revs.max())):
        sel = revs == k
        out.append(np.trapezoid(y[sel], ts[sel]) / (ts[sel][-1] - ts[sel][0]))
    return np.array(out)


def test_tip_in_engine_torque_follows_the_throttle_table():
    """The engine's mean torque over whole crank revolutions follows table(t) x full-load
    curve(omega) (recomputed here from the model's tables and the recorded speed) before,
    during and after the tip-in; at the tip-out the loaded 2nd-gear mesh goes over to its
    coast flank."""
    model = load_model(builtin("tip_in_out_2nd"))
    acc = model.blocks["accelerator"].values
    eng = model.blocks["engine"].values
    res = _run("tip_in_out_2nd", 1.2, rate="10kHz")
    t = res.time
    throttle = np.interp(t, acc["_x"], acc["_y"])
    expected = throttle * np.interp(res.signals["flywheel.omega"], eng["_full_x"],
                                    eng["_full_y"])
    assert np.allclose(res.signals["accelerator.value"], throttle)
    for t0, t1, level in ((0.05, 0.3, 0.15), (0.4, 0.9, 0.8), (0.96, 1.2, 0.0)):
        got = _whole_revolution_means(res, "engine.torque", t0, t1)
        want = _whole_revolution_means(res, expected, t0, t1)
        assert len(got) >= 4
        # tolerance: the harmonics (up to 100 N m here) average out over a revolution but
        # for the speed change within it (about 1 % during the tip-in: 40 rad/s^2 x 38 ms
        # at 160 rad/s), so 1 N m, 1-5 % of the 19-100 N m mean
        assert np.all(np.abs(got - want) < 1.0), (t0, got - want)
        assert np.mean(want) == pytest.approx(level * np.interp(
            res.signals["flywheel.omega"][(t > t0) & (t < t1)].mean(), eng["_full_x"],
            eng["_full_y"]), abs=2.0)
    # the tip-in accelerates the car: about 80 N m net on 2.05 kg m^2 at the crank (the car
    # referred through 2nd gear and the final drive) for 0.55 s, 0.84 m/s as a rigid body;
    # after the tip-out the 2nd-gear mesh (a: the input shaft's pinion) lies on its coast
    # flank for most of the time
    v = res.signals["car.v"]
    assert v[np.searchsorted(t, 0.9)] > v[np.searchsorted(t, 0.3)] + 0.6
    before = (t > 0.5) & (t < 0.9)
    after = (t > 1.0) & (t < 1.05)
    assert np.all(res.signals["mesh2.contact"][before] == 1)
    assert np.mean(res.signals["mesh2.contact"][after] == -1) > 0.9


def test_coast_loads_the_coast_flanks():
    """Throttle 0 above the governor's range: the car drives the engine, and the loaded
    meshes (3rd gear, final drive) carry the torque on their coast flanks: the flank on
    which the wheel-side gear drives the engine-side one. A mesh's contact state is +1
    when its gear a pushes b (X > b/2); the final drive's a is the output shaft's pinion
    (engine side), so coast is -1; the 3rd-gear mesh's a is the wheel G3 on the output
    shaft (wheel side), so coast is +1."""
    model = load_model(builtin("coast_3rd"))
    assert model.blocks["final"].connect["a"] == "FD1"
    assert model.blocks["mesh3"].connect["a"] == "G3"
    res = _run("coast_3rd", 0.5)
    late = res.time > 0.15
    assert np.all(res.signals["engine.mean_torque"] == 0.0)
    assert np.all(res.signals["idle.mean_torque"] == 0.0)  # above 900 rpm: fuel cut
    assert np.all(res.signals["final.contact"][late] == -1)
    assert np.all(res.signals["final.force"][late] < 0.0)
    assert np.all(res.signals["mesh3.contact"][late] == 1)
    v = res.signals["car.v"]
    assert v[-1] < v[0] - 0.1  # the car slows down: engine braking and road load
    w = windowed_metrics(res, window=0.1)
    for pair in ("mesh1", "mesh2", "mesh4", "mesh5"):
        assert np.all(w[pair]["impacts"] > 0), pair


# A gear change from 1st to 2nd by time tables. rattle's synchronizer block is engaged or
# open for a whole run (rigid: a graph constraint), so the engagement is a friction_clutch
# beside each open synchronizer: the synchroniser's cone, whose lock stands in for the dogs
# (it holds any torque below its capacity). Radii 13/43 and 19/37 teeth as the reference.
GEAR_CHANGE = """
rattle: 1
name: gear_change
blocks:
  shaft: {type: inertia, J: 0.01}
  drive: {type: speed_source, connect: {flange: shaft}, omega: 2000 rpm}
  G1: {type: inertia, J: 1.8e-3}
  G2: {type: inertia, J: 6.5e-4}
  pair1: {type: gear_ratio, connect: {a: shaft, b: G1}, ratio: %(i1)r}
  pair2: {type: gear_ratio, connect: {a: shaft, b: G2}, ratio: %(i2)r}
  out: {type: inertia, J: 0.2}
  load: {type: housing_drag, connect: {flange: out}, c: 0.05}
  sync1: {type: synchronizer, connect: {hub: out, gear: G1}, engaged: false, c_open: 1e-3}
  sync2: {type: synchronizer, connect: {hub: out, gear: G2}, engaged: false, c_open: 1e-3}
  sel1: {type: signal_table, table: [[0, 1], [0.3, 1], [0.32, 0], [1, 0]]}
  sel2: {type: signal_table, table: [[0, 0], [0.35, 0], [0.4, 1], [1, 1]]}
  cone1: {type: friction_clutch, connect: {a: G1, b: out}, inputs: {engagement: sel1.value},
          mu_k: 0.10, mu_s: 0.11, R_eff: 40 mm, n_surfaces: 1, normal_force: 15 kN}
  cone2: {type: friction_clutch, connect: {a: G2, b: out}, inputs: {engagement: sel2.value},
          mu_k: 0.10, mu_s: 0.11, R_eff: 40 mm, n_surfaces: 1, normal_force: 15 kN}
initial:
  steady: {body: shaft, omega: 2000 rpm}
  out: {omega: %(w_out)r}
scenario: {t_end: 1.0, sample_rate: 5000}
"""


def test_gear_change_by_time_tables():
    """1st engaged until 0.3 s, 2nd from 0.35-0.4 s: the output's speed ratio is 13/43
    before and 19/37 after the 2nd-gear cone has synchronised and locked, to 1e-3 (a locked
    cone's twist is bounded by z_max = 1e-3 rad, so the mean ratio is exact but for the
    speed fluctuation of the locking transient)."""
    i1, i2 = 43 / 13, 37 / 19
    w_in = 2000 * RPM
    res = run_text(GEAR_CHANGE % dict(i1=i1, i2=i2, w_out=w_in / i1))
    t = res.time
    ratio = res.signals["out.omega"] / res.signals["shaft.omega"]
    first = (t > 0.05) & (t < 0.3)
    second = (t > 0.7) & (t < 1.0)
    assert ratio[first].mean() == pytest.approx(1 / i1, rel=1e-3)
    assert ratio[second].mean() == pytest.approx(1 / i2, rel=1e-3)
    assert np.all(res.signals["cone2.locked"][second] == 1)
    assert np.all(res.signals["cone1.torque"][second] == 0.0)  # released: no clamp force
    # in between, the output is neither (the shift takes time: the cone slips)
    shift = (t > 0.36) & (t < 0.4)
    assert np.all(np.abs(ratio[shift] - 1 / i2) > 1e-2)


def test_dmf_absorber_modes_at_its_tuned_order():
    """models/reference_dmf_cpa.yaml (README, "A pendulum absorber on the DMF"): linearised
    at 2000 rpm, its four identical pendulums have three modes against each other, in which
    no DOF moves, at exactly n_t Omega (f_n of a damped oscillator), n_t = sqrt(R / l)."""
    from rattle.post.modes import analyse

    model = load_model(builtin("reference_dmf_cpa"))
    cpa = model.blocks["cpa"].values
    order = math.sqrt(cpa["radius"] / cpa["_length"])
    assert order == pytest.approx(2.05, rel=1e-12)
    res = analyse(model, at=2000 * RPM)
    own = [m for m in range(len(res.f_n)) if res.internal[m] == "cpa"]
    assert len(own) == 3
    np.testing.assert_allclose(res.f_n[own], order * 2000 / 60, rtol=1e-7)
    # the secondary's J excludes the pendulums: at rest the car turns as reference_dmf
    J_rest = 4 * cpa["mass"] * (cpa["radius"] + cpa["_length"]) ** 2
    base = load_model(builtin("reference_dmf")).blocks["secondary"].values["J"]
    assert model.blocks["secondary"].values["J"] + J_rest == pytest.approx(base, rel=2e-3)
