"""Inertial, proprioceptive and tactile (IPT) spectra: the 'feel' of the ground.

Each IPT channel is a scalar time series (an IMU axis, a joint's velocity or effort). For a window
of ``window_s`` seconds before an instant it is resampled onto a uniform grid at the channel's
nominal rate and reduced to a power spectral density (a periodogram). With a 2 s window every
channel's bins are 0.5 Hz apart, so channels at different rates share one frequency grid: a
channel's spectrum fills the first ``bins(rate)`` entries and the rest stay zero (see ``valid_bins``).
"""

from __future__ import annotations

import numpy as np


def window_samples(window_s: float, rate_hz: float) -> int:
    """Number of uniform samples in a window."""
    return int(round(window_s * rate_hz))


def spectrum_bins(window_s: float, rate_hz: float) -> int:
    """Number of one-sided periodogram bins (DC to Nyquist) for a window: 2 s at 200 Hz gives 201."""
    return window_samples(window_s, rate_hz) // 2 + 1


def frequency_grid(window_s: float, rates_hz: list[float]) -> np.ndarray:
    """The shared grid (Hz) of bins for channels at ``rates_hz``: spacing 1 / window_s."""
    n = max(spectrum_bins(window_s, r) for r in rates_hz)
    return np.arange(n) / window_s


def resample_window(stamps_s: np.ndarray, values: np.ndarray, end_s: float, window_s: float, rate_hz: float,
                    max_gap_s: float) -> np.ndarray | None:
    """Values on a uniform grid over ``[end_s - window_s, end_s)``, or None where the data do not cover it.

    stamps_s must be sorted. Coverage fails when the window starts before the first stamp or ends after
    the last (beyond one period of slack), or when any gap between stamps inside it exceeds ``max_gap_s``.
    """
    n = window_samples(window_s, rate_hz)
    start = end_s - window_s
    grid = start + np.arange(n) / rate_hz
    slack = 1.0 / rate_hz
    if len(stamps_s) < 2 or stamps_s[0] > start + slack or stamps_s[-1] < grid[-1] - slack:
        return None
    lo = max(int(np.searchsorted(stamps_s, start)) - 1, 0)
    hi = min(int(np.searchsorted(stamps_s, end_s)) + 1, len(stamps_s))
    if hi - lo < 2 or np.max(np.diff(stamps_s[lo:hi])) > max_gap_s:
        return None
    if not np.all(np.isfinite(values[lo:hi])):
        return None
    return np.interp(grid, stamps_s[lo:hi], values[lo:hi])


def power_spectrum(signal: np.ndarray, rate_hz: float, detrend: bool = True) -> np.ndarray:
    """One-sided periodogram (power spectral density, units^2 / Hz) of a uniformly sampled signal.

    detrend removes the mean first (the default); without it bin 0 carries the signal's level."""
    from scipy.signal import periodogram  # here, not at import: scipy.signal takes about 1 s to load, and every
    # server, worker and CLI process imports this module (via the dataset reader) without computing a spectrum
    _, psd = periodogram(signal, fs=rate_hz, detrend="constant" if detrend else False, scaling="density")
    return psd.astype(np.float64)


def log_power(psd: np.ndarray, floor: float = 1e-10) -> np.ndarray:
    """log10 of a PSD with a floor, so min-max normalisation is not dominated by a few loud bins."""
    return np.log10(np.maximum(psd, floor))


def valid_bins(window_s: float, rates_hz: list[float]) -> np.ndarray:
    """Boolean ``[C, F]`` mask of the bins each channel actually has on the shared grid."""
    f = len(frequency_grid(window_s, rates_hz))
    mask = np.zeros((len(rates_hz), f), dtype=bool)
    for c, r in enumerate(rates_hz):
        mask[c, : spectrum_bins(window_s, r)] = True
    return mask


def minmax_statistics(features: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-bin minimum and maximum over samples of ``features [N, C, F]``; masked-out bins get 0 and 1."""
    lo = np.where(mask, features.min(axis=0), 0.0)
    hi = np.where(mask, features.max(axis=0), 1.0)
    return lo, hi


def minmax_normalise(features: np.ndarray, lo: np.ndarray, hi: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Each bin scaled to [0, 1] by the statistics (values outside them are not clipped); masked bins 0."""
    scale = np.where(hi - lo > 1e-12, hi - lo, 1.0)
    out = (features - lo) / scale
    return np.where(mask, out, 0.0).astype(np.float32)


def renormalise(features: np.ndarray, lo_from: np.ndarray, hi_from: np.ndarray, lo_to: np.ndarray,
                hi_to: np.ndarray) -> np.ndarray:
    """Spectra normalised with one dataset's min-max statistics re-expressed in another's: PATERN compares
    the feel of an adaptation set with the pre-adaptation data on one scale."""
    lo_from, hi_from, lo_to, hi_to = (np.asarray(a, dtype=np.float64) for a in (lo_from, hi_from, lo_to, hi_to))
    raw = np.asarray(features, dtype=np.float64) * np.where(hi_from - lo_from > 1e-12, hi_from - lo_from, 1.0) + lo_from
    out = (raw - lo_to) / np.where(hi_to - lo_to > 1e-12, hi_to - lo_to, 1.0)
    return np.where(hi_to - lo_to > 1e-12, out, 0.0).astype(np.float32)
