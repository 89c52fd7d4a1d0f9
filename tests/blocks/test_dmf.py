"""Arc-spring damper of the dual-mass flywheel (blocks/dmf.py, docs/physics.md section 16).

- the multi-stage spring torque is continuous at every knee and equals the closed form in
  every stage and on both end stops (asymmetric drive and coast tables);
- at constant primary speed omega and a slow imposed relative motion, the hysteresis loop is
  2 T_f,max wide, T_f,max = T_0 + n mu m_s r_s r_c omega^2, and its speed part scales with
  omega^2 (two speeds);
- without friction, primary and secondary oscillate at sqrt(k (1/J1 + 1/J2)) / (2 pi);
- a driven primary/secondary pair, friction on, crossing every knee: the energy ledger closes;
- locked, the two masses move as one body of inertia J1 + J2.
Three system topologies are compiled (friction off, friction on, locked).
"""
import math

import numpy as np
import pytest
from damper_oracles import stage_oracle

from rattle.blocks.dmf import HEAD, arc_spring_damper_kernel, characteristic
from rattle.core.errors import ModelError
from rattle.tests.conftest import model_from, run_text

DEG = math.pi / 180.0
DRIVE = '[["20 deg", 300], ["40 deg", 1200]]'
COAST = '[["15 deg", 250], ["30 deg", 900]]'
K_STOP = 2.0e4
# friction: two 0.3 kg springs at r_s = 95 mm on a channel at r_c = 105 mm, mu = 0.1
FRICTION = dict(mu=0.1, spring_mass=0.3, spring_radius=0.095, channel_radius=0.105,
                springs=2, base_friction=2.0)
C_W = 2 * 0.1 * 0.3 * 0.095 * 0.105  # n mu m_s r_s r_c, N m s^2


def block_text(fields):
    body = "".join(f"    {k}: {v}\n" for k, v in fields.items())
    return f"""\
rattle: 1
name: dmf
blocks:
  primary: {{type: inertia, J: 0.1}}
  secondary: {{type: inertia, J: 0.06}}
  d:
    type: arc_spring_damper
    connect: {{primary: primary, secondary: secondary}}
{body}"""


def packed(**fields):
    spec = model_from(block_text(fields)).blocks["d"]
    return spec.cls.pack(spec.values)


def test_spring_characteristic_closed_form():
    p = packed(drive_stages=DRIVE, coast_stages=COAST, k_stop=K_STOP, **FRICTION)
    q = p[HEAD:]
    for knee in [-30 * DEG, -15 * DEG, 0.0, 20 * DEG, 40 * DEG]:
        lo = characteristic(np.nextafter(knee, -np.inf), q)
        hi = characteristic(np.nextafter(knee, np.inf), q)
        assert abs(hi[0] - lo[0]) <= 1e-12 * max(abs(lo[0]), 1e-3), knee
        assert abs(hi[1] - lo[1]) <= 1e-12 * max(abs(lo[1]), 1e-6), knee
    # the knee torques by hand: 300 * 20 deg, + 1200 * 20 deg; coast 250 * 15, + 900 * 15
    assert characteristic(20 * DEG, q)[0] == pytest.approx(300 * 20 * DEG, rel=1e-12)
    assert characteristic(40 * DEG, q)[0] == pytest.approx(1500 * 20 * DEG, rel=1e-12)
    assert characteristic(-30 * DEG, q)[0] == pytest.approx(-1150 * 15 * DEG, rel=1e-12)
    theta, omega = np.zeros(2), np.zeros(2)
    ports = np.array([0, 1], dtype=np.int64)
    x, dx, y, tau, e = np.zeros(1), np.zeros(1), np.zeros(6), np.zeros(2), np.zeros(3)
    rng = np.random.default_rng(3)
    for side, ends, ks in ((1, [20 * DEG, 40 * DEG], [300, 1200]),
                           (-1, [15 * DEG, 30 * DEG], [250, 900])):
        bounds = [0.0] + ends + [ends[-1] + 5 * DEG]
        for i in range(len(bounds) - 1):
            for r in rng.uniform(bounds[i], bounds[i + 1], 4):
                theta[0] = side * r
                tau[:] = 0.0
                arc_spring_damper_kernel(0.0, theta, omega, ports, p, x, dx, np.zeros(0), y,
                                         tau, e)
                T_ref, st = stage_oracle(side * r, ends, ks, K_STOP)
                assert y[2] == pytest.approx(T_ref, rel=1e-12)
                assert y[5] == side * st
                assert tau[1] == -tau[0] == pytest.approx(T_ref, rel=1e-12)  # z = 0
                # stored energy: the closed-form integral of the torque, piece by piece
                grid = np.concatenate([[0.0], [a for a in ends if a < r], [r]])
                V_ref = sum(0.5 * (abs(stage_oracle(g0, ends, ks, K_STOP)[0])
                                   + abs(stage_oracle(g1, ends, ks, K_STOP)[0])) * (g1 - g0)
                            for g0, g1 in zip(grid[:-1], grid[1:]))
                assert e[0] == pytest.approx(V_ref, rel=1e-12)


def loop_width(p, omega_p, A=5 * DEG, f=1.0, nsteps=8000):
    """Impose theta_p = omega_p t, phi = A sin(2 pi f t): RK4 on z over two periods; the
    friction torque at phi = 0 going up minus going down in the second period."""
    theta, omega = np.zeros(2), np.zeros(2)
    ports = np.array([0, 1], dtype=np.int64)
    x, dx, u = np.zeros(1), np.zeros(1), np.zeros(0)
    y, tau, e = np.zeros(6), np.zeros(2), np.zeros(3)
    w = 2 * math.pi * f
    h = 1.0 / (f * nsteps)

    def rhs(t, z):
        phi, phidot = A * math.sin(w * t), A * w * math.cos(w * t)
        theta[0], omega[0] = omega_p * t, omega_p
        theta[1], omega[1] = omega_p * t - phi, omega_p - phidot
        x[0] = z
        arc_spring_damper_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e)
        return dx[0]

    z, up, down, diss_min = 0.0, None, None, math.inf
    for step in range(2 * nsteps):
        t = step * h
        if step in (nsteps, nsteps + nsteps // 2):
            rhs(t, z)
            if step == nsteps:
                up = y[3]
            else:
                down = y[3]
        k1 = rhs(t, z)
        diss_min = min(diss_min, e[1])
        k2 = rhs(t + 0.5 * h, z + 0.5 * h * k1)
        k3 = rhs(t + 0.5 * h, z + 0.5 * h * k2)
        k4 = rhs(t + h, z + h * k3)
        z += h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert y[4] == pytest.approx(FRICTION["base_friction"] + C_W * omega_p**2, rel=1e-14)
    assert diss_min >= 0.0
    return up - down


def test_friction_loop_width_grows_with_omega_squared():
    p = packed(drive_stages=DRIVE, k_stop=K_STOP, **FRICTION)
    w1, w2 = 1000 * math.pi / 30, 3000 * math.pi / 30
    widths = [loop_width(p, w) for w in (w1, w2)]
    # the loop slides over A / z_ss ~ 10^3 bristle lengths: saturated to exp(-1000)
    for w, width in zip((w1, w2), widths):
        assert width == pytest.approx(2 * (2.0 + C_W * w**2), rel=1e-14)  # achieved 8e-16
    speed_part = [wd - 2 * 2.0 for wd in widths]
    assert speed_part[1] / speed_part[0] == pytest.approx((w2 / w1) ** 2, rel=1e-14)  # 1e-15


RUN = """\
rattle: 1
name: dmf_run
blocks:
  primary: {{type: inertia, J: {J1}}}
  secondary: {{type: inertia, J: {J2}}}
  d:
    type: arc_spring_damper
    connect: {{primary: primary, secondary: secondary}}
    drive_stages: {drive}
    coast_stages: {coast}
    k_stop: {k_stop}
{extra}
"""
J1, J2 = 0.1, 0.06


def test_free_vibration_frequency_without_friction():
    # coast = drive: k = 300 N m/rad on both sides of phi = 0
    r = run_text(RUN.format(J1=J1, J2=J2, drive=DRIVE, coast=DRIVE, k_stop=K_STOP, extra="""\
initial:
  primary: {theta: 0.1, omega: 50}
  secondary: {theta: 0, omega: 50}
scenario: {t_end: 1.0, sample_rate: 20 kHz}
solver: {method: dopri5, rtol: 1e-11}
"""))
    phi, t = r.signals["d.angle"], r.time
    assert np.abs(phi).max() < 20 * DEG  # in the first stage (k = 300 N m/rad) throughout
    i = np.nonzero(np.sign(phi[:-1]) != np.sign(phi[1:]))[0]
    t0 = t[i] - phi[i] * (t[i + 1] - t[i]) / (phi[i + 1] - phi[i])  # zero crossings
    f = (len(t0) - 1) / (2 * (t0[-1] - t0[0]))
    f_ref = math.sqrt(300 * (1 / J1 + 1 / J2)) / (2 * math.pi)
    assert len(t0) > 25
    assert f == pytest.approx(f_ref, rel=2e-13)  # achieved 1.9e-14
    assert "d.z" not in r.states  # friction off: no friction state


T_GRID = np.linspace(0.0, 0.4, 81)


def test_energy_ledger_closes_with_speed_dependent_friction():
    # mean torque accelerates both masses; a 12 Hz torque near the first-stage resonance
    # (14.2 Hz) swings the damper through every stage and onto both stops
    torque = 150 + 650 * np.sin(2 * np.pi * 12 * T_GRID)
    rows = [[float(a), float(b)] for a, b in zip(T_GRID, torque)]
    fr = "".join(f"    {k}: {v}\n" for k, v in FRICTION.items())
    r = run_text(RUN.format(J1=J1, J2=J2, drive=DRIVE, coast=COAST, k_stop=K_STOP, extra=fr + f"""\
  engine: {{type: torque_source, mode: time_table, connect: {{flange: primary}}, table: {rows}}}
initial:
  steady: {{body: primary, omega: 150}}
scenario: {{t_end: 0.4, sample_rate: 20 kHz}}
solver: {{method: dopri5, rtol: 1e-9}}
"""))
    s = r.signals
    balance = (s["system.kinetic_energy"] + s["system.stored_energy"] + s["system.dissipated"]
               - s["system.work_in"])
    work = np.abs(s["system.work_in"]).max()
    assert np.abs(balance - balance[0]).max() < 1e-8 * work  # achieved 1.3e-9
    # the recorded ledger is the solver's dense output, not monotone between steps to
    # better than its own accuracy; the kernel's power itself is checked >= 0 in loop_width
    assert np.all(np.diff(s["system.dissipated"]) >= -1e-6 * work)
    assert s["system.dissipated"][-1] > 0.03 * s["system.work_in"][-1]  # friction worked
    assert set(np.unique(s["d.stage"])) >= {-3.0, -2.0, -1.0, 1.0, 2.0, 3.0}
    w = s["primary.omega"]
    assert np.abs(s["d.friction_level"] - (2.0 + C_W * w**2)).max() < 1e-12 * (C_W * w**2).max()
    assert w.max() > 1.5 * w.min()  # the friction level changed by > 2x during the run
    assert np.abs(s["d.friction_torque"]).max() <= s["d.friction_level"].max() * (1 + 1e-9)


def test_locked_coupling_is_one_body():
    r = run_text(RUN.format(J1=J1, J2=J2, drive=DRIVE, coast=COAST, k_stop=K_STOP, extra="""\
    coupling: locked
  load: {type: torque_source, connect: {flange: secondary}, torque: 8.0}
scenario: {t_end: 0.1, sample_rate: 1 kHz}
"""))
    a = 8.0 / (J1 + J2)
    assert r.signals["primary.omega"][-1] == pytest.approx(a * 0.1, rel=1e-14)  # 2e-16
    assert np.array_equal(r.signals["primary.omega"], r.signals["secondary.omega"])


@pytest.mark.parametrize("fields, field, word", [
    (dict(drive_stages='[["20 deg", 300, 1.0]]'), "drive_stages[0]", "[angle_end, k]"),
    (dict(drive_stages=DRIVE, mu=0.1, spring_mass=0.3, spring_radius=0.1,
          channel_radius=0.1), "base_friction", "base_friction > 0"),
    (dict(drive_stages='[["20 deg", 300], ["10 deg", 900]]'), "drive_stages", "increase"),
])
def test_bad_parameters_are_reported(fields, field, word):
    with pytest.raises(ModelError, match=word) as info:
        packed(**fields)
    msg = str(info.value)
    assert "test.yaml:" in msg and field in msg
