"""Image error metrics against a reference (numpy, linear RGB images of shape (H, W, 3)).

* relMSE = mean((x - r)^2 / (r^2 + 0.01))
* MAE    = mean(|x - r|)
* SMAPE  = mean(2 |x - r| / (|x| + |r| + 0.01))
* PSNR   = 10 log10(1 / MSE) of both images clipped to [0, 1] (dB; inf when equal)
* FLIP   = NVIDIA's FLIP (HDR mode) when the ``flip_evaluator`` package is installed.

A reference made by Monte Carlo has noise of its own, which adds to every error measured
against it; :func:`reference_noise` estimates that share from two independent halves.
"""

import math

import numpy as np

METRICS = ('relmse', 'mae', 'smape', 'psnr', 'flip')


def _pair(x, ref):
    x, ref = np.asarray(x, np.float64), np.asarray(ref, np.float64)
    if x.shape != ref.shape:
        raise ValueError(f'mi_pcb: image shape {x.shape} differs from reference {ref.shape}')
    return x, ref


def relmse(x, ref):
    x, ref = _pair(x, ref)
    return float(np.mean((x - ref) ** 2 / (ref ** 2 + 0.01)))


def reference_noise(half_a, half_b):
    """The relMSE that the noise of the reference ``(half_a + half_b) / 2`` adds to any
    image's relMSE against it, from two independent halves of equal sample counts.

    Each pixel's variance of the mean is E[(a - b)^2] / 4, so this is
    mean(((a - b) / 2)^2 / (r^2 + 0.01)): an image's expected relMSE against the
    reference is its own plus this, and differences below it are not resolved."""
    a, b = _pair(half_a, half_b)
    ref = (a + b) / 2
    return float(np.mean(((a - b) / 2) ** 2 / (ref ** 2 + 0.01)))


def mae(x, ref):
    x, ref = _pair(x, ref)
    return float(np.mean(np.abs(x - ref)))


def smape(x, ref):
    x, ref = _pair(x, ref)
    return float(np.mean(2 * np.abs(x - ref) / (np.abs(x) + np.abs(ref) + 0.01)))


def psnr(x, ref):
    x, ref = _pair(x, ref)
    mse = float(np.mean((np.clip(x, 0, 1) - np.clip(ref, 0, 1)) ** 2))
    return math.inf if mse == 0 else 10 * math.log10(1.0 / mse)


def flip(x, ref):
    """HDR-FLIP mean, or None without the ``flip_evaluator`` package."""
    try:
        import flip_evaluator
    except ImportError:
        return None
    x, ref = _pair(x, ref)
    value = flip_evaluator.evaluate(ref.astype(np.float32), x.astype(np.float32), 'HDR')
    return float(value[1])


def all_metrics(x, ref):
    """Every metric as a dict (FLIP None when unavailable)."""
    return {name: globals()[name](x, ref) for name in METRICS}
