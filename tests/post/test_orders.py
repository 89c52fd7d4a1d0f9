"""Order analysis against synthetic signals whose orders and amplitudes are known, at
constant and at ramped speed (issue 10 part 3's oracle: 1e-3)."""
import math

import numpy as np
import pytest

from rattle.post.orders import order_map, order_spectrum, resample_on_angle

AMPS = {2: 110.0, 4: 40.0, 6: 13.0}  # N m, a four-cylinder's even orders
PHASES = {2: 0.3, 4: -1.1, 6: 2.0}


def _signal(theta, mean=50.0):
    return mean + sum(a * np.cos(n * theta + PHASES[n]) for n, a in AMPS.items())


def test_constant_speed_orders_are_exact():
    omega = 2 * math.pi * 1500 / 60  # rad/s
    t = np.linspace(0.0, 0.4, 40001)
    theta = omega * t
    grid, xa = resample_on_angle(t, _signal(theta), theta, 64)
    orders, spec = order_spectrum(xa[:64 * 8], 64, 8)
    assert spec[0] == pytest.approx(50.0, rel=1e-3)
    for n, a in AMPS.items():
        assert spec[int(n * 8)] == pytest.approx(a, rel=1e-3), n
    others = np.delete(spec, [0] + [n * 8 for n in AMPS])
    assert others.max() < 1e-3 * AMPS[6]
    assert orders[16] == 2.0


def test_a_run_up_keeps_its_orders_and_its_speeds():
    """1000 -> 4000 rpm in 2 s (constant acceleration): in time the orders sweep, on the
    crank angle they stay put; each window's speed is its mean speed."""
    w0, alpha = 2 * math.pi * 1000 / 60, 2 * math.pi * 1500 / 60  # rad/s, rad/s^2
    t = np.linspace(0.0, 2.0, 400001)
    theta = w0 * t + 0.5 * alpha * t * t
    speeds, amps = order_map(t, _signal(theta), theta, [2, 4, 6], revolutions=4,
                             samples_per_rev=64)
    assert len(speeds) == 20  # 83.3 revolutions in 4-revolution windows
    for j, n in enumerate((2, 4, 6)):
        np.testing.assert_allclose(amps[:, j], AMPS[n], rtol=1e-3)
    # the mean speed of a window of 4 revolutions is 8 pi / its duration; the time at an
    # angle from theta = w0 t + alpha t^2 / 2
    edges = np.arange(21) * 8 * math.pi
    t_at = (-w0 + np.sqrt(w0 * w0 + 2 * alpha * edges)) / alpha
    np.testing.assert_allclose(speeds, 8 * math.pi / np.diff(t_at), rtol=1e-6)


def test_orders_beyond_the_angle_nyquist_are_refused():
    t = np.linspace(0, 1, 1001)
    with pytest.raises(ValueError, match="resolve orders below"):
        order_map(t, t, 100 * t, [2, 40], samples_per_rev=64)
    with pytest.raises(ValueError, match="increase strictly"):
        resample_on_angle(t, t, np.cos(t), 64)
