"""The reported sd made honest by the session's own misfit: wider where the model is wrong,
narrower where the noise has heavy tails.

The filters' sd of θ* (`bayes_evidence`) is what their model gives: a concave quadratic whose
optimum stays put (or walks by δ a reach), Student-t noise of one scale. A session that
breaks the model reports it too narrow: a θ* that moved leaves the estimate, which weighs the
whole session, behind the optimum the recent reaches show, and a lopsided map pulls the
vertex towards its shallower wall. A session whose noise has heavier tails than the
filter's ν reports it too wide: the Student-t weights make the estimate more precise than the
noise's variance says. Both are measured on the reaches the session made from reach
``misfit_from`` (40: a learner's learning is over) on, once there are ``misfit_reaches`` (20)
of them, with one kernel-weighted least squares around the estimate θ̂::

    y_i = a + b x_i + q x_i² + c x_i³ + t_i (a' + b' x_i),   x_i = θ_i − θ̂,
    w_i = K(x_i / h),   K(u) = exp(−u²/2),   t_i from −1 (the first reach read) to 0 (now)

(y in the session's unit S, as the filters read it). b is the map's slope at θ̂ now: the
cubic term takes up a lopsided map, the time terms a slope that changed during the session
(a drift, or a jump); where the model holds, b is 0 but for noise. D = −b / 2q̂ (q̂: the
filters' curvature, at least 0.5 S/θ² concave) is how far the optimum of the reaches lies
from θ̂, and S_D its sd by the delta method on the sandwich covariance of b (the residuals
themselves: no noise model). The variance becomes::

    sd'² = (r sd)² + k max(0, D² − c S_D²),     r = min(1, (κ_0 / κ)^g)

k = ``misfit_weight`` (2), c = ``misfit_allowance`` (1: the squared misfit beyond its own
variance, a method-of-moments excess), κ the kernel-weighted kurtosis of the fit's
residuals (3 for Gaussian noise; 6–9 with t₃ noise or failed reaches), κ_0 =
``tail_kurtosis`` (3.5) and g = ``tail_power`` (0.5): the Student-t scale's narrowing. Where
fewer than 12 reaches (kernel-weighted) lie near θ̂ the check says nothing. θ̂ is not moved;
sd' is what the session reports and what its Thompson targets are drawn with, so a session
whose model is wrong explores again (and a jumping θ* is found more often).

**Measured** on the tuning population (population seed 1, 100 people × 3 sessions, the
benchmark's figures: docs/measurements.md, "The default's sd: the misfit check"), 2-sd
coverage before → after: `drift` 35 → 61 %, `jump` 54 → 84 %, `asymmetric` 65 → 73 %,
`heavy-tails` 99 → 94 %, `outliers` 98 → 92 %, `flat-topped` 89 → 94 %, `stationary`
98 → 97 %, `realistic` 97 → 96 %, `realistic-warm` 94 → 91 %; within ±0.1 `jump` 40 →
55 %, `drift` 19 → 25 %, `stationary` 92.7 → 93.3 %, `realistic`, `-60`, `short` unchanged,
`heavy-tails` 98.0 → 96.3 %; the `converged` share of `stationary` 41 → 37 %, `realistic`
64 → 58 % (the median final sd of a `stationary` session 0.053 → 0.070). Measured and left:
c = 2 (kernel 0.2) keeps `stationary`'s converged share (41 %) but covers `drift` 51 %,
`jump` 76 %, `asymmetric` 68 %; c = 0.75 covers 65 / 87 / 78 % and leaves 34 % converged;
sd' shown but the targets drawn with the filters' sd leaves `jump` at 40 % within; the
narrowing shown only, not given to the targets, `heavy-tails` 97.0 % within. Counting every
misfit (c = 0, k = 8, the filters' sd × 0.4; computed on the last reach's state, the targets
unchanged) puts 13 of the 18 scenarios in 90–98 %, but only by widening every session: the
median sd of a `stationary` session 0.055 → 0.23, and hardly any verdict is confident.

**What it assumes, and where it breaks.** A θ* that moved by 0.3 changes the slope at θ̂ by
about the noise over the ±0.1 a settled session explores (a flat optimum: `bayes_quadratic`,
"Moving optima"), so S_D is about 0.1 θ units and the check sees only the larger misfits: a
drifting or jumping θ* is still reported too narrow in a sixth to a third of the sessions,
and an asymmetric map's vertex, biased towards the shallower wall by less than S_D, in a
quarter. The same noise makes |D| > S_D in about a third of the sessions whose model holds,
so their sd grows too (the converged share above). The kurtosis reads the realistic family's
right-skewed noise as slightly heavy-tailed (κ ≈ 4), narrowing its sd by a few per cent.
The check runs on the learning fit's refit reaches (every ``refit_every`` from
``refine_from``), the last one's result standing in between, from the first with
``misfit_reaches`` reaches read (reach 64 with the defaults): a session of 60 reaches or
fewer (`realistic-60`, `short`) keeps the filters' sd. A check costs one 6 × 6 weighted
least squares over the reaches read (0.12 ms of CPU for 110 of them).
"""

import dataclasses
import functools
from typing import ClassVar

import numpy as np

from personalizer import base

_LEAST_CURVATURE = 0.5
"""S/θ²: the least concavity by which a slope is turned into a distance (as the filters'
drift direction is)."""
_RIDGE = 1e-9 * np.eye(6)
"""Added to the normal matrix (units of S²): defined when θ barely moved."""
_LEAST_WEIGHT = 12.0
"""Reaches (kernel-weighted) near θ̂ below which the check says nothing: twice the fit's
coefficients."""
_SD_CAP = 1.6
"""θ units: the cap of an sd (the filters'); the added variance is at most its square."""


@dataclasses.dataclass(frozen=True)
class MisfitSettings:
    """The misfit check's settings (mixed into a personalizer's)."""

    misfit_from: int = 40
    """The first reach the check reads."""
    misfit_reaches: int = 20
    """Reaches from ``misfit_from`` on that it needs."""
    misfit_bandwidth: float = 0.3
    """h, θ units: the kernel's sd around θ̂."""
    misfit_weight: float = 2.0
    """k: the share of the squared misfit added to the variance."""
    misfit_allowance: float = 1.0
    """c: the squared sds of the misfit that its own noise explains."""
    tail_kurtosis: float = 3.5
    """κ_0: the residuals' kurtosis above which the sd is narrowed."""
    tail_power: float = 0.5
    """g: the narrowing's power of κ_0 / κ."""

    BOUNDS: ClassVar[base.Bounds] = {
        "misfit_from": (1, 100_000),
        "misfit_reaches": (6, 100_000),
        "misfit_bandwidth": (0.01, 10.0),
        "misfit_weight": (0.0, 100.0),
        "misfit_allowance": (0.0, 100.0),
        "tail_kurtosis": (1.0, 100.0),
        "tail_power": (0.0, 10.0),
    }


def first_read(settings: MisfitSettings, iteration: int, kept: int) -> int | None:
    """The column of the reaches kept (`kept` of them, the last one reach `iteration`) that
    the check reads from, None where it has too few."""
    start = max(0, settings.misfit_from - 1 - (iteration - kept))
    return start if kept - start >= settings.misfit_reaches else None


def measured(
    settings: MisfitSettings,
    theta_hat: np.ndarray,
    thetas: np.ndarray,
    y: np.ndarray,
    curvature: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The added variance k max(0, D² − c S_D²) and the factor r (module doc), (n,) each,
    from θ̂ (n,), the reaches read (their θ and y, (n, m), the oldest first) and the
    filters' curvature q̂ (n,, S/θ²)."""
    n, m = thetas.shape
    design = np.empty((n, m, 7))  # the six regressors, then y
    x = np.subtract(thetas, theta_hat[:, None], out=design[..., 1])
    design[..., 0] = 1.0
    np.multiply(x, x, out=design[..., 2])
    np.multiply(design[..., 2], x, out=design[..., 3])
    design[..., 4] = _times(m)
    np.multiply(design[..., 4], x, out=design[..., 5])
    design[..., 6] = y
    w = np.exp(-0.5 * (x / settings.misfit_bandwidth) ** 2)
    total = np.sum(w, axis=-1)
    weighted = np.swapaxes(design[..., :6] * w[..., None], 1, 2)  # (n, 6, m)
    with np.errstate(all="ignore"):
        sums = weighted @ design  # the normal matrix and the right-hand side
        inverse = np.linalg.inv(sums[..., :6] + _RIDGE)
        beta = (inverse @ sums[..., 6:])[..., 0]
        residual = y - (design[..., :6] @ beta[..., None])[..., 0]
        # b's sandwich variance: Σ_i (w_i r_i φ_i · row)², row b's row of the inverse
        spread = np.sum(((inverse[:, 1:2] @ weighted)[:, 0] * residual) ** 2, axis=-1)
        q = np.maximum(-curvature, _LEAST_CURVATURE)
        misfit = (beta[:, 1] / (2 * q)) ** 2 - settings.misfit_allowance * spread / (4 * q * q)
        added = settings.misfit_weight * np.maximum(misfit, 0.0)
        squares = residual * residual
        square = np.sum(w * squares, axis=-1)
        kurtosis = np.sum(w * squares * squares, axis=-1) * total / (square * square)
        factor = np.minimum(1.0, (settings.tail_kurtosis / kurtosis) ** settings.tail_power)
    ok = np.isfinite(added) & np.isfinite(factor) & (total >= _LEAST_WEIGHT)
    return np.where(ok, np.minimum(added, _SD_CAP**2), 0.0), np.where(ok, factor, 1.0)


@functools.lru_cache(maxsize=8)
def _times(m: int) -> np.ndarray:
    """t_i for `m` reaches read: from −1 (the first) to 0 (now)."""
    times = np.linspace(-1.0, 0.0, m)
    times.flags.writeable = False
    return times


def widened(sd: np.ndarray, added: np.ndarray, factor: np.ndarray) -> np.ndarray:
    """sd' = √((r sd)² + added), at most the cap of an sd."""
    return np.minimum(np.sqrt((factor * sd) ** 2 + added), _SD_CAP)
