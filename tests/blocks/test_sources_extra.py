"""force_source and harmonic_torque (blocks/sources.py; docs/physics.md section 12): closed
forms of a free body under each, and the work they supply.

- force_source on a mass: constant (uniform acceleration), a time table (piecewise-linear
  force: a piecewise-cubic position), a speed table (linear F(v): exponential approach to
  the speed where F = 0); its port is translational;
- harmonic_torque on a free inertia: by time, omega(t) in closed form; by angle, the torque
  is a potential of the angle, so 1/2 J omega^2 - integral of T dtheta is constant.
"""
import math

import numpy as np
import pytest

from conftest import model_from, run_text
from rattle.core.errors import ModelError

M = 2.0

MASS = """
rattle: 1
name: force_source
blocks:
  body: {{type: mass, m: {M}}}
  push: {{type: force_source, connect: {{body: body}}, {fields}}}
initial: {{body: {{x: 0.5, v: {v0}}}}}
scenario: {{t_end: {t_end}, sample_rate: 1000}}
solver: {{rtol: 1e-10, ledger_error: in_norm}}
record: [body.x, body.v, push.force, system.kinetic_energy, system.work_in]
"""


def run_mass(fields, v0=0.0, t_end=2.0):
    return run_text(MASS.format(M=M, fields=fields, v0=v0, t_end=t_end))


def test_constant_force_uniform_acceleration_and_work():
    """F = 3 N on 2 kg from v0 = 1 m/s: v = v0 + F t / m, x = x0 + v0 t + F t^2 / (2 m)
    (rel 1e-12, abs 1e-12); the work supplied F (x - x0) is the kinetic energy gained."""
    res = run_mass("force: 3 N", v0=1.0)
    t, sig = res.time, res.signals
    np.testing.assert_allclose(sig["body.v"], 1.0 + 1.5 * t, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(sig["body.x"], 0.5 + t + 0.75 * t ** 2, rtol=1e-12, atol=1e-12)
    assert np.all(sig["push.force"] == 3.0)
    np.testing.assert_allclose(sig["system.work_in"], 3.0 * (sig["body.x"] - 0.5), rtol=1e-9,
                               atol=1e-12)
    np.testing.assert_allclose(sig["system.kinetic_energy"] - 1.0, sig["system.work_in"],
                               rtol=1e-9, atol=1e-12)


def test_time_table_force():
    """F(t) = 4 t (t < 1 s), 4 N after (held at the end): v = t^2 (t < 1), 1 + 2 (t - 1)
    (abs 1e-8: the table's corner at 1 s is a kink inside a step); units in the rows are
    converted (ms, kN)."""
    res = run_mass('mode: time_table, table: [[0, 0], [1000 ms, 0.004 kN]]')
    t, v = res.time, res.signals["body.v"]
    expect = np.where(t < 1.0, t ** 2, 1.0 + 2.0 * (t - 1.0))
    np.testing.assert_allclose(v, expect, rtol=0, atol=1e-8)
    np.testing.assert_allclose(res.signals["push.force"], np.minimum(4.0 * t, 4.0), atol=1e-12)


def test_speed_table_force_exponential_approach():
    """F(v) = 10 N - 1 N s/m v, given as a table in km/h: m dv/dt = F0 - b v gives
    v = (F0 / b) (1 - exp(-b t / m)) (abs 1e-9 m/s)."""
    res = run_mass("mode: speed_table, table: [[0 km/h, 10], [360 km/h, -90]]", t_end=5.0)
    t = res.time
    np.testing.assert_allclose(res.signals["body.v"], 10.0 * (1.0 - np.exp(-t / M)), rtol=0,
                               atol=1e-9)


def test_force_source_port_is_translational_and_table_checked():
    base = """
    rattle: 1
    name: bad
    blocks:
      wheel: {type: inertia, J: 1}
      push: {type: force_source, force: 1, connect: {body: wheel}}
    """
    with pytest.raises(ModelError, match="translational"):
        model_from(base)
    with pytest.raises(ModelError, match="needs a table"):
        model_from(base.replace("inertia, J: 1", "mass, m: 1").replace(
            "force: 1", "mode: speed_table"))
    with pytest.raises(ModelError, match="increase"):
        model_from(base.replace("inertia, J: 1", "mass, m: 1").replace(
            "force: 1", "mode: time_table, table: [[1, 0], [0, 1]]"))


# --- harmonic torque ----------------------------------------------------------------------
J = 0.01

FLY = """
rattle: 1
name: harmonic
blocks:
  fly: {{type: inertia, J: {J}}}
  exc: {{type: harmonic_torque, connect: {{flange: fly}}, {fields}}}
initial: {{fly: {{omega: {w0}}}}}
scenario: {{t_end: {t_end}, sample_rate: 2000}}
solver: {{rtol: 1e-10, speed_error: absolute, ledger_error: in_norm}}
record: [fly.theta, fly.omega, exc.torque, exc.phase, system.kinetic_energy, system.work_in]
"""


def run_fly(fields, w0, t_end=0.5):
    return run_text(FLY.format(J=J, fields=fields, w0=w0, t_end=t_end))


def test_time_form_closed_form():
    """T = 0.5 + 2 cos(2 pi f t + 0.3) + 1 cos(3 2 pi f t - 1), f = 20 Hz (given as 1200 rpm):
    J omega(t) = J omega0 + 0.5 t + sum A_k / (n_k 2 pi f) (sin(n_k 2 pi f t + ph_k) -
    sin(ph_k)) (abs 1e-8 rad/s); the phase output is 2 pi f t."""
    res = run_fly("by: time, frequency: 1200 rpm, mean: 0.5, amplitudes: [2, 1], "
                  "orders: [1, 3], phases: [0.3, -1]", w0=10.0)
    t, sig = res.time, res.signals
    w = 2 * math.pi * 20.0
    impulse = 0.5 * t
    for A, n, ph in ((2.0, 1.0, 0.3), (1.0, 3.0, -1.0)):
        impulse = impulse + A / (n * w) * (np.sin(n * w * t + ph) - math.sin(ph))
    np.testing.assert_allclose(sig["fly.omega"], 10.0 + impulse / J, rtol=0, atol=1e-8)
    np.testing.assert_allclose(sig["exc.phase"], w * t, rtol=1e-15, atol=1e-15)
    T = 0.5 + 2 * np.cos(w * t + 0.3) + np.cos(3 * w * t - 1)
    np.testing.assert_allclose(sig["exc.torque"], T, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sig["system.kinetic_energy"] - sig["system.kinetic_energy"][0],
                               sig["system.work_in"], rtol=1e-8, atol=1e-10)


def test_angle_form_is_a_potential_of_the_angle():
    """By angle, T(theta) = mean + A cos(n theta + ph) does the work mean theta + (A / n)
    (sin(n theta + ph) - sin(ph)) whatever the speed: omega(theta)^2 = omega0^2 + 2 W(theta)
    / J (rel 1e-9), over eight revolutions (the body slows and speeds up twice in each)."""
    A, n, ph, mean, w0 = 2.0, 2.0, 0.4, 0.05, 50.0
    res = run_fly(f"mean: {mean}, amplitudes: [{A}], orders: [{n}], phases: [{ph}]", w0=w0,
                  t_end=1.0)
    sig = res.signals
    th = sig["fly.theta"]
    assert th[-1] > 8 * 2 * math.pi
    work = mean * th + A / n * (np.sin(n * th + ph) - math.sin(ph))
    np.testing.assert_allclose(sig["fly.omega"] ** 2, w0 ** 2 + 2 * work / J, rtol=1e-9)
    np.testing.assert_allclose(sig["exc.phase"], th, rtol=0, atol=0)
    np.testing.assert_allclose(sig["system.work_in"], work, rtol=1e-8, atol=1e-10)
    swing = sig["fly.omega"].max() - sig["fly.omega"].min()
    assert swing > 2.0  # the excitation is felt: not a trivially constant speed


def test_orders_default_and_checks():
    base = """
    rattle: 1
    name: h
    blocks:
      fly: {type: inertia, J: 1}
      exc: {type: harmonic_torque, connect: {flange: fly}, amplitudes: [1, 2, 3]}
    """
    spec = model_from(base).blocks["exc"]
    assert spec.values["_orders"] == [1.0, 2.0, 3.0] and spec.values["_phases"] == [0.0] * 3
    assert spec.values["by"] == "angle"
    for extra, msg in ((", orders: [1, 2]", "orders"), (", phases: [0]", "phases"),
                       (", by: time", "frequency"), (", frequency: 10 Hz", "frequency")):
        with pytest.raises(ModelError, match=msg):
            model_from(base.replace("amplitudes: [1, 2, 3]", "amplitudes: [1, 2, 3]" + extra))


def test_signal_table_is_the_table_of_time(run_yaml):
    """A schedule (tip-in / tip-out): value(t) = the piecewise-linear table, held at the
    ends, sample by sample."""
    rows = [[0.0, 0.1], [0.003, 1.0], [0.007, 0.0]]
    res = run_yaml(f"""
    rattle: 1
    blocks:
      w: {{type: inertia, J: 1}}
      pedal: {{type: signal_table, table: {rows}}}
      engine: {{type: engine, torque: 100 N m, connect: {{flange: w}},
               inputs: {{throttle: pedal.value}}}}
    scenario: {{t_end: 0.01, sample_rate: 10 kHz}}
    """)
    t = res.time
    xs, ys = zip(*rows)
    np.testing.assert_allclose(res.signals["pedal.value"], np.interp(t, xs, ys), atol=1e-12)
    # and the engine's mean torque follows it: T_m = throttle * 100 N m (no harmonics)
    np.testing.assert_allclose(res.signals["engine.torque"], 100 * np.interp(t, xs, ys),
                               rtol=1e-9)


def test_signal_table_drives_a_dimensionless_input(tmp_path):
    """The README's wiring, inputs: {throttle: pedal.value}, is a valid model."""
    from conftest import model_from

    model = model_from("""
    rattle: 1
    blocks:
      fw: {type: inertia, J: 0.1}
      pedal: {type: signal_table, table: [[0, 0.1], [0.3 s, 1], [0.9 s, 0]]}
      engine: {type: engine, torque: 100 N m, connect: {flange: fw},
               inputs: {throttle: pedal.value}}
    """)
    assert model.blocks["engine"].inputs["throttle"][:2] == ("pedal", "value")
