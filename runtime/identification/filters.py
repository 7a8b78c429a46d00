"""The zero-phase low-pass of a measured log: a Kaiser-windowed sinc FIR (`lowpass_kernel`)
applied in one pass with its delay removed (`zero_phase_fir`), and the motion's bandwidth
that sets its default cut-off (`trajectory_bandwidth`).

Not a forward-backward filter (scipy.signal.filtfilt, which squares the magnitude response
and pads the ends): the kernel is symmetric, so a single pass is already linear-phase, and
taking the output (m - 1) / 2 samples later makes it zero-phase. Only the samples where the
whole kernel fits are kept, so no edge is invented. tests/test_filters.py checks both against
scipy.signal (lfilter, convolve, freqz, kaiserord).
"""

from __future__ import annotations

import math

import numpy as np

from ..model import ModelError

#: Kaiser-window FIR: stop-band attenuation (dB) and transition width (fraction of f_c).
FILTER_ATTENUATION_DB = 100.0
FILTER_TRANSITION = 1.0


def lowpass_kernel(cutoff: float, rate: float, offset: float = 0.0) -> np.ndarray:
    """A symmetric FIR low-pass, a Kaiser-windowed sinc (scipy.signal.firwin's design).

    Cut-off `cutoff` Hz (gain 0.5) at the sampling rate `rate` Hz, a transition band
    ``FILTER_TRANSITION * cutoff`` wide around it, unit DC gain; its length and window are
    Kaiser's formulas for ``FILTER_ATTENUATION_DB`` of stop-band attenuation, which they
    reach to about 1.5 dB (measured 98.5 dB: pass-band ripple and stop-band gain below
    1.5e-5). Symmetric, so linear-phase; `zero_phase_fir` removes the delay.

    Parameters
    ----------
    cutoff : float
        Cut-off frequency (Hz), in (0, rate / 2).
    rate : float
        Sampling rate (Hz).
    offset : float, optional
        Evaluates the interpolating kernel off the sample grid (in samples): filtering with
        offset o gives the filtered signal at fractional index k - o (used to centre a force
        held over each sample interval).

    Returns
    -------
    ndarray, shape (m,)
        The kernel, m odd.

    Raises
    ------
    ModelError
        If `cutoff` is not in (0, rate / 2).

    Examples
    --------
    >>> from prm_sync.identification import lowpass_kernel
    >>> h = lowpass_kernel(10.0, 1000.0)
    >>> h.size % 2, round(float(h.sum()), 12)
    (1, 1.0)
    """
    if not (0 < cutoff < rate / 2):
        raise ModelError(f"cutoff: must be in (0, {rate / 2:g}) Hz (half the sampling rate "
                         f"{rate:g} Hz), got {cutoff!r}")
    a = FILTER_ATTENUATION_DB
    width = 2 * math.pi * FILTER_TRANSITION * cutoff / rate
    n = int(math.ceil((a - 8) / (2.285 * width))) | 1
    x = np.arange(n) - (n - 1) / 2 - offset
    h = 2 * cutoff / rate * np.sinc(2 * cutoff / rate * x) * np.kaiser(n, 0.1102 * (a - 8.7))
    kernel: np.ndarray = h / h.sum()
    return kernel


def zero_phase_fir(x: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Filter along axis 0 by an FIR, in one pass, its delay removed, where the kernel fits.

    ``y[j] = sum_k h[k] x[j + m - 1 - k]``: the 'valid' part of the convolution of x with h
    (computed by FFT), i.e. ``scipy.signal.lfilter(h, 1, x, axis=0)[m - 1:]``. For a symmetric
    h of odd length m (`lowpass_kernel`) the filter is linear-phase with a delay of
    (m - 1) / 2 samples, and reading y[j] as the value at sample ``j + (m - 1) // 2`` removes
    it: zero phase, magnitude response abs(H). This is a single pass, not a forward-backward
    filter like scipy.signal.filtfilt (whose response is abs(H)^2, and which pads the ends):
    the first and last (m - 1) / 2 samples, where the kernel does not fit, are dropped.

    Parameters
    ----------
    x : ndarray, shape (n, ...)
        The signal.
    h : ndarray, shape (m,)
        The kernel (`lowpass_kernel`), m <= n.

    Returns
    -------
    ndarray, shape (n - m + 1, ...)
        Sample j is aligned with ``x[j + (m - 1) // 2]`` (for a kernel made with an offset o,
        with the fractional index ``j + (m - 1) // 2 - o``).

    Raises
    ------
    ModelError
        If the signal is shorter than the kernel.

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.identification import zero_phase_fir
    >>> zero_phase_fir(np.ones((10, 2)), np.full(3, 1 / 3)).round(12)[:2]
    array([[1., 1.],
           [1., 1.]])
    >>> zero_phase_fir(np.arange(6.0), np.array([0.25, 0.5, 0.25]))   # a ramp stays in place
    array([1., 2., 3., 4.])
    """
    n, m = x.shape[0], h.size
    if n < m:
        raise ModelError(f"the filter needs {m} samples, the log has {n}")
    flat = x.reshape(n, -1)
    size = 1 << int(math.ceil(math.log2(n + m - 1)))
    y = np.fft.irfft(np.fft.rfft(flat, size, axis=0) * np.fft.rfft(h, size)[:, None], size,
                     axis=0)
    return y[m - 1:n].reshape((n - m + 1,) + x.shape[1:])


def trajectory_bandwidth(t: np.ndarray, X: np.ndarray) -> float:
    """The motion's bandwidth (Hz), for the default cut-off.

    The highest frequency at which the power spectrum of a coordinate of X (detrended, Hann
    window) exceeds both 1e-6 of its peak and 1000 times its noise floor (the median over the
    upper half of the frequencies); the largest over the coordinates.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Times (s), at a constant rate.
    X : ndarray, shape (n, n_x)
        Poses (the task coordinates, e.g. m, rad).

    Returns
    -------
    float

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.identification import trajectory_bandwidth
    >>> t = np.arange(2000) * 1e-3
    >>> X = np.column_stack([np.sin(2 * np.pi * 2 * t)] * 3)
    >>> 2.0 <= trajectory_bandwidth(t, X) < 3.0
    True
    """
    dt = float(np.median(np.diff(t)))
    n = len(t)
    x = X - X.mean(axis=0)
    x = x - np.outer(np.linspace(-0.5, 0.5, n), x[-1] - x[0])
    spec = np.abs(np.fft.rfft(x * np.hanning(n)[:, None], axis=0)) ** 2
    f = np.fft.rfftfreq(n, dt)
    band = float(f[min(1, len(f) - 1)])
    for j in range(spec.shape[1]):
        p = spec[:, j]
        if not np.any(p > 0):
            continue
        floor = float(np.median(p[len(p) // 2:]))
        above = np.flatnonzero(p > max(1e-6 * float(p.max()), 1e3 * floor))
        if above.size:
            band = max(band, float(f[above[-1]]))
    return band
