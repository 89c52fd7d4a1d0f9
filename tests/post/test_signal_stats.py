"""The sampled-force metrics of a window combined over blocks of samples equal those of the
whole window (post/metrics.py, _SignalStats: what keeps rattle run's memory flat)."""
import numpy as np
import pytest

from rattle.post.metrics import _SignalStats


def test_blocks_give_the_whole_window_numbers():
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 1.0, 1001)
    force = 5000.0 + 50.0 * rng.normal(size=t.size)  # a loaded pair: mean >> deviation
    contact = (rng.random(t.size) < 0.7).astype(float)
    t0, t1 = 0.1234, 0.8765
    m = (t >= t0) & (t <= t1)
    whole = _SignalStats(t0, t1)
    whole.add(t, force, contact)
    blocks = _SignalStats(t0, t1)
    for i in range(0, t.size, 37):
        blocks.add(t[i:i + 37], force[i:i + 37], contact[i:i + 37])
    a, b = whole.result(12), blocks.result(12)
    assert set(a) == set(b) == {"force_peak", "force_rms", "force_std", "impulse_per_impact",
                                "separation_fraction"}
    # against numpy over the window's samples
    assert a["force_std"] == pytest.approx(np.std(force[m]), rel=1e-12)
    assert a["force_rms"] == pytest.approx(np.sqrt(np.mean(force[m] ** 2)), rel=1e-14)
    assert a["impulse_per_impact"] == pytest.approx(
        np.trapezoid(np.abs(force[m]), t[m]) / 12, rel=1e-14)
    assert a["separation_fraction"] == np.mean(contact[m] == 0)
    for key in a:
        assert b[key] == pytest.approx(a[key], rel=1e-12), key


def test_a_nan_sample_makes_the_peak_nan_whatever_the_blocks():
    t = np.linspace(0.0, 1.0, 11)
    force = np.arange(11.0)
    force[3] = np.nan
    for block in (2, 11):
        acc = _SignalStats(0.0, 1.0)
        for i in range(0, t.size, block):
            acc.add(t[i:i + block], force[i:i + block], None)
        out = acc.result(1)
        assert np.isnan(out["force_peak"]) and np.isnan(out["force_rms"])
