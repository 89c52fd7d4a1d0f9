"""Order analysis: a signal resampled onto the engine's crank angle, its order spectrum per
window of whole revolutions, and the order-vs-speed map of a run-up.

An engine excites its driveline at multiples (orders) of the crank speed: a 4-cylinder
four-stroke at order 2, 4, 6... In time, those frequencies move with the speed; on the crank
angle they stand still. So the signal x(t) is resampled at equal steps of the angle
theta(t) (linear interpolation of x at the times where theta reaches each step; theta must
increase), and a window of exactly W revolutions is Fourier transformed: order k/W falls on
bin k with no leakage, whatever the speed does inside the window. The amplitude of order n
is 2 |X_k| / N for k = n W (the mean, order 0, is |X_0| / N), the one-sided amplitude of
x = sum_n A_n cos(n theta + phi_n).

``order_spectrum`` does one window; ``order_map`` slides windows of W revolutions through a
run and gives, per window, the mean speed and the amplitudes of the orders asked for (the
numbers of a Campbell-style order map). Works on arrays, so on a loaded result file:
``r = rattle.load(path); order_map(r.time, r["mesh2.force"], r["flywheel.theta"], ...)``
(record the engine body's angle: ``record: [flywheel.theta, ...]``).
"""
import math

import numpy as np


def resample_on_angle(t, x, theta, samples_per_rev):
    """(angle grid in rad, x on it): x(t) at equal angle steps 2 pi / samples_per_rev over
    the whole revolutions covered from theta[0]. ``theta`` must increase strictly."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    theta = np.asarray(theta, dtype=float)
    if theta.size < 2 or not np.all(np.diff(theta) > 0):
        raise ValueError("the angle must increase strictly (a body turning one way)")
    revs = math.floor((theta[-1] - theta[0]) / (2 * math.pi))
    if revs < 1:
        raise ValueError("the signal covers less than one revolution")
    grid = theta[0] + np.arange(revs * samples_per_rev) * (2 * math.pi / samples_per_rev)
    times = np.interp(grid, theta, t)
    return grid, np.interp(times, t, x)


def order_spectrum(x_on_angle, samples_per_rev, revolutions):
    """(orders, amplitudes) of one window of ``revolutions`` whole revolutions sampled at
    ``samples_per_rev`` per revolution: order k / revolutions for bin k; amplitude of
    x = sum A_n cos(n theta + phi_n) is A_n (the mean at order 0)."""
    x = np.asarray(x_on_angle, dtype=float)
    n = samples_per_rev * revolutions
    if x.size != n:
        raise ValueError(f"a window of {revolutions} revolutions at {samples_per_rev} per "
                         f"revolution has {n} samples, not {x.size}")
    spec = np.abs(np.fft.rfft(x)) / n
    spec[1:] *= 2.0
    if n % 2 == 0:
        spec[-1] /= 2.0  # the Nyquist bin is not doubled
    return np.arange(spec.size) / revolutions, spec


def order_map(t, x, theta, orders, revolutions=4, samples_per_rev=64):
    """The amplitudes of ``orders`` in consecutive windows of ``revolutions`` revolutions:
    returns (mean speed of each window in rad/s, amplitudes, shape windows x orders).
    ``samples_per_rev`` must exceed twice the highest order (the angle's Nyquist rule)."""
    orders = np.asarray(orders, dtype=float)
    if samples_per_rev <= 2 * orders.max():
        raise ValueError(f"{samples_per_rev} samples per revolution resolve orders below "
                         f"{samples_per_rev / 2:g} only")
    bins = orders * revolutions
    if not np.allclose(bins, np.round(bins)):
        raise ValueError(f"orders {orders} are not multiples of 1 / {revolutions} (the "
                         f"resolution of {revolutions}-revolution windows)")
    grid, xa = resample_on_angle(t, x, theta, samples_per_rev)
    t_grid = np.interp(grid, np.asarray(theta, float), np.asarray(t, float))
    per = samples_per_rev * revolutions
    n_win = xa.size // per
    speeds = np.empty(n_win)
    amps = np.empty((n_win, orders.size))
    for w in range(n_win):
        s = slice(w * per, (w + 1) * per)
        _, spec = order_spectrum(xa[s], samples_per_rev, revolutions)
        amps[w] = spec[np.round(bins).astype(int)]
        # revolutions / duration (the window ends where the next one starts)
        t_end = t_grid[(w + 1) * per] if (w + 1) * per < t_grid.size else np.interp(
            grid[s][-1] + 2 * math.pi / samples_per_rev, theta, t)
        speeds[w] = 2 * math.pi * revolutions / (t_end - t_grid[w * per])
    return speeds, amps
