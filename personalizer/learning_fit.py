"""A local quadratic whose learning factor is fitted: a patient who learns is one map, scaled.

A patient who learns the task costs L_i times the learnt cost at reach i, whatever θ (the
factor falls from 3–20 to 1 over the first 20–40 reaches), and the noise grows with the cost.
Read as an additive model (a slope, or free learning terms) the early reaches say nothing of
θ*; read as one map scaled by L_i they say as much as the late ones. Near the centre θ_c::

    y_i = a + b e_i + L_i (g x_i + q x_i²),   L_i = 1 + λ e_i,   e_i = exp(−(i − 1)/τ)
    x_i = θ_{i−d} − θ_c,   w_i = K((θ_{i−d} − θ_c)/h) / L_i^(2α),   K(u) = exp(−u²/2)

(y in the session's unit S, relative to its first score, as in `bayes_quadratic`: a and b
take up the score's offset and the learnt level, so scale and offset change nothing). For
each λ in ``learning_factors``, τ in ``learning_decays`` and relative degree d = 0 or 1 the
model is linear in (a, b, g, q), fitted by weighted least squares; λ = 0 (no learning, b
dropped) is the stationary patient, a special case rather than a second model. The fit with
the best kernel-weighted Gaussian likelihood less ½ P ln Σ K (P: 3 coefficients without
learning, 6 with: a, b, g, q, λ, τ) gives θ̂ = θ_c − g/2q, where q is negative by more than
``sure_local`` sds and the vertex lies within 2h of θ_c. Its sd is the delta method's on
the sandwich covariance of (g, q). The likelihood ratio of the best learning fit to the best
stationary one is the fit's own evidence that the patient learns.

The noise power α (``noise_power``: sd ∝ cost^α) is the one the real sweeps show (0.6–0.9).
"""

import dataclasses
import functools
import itertools
from typing import ClassVar

import numpy as np

from personalizer import base
from personalizer.bayes_local import sure_vertex


@dataclasses.dataclass(frozen=True)
class LearningFitSettings:
    """The learning fit's settings (mixed into a personalizer's)."""

    learning_bandwidth: float = 0.2
    """h, θ units: the kernel's sd around the centre."""
    learning_factors: tuple[float, ...] = (0.0, 1.0, 3.0, 7.0, 15.0, 30.0)
    """λ: the candidate learning factors (L_1 − 1); 0 is a patient who does not learn."""
    learning_decays: tuple[float, ...] = (4.0, 8.0, 16.0)
    """τ, reaches: the candidate decays of the learning."""
    noise_power: float = 0.75
    """α: the noise sd taken as growing with the learning factor's power α."""
    learning_sure: float = 3.0
    """Sds by which the curvature must be negative for an estimate."""

    BOUNDS: ClassVar[base.Bounds] = {
        "learning_bandwidth": (0.01, 10.0),
        "learning_factors": (0.0, 1000.0),
        "learning_decays": (0.1, 1000.0),
        "noise_power": (0.0, 2.0),
        "learning_sure": (0.0, 100.0),
    }


_RIDGE = 1e-6 * np.eye(4)
_FAMILY = np.array([[0, 1, 3, 3], [1, 2, 4, 4], [3, 4, 5, 5], [3, 4, 5, 5]])
_POWER = np.array([[0, 0, 1, 2], [0, 0, 1, 2], [1, 1, 2, 3], [2, 2, 3, 4]])
"""The sum of regressor a times b, (1, e, L x, L x²), is the moment of x to the power
_POWER[a, b] weighted by w times the family _FAMILY[a, b] of (1, e, e², L, e L, L²)."""
_RIGHT = (np.array([0, 1, 3, 3]), np.array([5, 5, 6, 7]))
"""The same for regressor a times y (the powers 5, 6, 7: y, y x, y x²)."""


@functools.lru_cache(maxsize=64)
def _grid(factors: tuple[float, ...], decays: tuple[float, ...], power: float, m: int):
    """Per candidate F (λ, τ): e_i, L_i, 1/L_i^(2α) and its log (F, m) each, the families
    (1, e, e², L, e L, L²) (F, 6, m), the mask of its regressors and of their products
    (F, 4), (F, 4, 4), its number of parameters (F,) and whether it learns (F,)."""
    pairs = [(lam, tau) for lam, tau in itertools.product(factors, decays) if lam > 0]
    pairs = [(0.0, decays[0]), *pairs] if 0.0 in factors else pairs
    lam = np.array([p[0] for p in pairs])[:, None]
    decay = np.exp(-np.arange(m)[None, :] / np.array([p[1] for p in pairs])[:, None])
    factor = 1 + lam * decay
    families = np.stack(
        [np.ones_like(decay), decay, decay**2, factor, decay * factor, factor**2], 1
    )
    learns = lam[:, 0] > 0
    mask = np.where(learns[:, None], 1.0, np.array([1.0, 0.0, 1.0, 1.0]))
    count = np.where(learns, 6.0, 3.0)
    precision = factor ** (-2 * power)
    fixed = (
        decay,
        factor,
        precision,
        np.log(precision),
        families,
        mask,
        mask[:, :, None] * mask[:, None, :],
        count,
        learns,
    )
    for a in fixed:
        a.flags.writeable = False
    return fixed


def _sums(weight: np.ndarray, families: np.ndarray, powers: np.ndarray) -> np.ndarray:
    """Σ_i weight_i family_i powers_i: (n, D, F, 6, P) from weight (n, D, F, m), the
    families (F, 6, m) and powers (n, D, m, P)."""
    return (weight[..., None, :] * families) @ powers[:, :, None]


def learning_estimates(
    settings: LearningFitSettings, centre: np.ndarray, thetas: np.ndarray, y: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """θ̂ and its sd, (n,) each, NaN where no fit shows a sure maximum near the centre, and
    the log likelihood ratio of the best learning fit to the best stationary one (module
    doc), from the reaches' θ (n, m) and y (n, m), the oldest first.

    Every sum over the reaches (the normal matrices, the right-hand sides, the sandwich's
    middle) is a weighted moment of x: one matrix product for all 2 × F fits."""
    n, m = thetas.shape
    h = settings.learning_bandwidth
    decay, factor, precision, log_precision, families, mask, outer, count, learns = _grid(
        settings.learning_factors, settings.learning_decays, settings.noise_power, m
    )
    x = np.empty((n, 2, m))
    x[:, 0] = thetas
    x[:, 1, :1], x[:, 1, 1:] = thetas[:, :1], thetas[:, :-1]
    x -= centre[:, None, None]
    powers = np.empty((n, 2, m, 8))
    powers[..., 0] = 1.0
    for k in range(1, 5):
        np.multiply(powers[..., k - 1], x, out=powers[..., k])
    powers[..., 5:] = powers[..., :3] * y[:, None, :, None]
    kernel = np.exp(-0.5 * (x / h) ** 2)  # (n, D, m)
    w = kernel[:, :, None, :] * precision  # (n, D, F, m)
    sums = _sums(w, families, powers)
    gram = sums[..., _FAMILY, _POWER] * outer + _RIDGE
    inverse = np.linalg.inv(gram)
    rhs = sums[..., _RIGHT[0], _RIGHT[1]] * mask
    beta = (inverse @ rhs[..., None])[..., 0]  # (n, D, F, 4)
    b = beta[..., None]
    fitted = (
        b[..., 0, :]
        + b[..., 1, :] * decay
        + factor * x[:, :, None] * (b[..., 2, :] + b[..., 3, :] * x[:, :, None])
    )
    residual = y[:, None, None, :] - fitted  # (n, D, F, m)
    total = np.maximum(np.sum(kernel, axis=-1), 1.0)[..., None]  # (n, D, 1)
    squares = np.sum(w * residual * residual, axis=-1)
    sigma2 = squares / np.maximum(total - count, 1.0)
    fit = np.log(sigma2) * total[..., 0:1] - kernel @ log_precision.T + squares / sigma2
    fit = -0.5 * fit - 0.5 * count * np.log(total)
    middle = _sums((w * residual) ** 2, families, powers[..., :5])[..., _FAMILY, _POWER] * outer
    rows = inverse[..., 2:, :]
    covariance = rows @ middle @ np.swapaxes(rows, -1, -2)
    ratio, var, sure = sure_vertex(
        beta[..., 2], beta[..., 3], covariance, settings.learning_sure, h
    )
    # the best sure fit of each session, the first of equals (d = 0 before 1)
    chosen = np.where(sure, fit, -np.inf).reshape(n, -1)
    best = np.arange(n), chosen.argmax(axis=-1)
    found = chosen[best] > -np.inf
    move, spread_hat = ratio.reshape(n, -1)[best], var.reshape(n, -1)[best]
    theta_hat = np.where(found, centre - 0.5 * move, np.nan)
    sd = np.where(found, np.sqrt(np.maximum(spread_hat, 0.0)), np.nan)
    learner = np.where(learns, fit, -np.inf).max(axis=(1, 2))
    still = np.where(learns, -np.inf, fit).max(axis=(1, 2))
    return theta_hat, sd, learner - still
