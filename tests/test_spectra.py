import numpy as np
import pytest

from alignav.models.spectra import (
    frequency_grid,
    log_power,
    minmax_normalise,
    minmax_statistics,
    power_spectrum,
    resample_window,
    spectrum_bins,
    valid_bins,
)


@pytest.mark.parametrize("freq_hz", [3.0, 17.5, 42.0])
def test_psd_of_a_sine_peaks_at_its_frequency(freq_hz):
    rate, window = 200.0, 2.0
    t = np.arange(int(rate * window)) / rate
    x = 0.3 * np.sin(2 * np.pi * freq_hz * t) + np.random.default_rng(0).normal(0, 0.01, len(t))
    psd = power_spectrum(x, rate)
    assert len(psd) == spectrum_bins(window, rate) == 201
    freqs = frequency_grid(window, [rate])
    assert freqs[np.argmax(psd)] == pytest.approx(freq_hz, abs=0.5)


def test_joint_rate_channels_share_the_grid_and_pad():
    mask = valid_bins(2.0, [200.0, 50.0])
    assert mask.shape == (2, 201)
    assert mask[0].all() and mask[1].sum() == 51


def test_resample_window_refuses_gaps_and_short_data():
    t = np.arange(0, 3, 0.005)
    x = np.sin(t)
    assert resample_window(t, x, 2.5, 2.0, 200.0, max_gap_s=0.05).shape == (400,)
    assert resample_window(t, x, 1.0, 2.0, 200.0, max_gap_s=0.05) is None  # starts before the data
    gap = (t < 1.0) | (t > 1.5)
    assert resample_window(t[gap], x[gap], 2.5, 2.0, 200.0, max_gap_s=0.05) is None
    bad = x.copy()
    bad[300] = np.nan
    assert resample_window(t, bad, 2.5, 2.0, 200.0, max_gap_s=0.05) is None


def test_minmax_normalises_each_valid_bin_to_unit_range():
    rng = np.random.default_rng(1)
    feats = log_power(rng.uniform(1e-6, 1.0, (50, 2, 5)))
    mask = np.ones((2, 5), bool)
    mask[1, 3:] = False
    lo, hi = minmax_statistics(feats, mask)
    out = minmax_normalise(feats, lo, hi, mask)
    assert np.allclose(out[:, mask].min(0), 0) and np.allclose(out[:, mask].max(0), 1)
    assert np.all(out[:, ~mask] == 0)
