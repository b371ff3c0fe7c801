"""How much the correlation of a view's samples along the rod inflates what they fix.

Used by the image fit (`rodload.vision._image_fit`) to weight each view.
"""

from __future__ import annotations

import numpy as np

SOKAL_C = 5.0
"""Sokal's window constant of `variance_inflation` (the window reaches this many times the
correlation time)."""


def variance_inflation(residuals: np.ndarray, where: np.ndarray) -> float:
    """How much correlation along the rod inflates the variance of what the samples fix.

    The residuals (n,) [px], put in order along the curve (`where`, the feet's curve
    parameter), have the autocorrelation rho_k; a smooth function of the samples (a mean,
    a low-order fit: the wrench) has its variance multiplied by the integrated
    autocorrelation time tau = 1 + 2 sum_{k=1..M} rho_k. The window M is Sokal's: the
    smallest M with M >= SOKAL_C tau(M) (so that a slowly varying error, such as a
    silhouette's edge quantisation, is summed over its whole reach; an independent noise
    gives M = SOKAL_C), at most n / 4. At least 1.

    References
    ----------
    Sokal, Monte Carlo methods in statistical mechanics (1997), section 3; the same estimator
    as emcee's `integrated_time`.
    """
    n = len(residuals)
    if n < 8 * SOKAL_C:
        return 1.0
    r = residuals[np.argsort(where, kind="stable")]
    r = r - r.mean()
    # the autocorrelation by FFT (zero-padded: no wrap-around)
    size = 1 << int(2 * n - 1).bit_length()
    spectrum = np.fft.rfft(r, size)
    acf = np.fft.irfft(spectrum * np.conj(spectrum), size)[:n]
    if not acf[0] > 0:
        return 1.0
    acf /= acf[0]
    tau = 2.0 * np.cumsum(acf) - 1.0
    lags = np.arange(n)
    ok = (lags >= SOKAL_C * tau) & (lags <= n // 4)
    m = int(np.argmax(ok)) if np.any(ok) else n // 4
    return max(1.0, float(tau[m]))
