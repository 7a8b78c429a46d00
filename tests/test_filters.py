"""The identification's low-pass against scipy.signal: the kernel is scipy's Kaiser-window
firwin design, the filter is one pass of that FIR with its delay removed (lfilter, convolve),
zero-phase with the magnitude response freqz gives, and not a forward-backward filtfilt."""

import numpy as np
import pytest

from prm_sync import ModelError
from prm_sync.identification import (
    FILTER_ATTENUATION_DB,
    FILTER_TRANSITION,
    filtfilt_valid,
    lowpass_kernel,
    zero_phase_fir,
)

signal = pytest.importorskip("scipy.signal")

#: (cut-off Hz, sampling rate Hz): the tutorial's 1-kHz robot log, the simulator's 10 kHz,
#: a slow log, and a cut-off near the 5 % ceiling of the default.
CASES = [(10.0, 1000.0), (40.0, 10000.0), (3.0, 200.0), (123.4, 1000.0)]


@pytest.mark.parametrize(("cutoff", "rate"), CASES)
def test_kernel_is_scipys_kaiser_firwin(cutoff, rate):
    h = lowpass_kernel(cutoff, rate)
    m = h.size
    assert m % 2 == 1
    # Kaiser's length estimate, as scipy computes it (it rounds (A - 7.95) up, we use A - 8
    # and make the length odd): within two taps.
    numtaps, beta = signal.kaiserord(FILTER_ATTENUATION_DB, FILTER_TRANSITION * cutoff / (rate / 2))
    assert abs(m - numtaps) <= 2, (m, numtaps)
    ref = signal.firwin(m, cutoff, window=("kaiser", beta), fs=rate)  # unit DC gain
    np.testing.assert_allclose(h, ref, rtol=0, atol=3e-16)  # achieved 3.5e-18


@pytest.mark.parametrize(("cutoff", "rate"), CASES)
def test_frequency_response(cutoff, rate):
    """freqz: with the (m - 1) / 2 delay removed the response is real (zero phase), flat in
    the pass band, -6 dB at the cut-off, and at least 98 dB down in the stop band."""
    h = lowpass_kernel(cutoff, rate)
    f = np.linspace(0, rate / 2, 20001)
    _, H = signal.freqz(h, worN=f, fs=rate)
    H0 = H * np.exp(1j * 2 * np.pi * f / rate * (h.size - 1) / 2)
    assert np.max(np.abs(H0.imag)) < 1e-13  # achieved 5.8e-15
    edge = FILTER_TRANSITION / 2 * cutoff
    # Kaiser's formula is an estimate: 100 dB asked, 98.5 dB (ripple 1.45e-5) achieved.
    assert np.max(np.abs(H0.real[f <= cutoff - edge] - 1)) < 2e-5
    assert np.max(np.abs(H0[f >= cutoff + edge])) < 10 ** (-98 / 20)
    _, Hc = signal.freqz(h, worN=[cutoff], fs=rate)
    assert abs(abs(Hc[0]) - 0.5) < 1e-5


@pytest.mark.parametrize(("cutoff", "rate"), CASES)
def test_one_pass_with_the_delay_removed(cutoff, rate):
    h = lowpass_kernel(cutoff, rate)
    m = h.size
    x = np.random.default_rng(1).normal(size=(3 * m + 7, 2))
    y = zero_phase_fir(x, h)
    assert y.shape == (x.shape[0] - m + 1, 2)
    np.testing.assert_allclose(y, signal.lfilter(h, 1.0, x, axis=0)[m - 1:], rtol=0,
                               atol=1e-14)  # achieved 4.4e-16
    np.testing.assert_allclose(y, signal.convolve(x, h[:, None], mode="valid"), rtol=0,
                               atol=1e-14)
    # 1-D and 3-D signals: along axis 0
    np.testing.assert_allclose(zero_phase_fir(x[:, 0], h), y[:, 0], rtol=0, atol=1e-14)
    x3 = x.reshape(-1, 1, 2)
    np.testing.assert_allclose(zero_phase_fir(x3, h)[:, 0], y, rtol=0, atol=1e-14)
    assert filtfilt_valid is zero_phase_fir  # the former name


def test_zero_phase_and_not_forward_backward():
    """A sine at the cut-off comes out in phase with the input sample it is aligned with,
    at abs(H) = 0.5; scipy's filtfilt would give abs(H)^2 = 0.25."""
    cutoff, rate = 10.0, 1000.0
    h = lowpass_kernel(cutoff, rate)
    half = (h.size - 1) // 2
    k = np.arange(4000)
    x = np.sin(2 * np.pi * cutoff / rate * k + 0.3)
    y = zero_phase_fir(x, h)
    np.testing.assert_allclose(y, 0.5 * x[half:half + y.size], rtol=0, atol=2e-6)
    mid = slice(1500, 2500)
    ff = signal.filtfilt(h, 1.0, x)  # also zero-phase, but abs(H)^2
    np.testing.assert_allclose(ff[mid], 0.25 * x[mid], rtol=0, atol=2e-6)
    assert np.max(np.abs(y[mid.start - half:mid.stop - half] - ff[mid])) > 0.2


@pytest.mark.parametrize(("cutoff", "rate"), CASES)
def test_offset_kernel_evaluates_between_samples(cutoff, rate):
    """offset 0.5: the filtered signal at the fractional index k - 0.5 (a held force centred
    on its interval), for a sine in the pass band."""
    h = lowpass_kernel(cutoff, rate)
    half = (h.size - 1) // 2
    w = 2 * np.pi * 0.3 * cutoff / rate
    k = np.arange(3 * h.size)
    y = zero_phase_fir(np.sin(w * k), lowpass_kernel(cutoff, rate, 0.5))
    _, H = signal.freqz(h, worN=[0.3 * cutoff], fs=rate)
    ref = abs(H[0]) * np.sin(w * (np.arange(y.size) + half - 0.5))
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-5)  # achieved 2.7e-6


def test_bad_arguments():
    with pytest.raises(ModelError, match="cutoff: must be in"):
        lowpass_kernel(600.0, 1000.0)
    with pytest.raises(ModelError, match="needs 3 samples, the log has 2"):
        zero_phase_fir(np.zeros(2), np.full(3, 1 / 3))
