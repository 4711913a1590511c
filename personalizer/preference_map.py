"""A patient's motor preference map fitted to a session's (θ, score) pairs (paper III-B).

The map is the paper's quadratic (eq. 9), fitted by ordinary least squares::

    u(θ) = λ0 θ² + λ1 θ + λ2 = λ·[θ², θ, 1]        θ* = −λ1 / (2 λ0)   (a maximum when λ0 < 0)

    λ̂ = argmin Σ (J_i − λ·x_i)²,   x_i = [θ_i², θ_i, 1]             least squares
    Σ_λ = σ̂² (XᵀX)⁻¹,  σ̂² = Σ r_i² / (n − 3)                        parameter covariance
    band(θ) = u(θ) ± t · √(x(θ)ᵀ Σ_λ x(θ))                           band of the mean map
    SE(θ*) = √(gᵀ Σ_λ g),  g = ∂θ*/∂λ = [λ1/(2λ0²), −1/(2λ0), 0]     delta method
    θ* interval = θ* ± t · SE(θ*)

with t the two-sided Student-t quantile at `confidence` on n − 3 degrees of freedom.

=====================  ============  =================================================
symbol                 unit          meaning
=====================  ============  =================================================
θ                      —             synergy applied on a reach
J                      score         that reach's score
λ = (λ0, λ1, λ2)       score/θ², …   map coefficients
σ̂                      score         residual standard deviation
θ*                     —             the map's optimum, the best synergy it predicts
=====================  ============  =================================================

Choices, and what they mean for a reader of the fit:

1. *Pairs as recorded.* Each score is paired with the θ applied on its reach. The map the
   paper means is the *steady-state* one (identified from θ held for many reaches); a session
   moves θ every reach, so adaptation transients (the score lags θ) bias the fit a little
   towards where θ came from. The fit is evidence beside θ̂, not a replacement for it.
2. *Delta method, not bootstrap,* for the optimum's uncertainty: closed form, deterministic
   (a report must print the same numbers twice) and accurate while the curvature is well
   determined. It linearises θ* = −λ1/(2λ0) around λ̂, which fails as λ0 nears 0: there the
   exact (Fieller) interval for the ratio is unbounded, which happens exactly when λ0 is less
   than t standard errors below 0. So the interval is given only when `curvature_z` < −t;
   otherwise θ* is reported without one, as undetermined.
3. *No optimum* (`theta_star` None) when the fitted map is not concave (λ0 ≥ 0): the data
   then show no interior maximum, and saying so beats printing one.
"""

import dataclasses
from collections.abc import Sequence

import numpy as np
from scipy import stats

MIN_REACHES = 4
"""Fewest scored reaches with a fit: three coefficients, and one residual for σ̂."""


@dataclasses.dataclass(frozen=True)
class PreferenceMap:
    """A fitted quadratic map, its uncertainty and its optimum."""

    lam: tuple[float, float, float]
    """λ̂ = (λ0, λ1, λ2)."""
    covariance: tuple[tuple[float, ...], ...]
    """Σ_λ, 3×3."""
    residual_sd: float
    """σ̂, score units."""
    reaches: int
    """n, the pairs fitted."""
    theta_range: tuple[float, float]
    """The smallest and largest θ fitted: outside it the map is an extrapolation."""
    confidence: float
    """Of the band and the optimum's interval (0.95: 95 %)."""

    @property
    def t_quantile(self) -> float:
        return float(stats.t.ppf(0.5 + self.confidence / 2, self.reaches - 3))

    def value(self, theta: np.ndarray | float) -> np.ndarray:
        """u(θ)."""
        return _design(theta) @ np.array(self.lam)

    def band(self, theta: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """The confidence band (lower, upper) of the mean map u(θ)."""
        x = _design(theta)
        half = self.t_quantile * np.sqrt(np.einsum("ij,jk,ik->i", x, self._cov, x))
        u = x @ np.array(self.lam)
        return u - half, u + half

    @property
    def curvature_z(self) -> float:
        """λ0 / SE(λ0): how many standard errors the fitted curvature is below zero (if < 0)."""
        with np.errstate(divide="ignore", invalid="ignore"):  # a noise-free fit: ±inf
            return float(np.float64(self.lam[0]) / np.sqrt(self._cov[0, 0]))

    @property
    def theta_star(self) -> float | None:
        """θ* = −λ1 / (2λ0), None unless the map is concave."""
        l0, l1, _ = self.lam
        return -l1 / (2 * l0) if l0 < 0 else None

    @property
    def theta_star_se(self) -> float | None:
        """SE(θ*) by the delta method; None without an optimum."""
        if self.theta_star is None:
            return None
        l0, l1, _ = self.lam
        g = np.array([l1 / (2 * l0**2), -1 / (2 * l0), 0.0])
        return float(np.sqrt(g @ self._cov @ g))

    @property
    def theta_star_interval(self) -> tuple[float, float] | None:
        """θ* ± t·SE(θ*) at `confidence`; None without an optimum or while the curvature is
        not significantly below 0 (`curvature_z` ≥ −t: the interval would be unbounded)."""
        if self.theta_star is None or self.curvature_z >= -self.t_quantile:
            return None
        half = self.t_quantile * self.theta_star_se
        return self.theta_star - half, self.theta_star + half

    @property
    def _cov(self) -> np.ndarray:
        return np.array(self.covariance)


def _design(theta: np.ndarray | float) -> np.ndarray:
    theta = np.atleast_1d(np.asarray(theta, dtype=float))
    return np.column_stack([theta**2, theta, np.ones_like(theta)])


def fit(
    theta: Sequence[float] | np.ndarray,
    score: Sequence[float] | np.ndarray,
    confidence: float = 0.95,
) -> PreferenceMap | None:
    """The least-squares quadratic through (θ_i, J_i); None when the data cannot fix one.

    None with fewer than `MIN_REACHES` pairs or fewer than three distinct θ (the design then
    has rank < 3: a parabola is not determined).
    """
    theta = np.asarray(theta, dtype=float)
    score = np.asarray(score, dtype=float)
    if theta.shape != score.shape or theta.ndim != 1:
        raise ValueError("theta and score must be 1-D and of the same length")
    if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(score))):
        raise ValueError("theta and score must be finite")
    if len(theta) < MIN_REACHES or len(np.unique(theta)) < 3:
        return None
    x = _design(theta)
    lam, _, rank, _ = np.linalg.lstsq(x, score, rcond=None)
    if rank < 3:
        return None
    residuals = score - x @ lam
    residual_var = float(residuals @ residuals) / (len(theta) - 3)
    covariance = residual_var * np.linalg.inv(x.T @ x)
    return PreferenceMap(
        lam=tuple(float(v) for v in lam),
        covariance=tuple(tuple(float(v) for v in row) for row in covariance),
        residual_sd=float(np.sqrt(residual_var)),
        reaches=len(theta),
        theta_range=(float(theta.min()), float(theta.max())),
        confidence=confidence,
    )
