"""A patient's motor preference map fitted to a session's (θ, score) pairs (paper III-B).

**The map drawn** is the paper's quadratic (eq. 9), fitted by ordinary least squares to the
pairs as recorded, each score with the θ applied on its reach::

    u(θ) = λ0 θ² + λ1 θ + λ2 = λ·[θ², θ, 1]        (a maximum when λ0 < 0)
    λ̂ = argmin Σ (J_i − λ·x_i)²,   Σ_λ = σ̂² (XᵀX)⁻¹,   σ̂² = Σ r_i² / (n − 3)
    band(θ) = u(θ) ± t · √(x(θ)ᵀ Σ_λ x(θ))                           band of the mean map

with t the two-sided Student-t quantile at `confidence` on n − 3 degrees of freedom;
`curvature_z` = λ̂0 / SE(λ̂0) is the verdict's test for a convex map.

**The optimum θ* and its interval** (`Optimum`) are not read off that curve: a session is
not the static experiment the curve assumes, and three things make its vertex's textbook
interval too narrow (measured in docs/measurements.md, "The report map's interval"):

1. *The lag.* A patient's score may show the θ of the same reach (relative degree 0, as
   most real sessions do) or of the reach before (1, the paper's grey-box patient, whose
   map fitted against the same reach's θ is biased toward where θ came from). Both are
   fitted, to the same reaches 2..n, the score against θ_{i−d}. And the adaptation may
   show only part of the map at once: subject A's score shows 84 % of it at the reach
   before and the rest over the reaches before that (its Φ, Γ), and a fit against θ_{i−1}
   alone puts the vertex of A's noise-free session 0.002 low. Each lag is also fitted
   through the responses (γ, p) of `RESPONSES`, a share γ of the map at θ_{i−d} and the
   rest through a first-order lag of pole p::

       x̃_i = γ x(θ_{i−d}) + (1 − γ) r_i,   r_i = p r_{i−1} + (1 − p) x(θ_{i−d−1})

   (x = [θ², θ, 1], r before the first reach at θ₀'s: a patient arrives practised), each
   with the same three map coefficients, so that the evidence, not the count of
   coefficients, chooses between them (A's noise-free session: 0.00004 high).
2. *Learning.* A patient who is still learning the task scores worse on the first reaches
   whatever θ; while θ walks from θ₀ toward θ* that reads as a slope in θ. Each lag is
   fitted with and without learning terms e_i·[θ², θ, 1], e_i = exp(−(i − 1)/τ), τ =
   `LEARNING_DECAY` reaches (a map scaled by a factor that decays); the learnt map is the
   first three coefficients.
3. *Noise that grows with the cost*, and a map that is not a parabola. The covariance of
   each fit is the heteroscedasticity-robust sandwich (HC2, MacKinnon & White 1985):
   (XᵀX)⁻¹ Xᵀ diag(r_i²/(1 − h_ii)) X (XᵀX)⁻¹, which needs no model of the noise and is
   also the right covariance of the best-fitting quadratic when the map is not one. Its
   t quantile is on Bell and McCaffrey's degrees of freedom (Imbens & Kolesár 2016), the
   number of residuals the variance of θ* effectively rests on: 10–80 in a closed-loop
   session of 150 reaches, where a few reaches far from θ* carry the curvature, against
   n − 3 for a textbook fit (whose t would make the interval too short there).

The eight fits k (two lags, two responses, with and without learning terms) are averaged
by their evidence, w_k ∝ exp(−BIC_k/2), BIC_k = m ln(RSS_k/m) + p_k ln m, with the
unconditional covariance of the averaged coefficients (Buckland, Burnham & Augustin 1997),
which adds the fits' disagreement to their own uncertainty::

    λ̄ = Σ w_k λ_k,   Σ̄ = Σ w_k (Σ_k + (λ_k − λ̄)(λ_k − λ̄)ᵀ),   θ* = −λ̄1 / (2 λ̄0)

The interval is Fieller's for the ratio, the θ where the averaged map's slope is not
significantly different from 0, {θ : (2λ̄0 θ + λ̄1)² ≤ t² gᵀ Σ̄ g, g = (2θ, 1, 0)}: exact
for a ratio of normal estimates where the delta method's symmetric interval is not (it is
longer on the flatter side), and bounded exactly when λ̄0 is more than t standard errors
below 0 (`Optimum.curvature_z` < −t); otherwise θ* is reported without an interval, as
undetermined. t is on the fits' evidence-weighted degrees of freedom (`_Fit.dof`).

*The shape checks.* A real map is a bathtub, flat-bottomed and asymmetric, whose
best-fitting parabola has its vertex pulled toward the shallower wall. Two checks estimate
that pull: the same fits refitted near θ* (each reach weighted by a Gaussian kernel of sd
`SHAPE_BANDWIDTH` in θ around θ*, cut to the θ applied), and the same fits with a cubic
term (an asymmetric map; its maximum nearest θ*), both keeping the weights w_k. On a true
parabola either vertex θ*_c differs from θ* by noise only, Var(θ*_c − θ*) ≈ Var(θ*_c) −
Var(θ*) (the parabola's fit being the efficient one: Hausman 1978), so each squared bias is
estimated as b_c² = max((θ*_c − θ*)² − (SE_c² − SE²), 0); b is the larger of the two, and
each side of the interval is widened to √(side² + (t b)²). A map where a check finds no
maximum gives no interval (undetermined: the data cannot say whether the parabola holds).

=====================  ============  =================================================
symbol                 unit          meaning
=====================  ============  =================================================
θ                      —             synergy applied on a reach
J                      score         that reach's score
λ = (λ0, λ1, λ2)       score/θ², …   map coefficients
σ̂                      score         residual standard deviation of the map drawn
θ*                     —             the optimum, the best synergy the data show
b                      —             the shape checks' bias estimate
=====================  ============  =================================================

What it assumes and where it breaks: one optimum, the lag 0 or 1 reach and one of the
responses (an adaptation slower still is part of the noise: its residuals are correlated,
which the sandwich does not see), the learning roughly exponential within the first few τ
reaches, and a session whose θ reached around θ* (the kernel sees about ±0.3 of it). A
closed-loop session is not a fixed design (its θ follow its own past scores), but on subject
A's sessions of the default the right fit (lag 1, through the response) is unbiased all the
same (a mean 0.0003 high over 200 sessions; on the same θ paths scored without noise, 0.0001
low): what the average keeps is the weight the noise gives the fits at lag 0, whose vertex
(without learning terms) lies 0.021–0.032 high there (θ* a mean 0.007 high, 0.3 of its sd).
A session that only walked up one wall extrapolates; the report says so. On a strongly
asymmetric bathtub both checks are pulled the same way as the parabola, only less, so b can
understate the bias: on the realistic family the interval covers θ* in 84–90 % of the
default's sessions given one, not 95 %, and says "undetermined" in 21–36 % of them. Failed
reaches are left out before the pairs are made, so a lag of 1 pairs a score with the θ of
the scored reach before it. An optimum needs `MIN_OPTIMUM_REACHES`. Closed form: a report
prints the same numbers twice.
"""

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from scipy import stats

MIN_REACHES = 4
"""Fewest scored reaches with a fit: three coefficients, and one residual for σ̂."""
MIN_OPTIMUM_REACHES = 7
"""Fewest scored reaches with an optimum: the refits use reaches 2..n, at least two a
coefficient (the learning terms' fits enter from 13)."""
RESPONSES = ((1.0, 0.0), (0.8, 0.5))
"""(γ, p) of the adaptation responses fitted: all of the map at the lag, or 0.8 of it and the
rest through a first-order lag of pole 0.5."""
LEARNING_DECAY = 8.0
"""τ, reaches: the decay of the learning terms."""
SHAPE_BANDWIDTH = 0.15
"""θ units: the sd of the shape check's kernel around θ*."""
_ROUNDING = 1e-10
"""Relative to the scores' spread: residuals below it are rounding error."""
_LEVERAGE_CAP = 1 - 1e-9
"""A reach that alone fixes a coefficient (leverage 1) leaves no residual to robustify."""


@dataclasses.dataclass(frozen=True)
class Optimum:
    """θ*, its interval and what went into it (module doc)."""

    theta: float
    se: float
    """SE(θ*) by the delta method on Σ̄, for reading beside the interval."""
    interval: tuple[float, float] | None
    curvature_z: float
    """λ̄0 / SE(λ̄0) of the averaged fit (robust)."""
    shape_bias: float | None
    """b, θ units; None where the refit near θ* shows no maximum."""
    lag_weight: float
    """Evidence weight of relative degree 1 (0: the score shows the same reach's θ)."""
    learning_weight: float
    """Evidence weight of the fits with learning terms."""


@dataclasses.dataclass(frozen=True)
class PreferenceMap:
    """A fitted quadratic map, its uncertainty and the optimum the session shows."""

    lam: tuple[float, float, float]
    """λ̂ = (λ0, λ1, λ2) of the map drawn."""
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
    optimum: Optimum | None
    """None when the averaged map is not concave (no interior maximum), or with fewer than
    `MIN_OPTIMUM_REACHES`."""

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
        """λ0 / SE(λ0) of the map drawn: how many standard errors its curvature is below 0."""
        with np.errstate(divide="ignore", invalid="ignore"):  # a noise-free fit: ±inf
            return float(np.float64(self.lam[0]) / np.sqrt(self._cov[0, 0]))

    @property
    def theta_star(self) -> float | None:
        """θ*, None without an interior maximum."""
        return None if self.optimum is None else self.optimum.theta

    @property
    def theta_star_se(self) -> float | None:
        return None if self.optimum is None else self.optimum.se

    @property
    def theta_star_interval(self) -> tuple[float, float] | None:
        """θ*'s interval at `confidence`; None without an optimum or where it is undetermined."""
        return None if self.optimum is None else self.optimum.interval

    @property
    def _cov(self) -> np.ndarray:
        return np.array(self.covariance)


def _design(theta: np.ndarray | float) -> np.ndarray:
    theta = np.atleast_1d(np.asarray(theta, dtype=float))
    return np.column_stack([theta**2, theta, np.ones_like(theta)])


@dataclasses.dataclass(frozen=True)
class _Fit:
    lam: np.ndarray
    """The learnt map's coefficients (λ0, λ1, λ2; a cubic's c3, c2, c1, c0)."""
    covariance: np.ndarray
    """Their robust covariance."""
    bic: float
    lag: int
    """Relative degree: the score shows θ_{i−lag}."""
    response: tuple[float, float]
    """(γ, p): the share of the map the score shows at θ_{i−lag}, the pole of the rest."""
    learning: bool
    design: np.ndarray
    inverse_gram: np.ndarray
    leverage: np.ndarray

    def dof(self, gradient: np.ndarray) -> float:
        """Bell and McCaffrey's degrees of freedom of the HC2 variance of gradient·λ: how many
        residuals that variance rests on (few where a few reaches far from the rest carry
        the curvature, as in a session that settled near θ*)::

            a = X K ℓ,  d_i² = a_i² / (1 − h_ii),  ν = (Σ a_i²)² / (Σ d_i⁴ (1 − 2h_ii)
                                                              + tr((K Xᵀ D² X)²))
        """
        x, k, h = self.design, self.inverse_gram, self.leverage
        ell = np.zeros(x.shape[1])
        ell[:3] = gradient
        a = x @ (k @ ell)
        d2 = a * a / (1 - h)
        kb = k @ (x.T * d2) @ x
        return float(np.sum(a * a) ** 2 / (np.sum(d2 * d2 * (1 - 2 * h)) + np.trace(kb @ kb)))


def _robust_fit(
    x: np.ndarray,
    y: np.ndarray,
    lag: int,
    response: tuple[float, float],
    learning: bool,
    weight: np.ndarray | None = None,
    keep: int = 3,
) -> _Fit | None:
    """(Weighted) least squares with the HC2 sandwich, its first `keep` coefficients; None when
    the design is rank-deficient or has fewer reaches than twice its coefficients (a fit of
    few residuals wins any BIC)."""
    m, p = x.shape
    w = np.ones(m) if weight is None else weight
    xw = x * w[:, None]
    gram = x.T @ xw
    if m < 2 * p or np.linalg.matrix_rank(gram) < p:
        return None
    inverse = np.linalg.inv(gram)
    beta = inverse @ (xw.T @ y)
    residual = y - x @ beta
    leverage = np.minimum(np.einsum("ij,jk,ik->i", x, inverse, xw), _LEVERAGE_CAP)
    scaled = x * (w * residual / np.sqrt(1 - leverage))[:, None]
    covariance = inverse @ (scaled.T @ scaled) @ inverse
    # residuals at rounding error are no evidence: two exact fits tie
    rss = max(float(residual @ residual), m * (_ROUNDING * np.ptp(y)) ** 2, np.finfo(float).tiny)
    bic = m * np.log(rss / m) + p * np.log(m)
    head = slice(0, keep)
    return _Fit(
        beta[head],
        covariance[head, head],
        float(bic),
        lag,
        response,
        learning,
        x,
        inverse,
        leverage,
    )


def _seen(values: np.ndarray, lag: int, response: tuple[float, float]) -> np.ndarray:
    """What reaches 2..n show of per-reach `values` (columns): a share γ of those of reach
    i − lag, the rest through a first-order lag of pole p of those of reach i − lag − 1 and
    before (the reaches before the first at the first's values: a patient arrives practised)."""
    share, pole = response
    shown = values[1 - lag : len(values) - lag]
    if share == 1.0:
        return shown
    before = np.concatenate([values[:lag], values[: len(values) - 1 - lag]])
    rest, previous = np.empty_like(shown), values[0]
    for i, value in enumerate(before):
        previous = pole * previous + (1 - pole) * value
        rest[i] = previous
    return share * shown + (1 - share) * rest


def _designs(theta: np.ndarray) -> list[tuple[int, tuple[float, float], bool, np.ndarray]]:
    """(lag, response, learning, design) of the fits, on reaches 2..n."""
    n = len(theta)
    decay = np.exp(-np.arange(1, n) / LEARNING_DECAY)[:, None]
    out = []
    for lag in (0, 1):
        for response in RESPONSES:
            x = _seen(_design(theta), lag, response)
            out.append((lag, response, False, x))
            out.append((lag, response, True, np.column_stack([x, decay * x])))
    return out


def _average(fits: list[_Fit], weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """λ̄ and the unconditional covariance Σ̄ (module doc)."""
    lam = sum(w * f.lam for w, f in zip(weights, fits, strict=True))
    covariance = sum(
        w * (f.covariance + np.outer(f.lam - lam, f.lam - lam))
        for w, f in zip(weights, fits, strict=True)
    )
    return lam, covariance


def _vertex(lam: np.ndarray, covariance: np.ndarray) -> tuple[float, float] | None:
    """θ* and its delta-method SE; None unless concave."""
    l0, l1, _ = lam
    if l0 >= 0:
        return None
    g = np.array([l1 / (2 * l0**2), -1 / (2 * l0), 0.0])
    return float(-l1 / (2 * l0)), float(np.sqrt(g @ covariance @ g))


def _fieller(lam: np.ndarray, covariance: np.ndarray, t: float) -> tuple[float, float] | None:
    """{θ : (2λ0θ + λ1)² ≤ t² Var(2λ0θ + λ1)}, None where unbounded."""
    (l0, l1, _), v = lam, covariance
    a = 4 * (l0 * l0 - t * t * v[0, 0])
    b = 4 * (l0 * l1 - t * t * v[0, 1])
    c = l1 * l1 - t * t * v[1, 1]
    if l0 >= 0 or a <= 0:
        return None
    root = np.sqrt(max(b * b - 4 * a * c, 0.0))  # ≥ 0 whenever a > 0
    return float((-b - root) / (2 * a)), float((-b + root) / (2 * a))


def _evidence_weights(fits: list[_Fit]) -> np.ndarray:
    bic = np.array([f.bic for f in fits])
    weights = np.exp(-(bic - bic.min()) / 2)
    return weights / weights.sum()


def _local_vertex(
    theta: np.ndarray, y: np.ndarray, fits: list[_Fit], weights: np.ndarray, star: float
) -> tuple[float, float] | None:
    """θ* and its SE of the fits refitted near θ* (kernel-weighted): the flat-bottom check."""
    centre = float(np.clip(star, theta.min(), theta.max()))
    local = []
    for f in fits:
        shown = theta[1 - f.lag : len(theta) - f.lag]
        kernel = np.exp(-0.5 * ((shown - centre) / SHAPE_BANDWIDTH) ** 2)
        local.append(_robust_fit(f.design, y, f.lag, f.response, f.learning, kernel))
    if any(f is None for f in local):
        return None
    return _vertex(*_average(local, weights))


def _cubic_vertex(
    theta: np.ndarray, y: np.ndarray, fits: list[_Fit], weights: np.ndarray, star: float
) -> tuple[float, float] | None:
    """The maximum nearest θ* of the fits with a cubic term, and its SE: the asymmetry check.

    In x = θ − θ*, u = c3 x³ + c2 x² + c1 x + c0; its maximum solves u′ = 3c3 x² + 2c2 x + c1
    = 0 with u″ = 6c3 x + 2c2 < 0; by the implicit function ∂x/∂c = −(3x², 2x, 1, 0) / u″.
    """
    cubic = []
    for f in fits:
        x = theta - star
        powers = _seen(np.column_stack([x**3, x**2, x, np.ones_like(x)]), f.lag, f.response)
        columns = np.column_stack([powers, f.design[:, 3:]])
        cubic.append(_robust_fit(columns, y, f.lag, f.response, f.learning, keep=4))
    if any(f is None for f in cubic):
        return None
    c, covariance = _average(cubic, weights)
    c3, c2, c1, _ = c
    roots = np.roots([3 * c3, 2 * c2, c1])
    peaks = [r.real for r in roots if abs(r.imag) < 1e-12 and 6 * c3 * r.real + 2 * c2 < 0]
    if not peaks:
        return None
    x = min(peaks, key=abs)
    gradient = -np.array([3 * x * x, 2 * x, 1.0, 0.0]) / (6 * c3 * x + 2 * c2)
    return star + float(x), float(np.sqrt(gradient @ covariance @ gradient))


def _shape_bias(
    theta: np.ndarray, y: np.ndarray, fits: list[_Fit], weights: np.ndarray, star: float, se: float
) -> float | None:
    """b: the larger move of θ* under the two shape checks, less its noise (module doc);
    None where either shows no maximum."""
    bias = []
    for check in (_local_vertex, _cubic_vertex):
        vertex = check(theta, y, fits, weights, star)
        if vertex is None:
            return None
        move, check_se = vertex[0] - star, vertex[1]
        bias.append(math.sqrt(max(move * move - max(check_se**2 - se**2, 0.0), 0.0)))
    return max(bias)


def _optimum(theta: np.ndarray, score: np.ndarray, confidence: float) -> Optimum | None:
    y = score[1:]
    candidates = (_robust_fit(x, y, *rest) for *rest, x in _designs(theta))
    fits = [f for f in candidates if f is not None]
    if not fits:
        return None
    weights = _evidence_weights(fits)
    lam, covariance = _average(fits, weights)
    vertex = _vertex(lam, covariance)
    if vertex is None:
        return None
    star, se = vertex
    gradient = np.array([lam[1] / (2 * lam[0] ** 2), -1 / (2 * lam[0]), 0.0])
    t = float(stats.t.ppf(0.5 + confidence / 2, weights @ [f.dof(gradient) for f in fits]))
    bias = _shape_bias(theta, y, fits, weights, star, se)
    interval = _fieller(lam, covariance, t)
    if interval is not None and bias is not None:
        low, high, widen = *interval, t * bias
        interval = (star - math.hypot(star - low, widen), star + math.hypot(high - star, widen))
    else:
        interval = None
    with np.errstate(divide="ignore", invalid="ignore"):  # a noise-free fit: ±inf
        curvature_z = float(np.float64(lam[0]) / np.sqrt(covariance[0, 0]))
    return Optimum(
        theta=star,
        se=se,
        interval=interval,
        curvature_z=curvature_z,
        shape_bias=bias,
        lag_weight=float(sum(w for w, f in zip(weights, fits, strict=True) if f.lag == 1)),
        learning_weight=float(sum(w for w, f in zip(weights, fits, strict=True) if f.learning)),
    )


def fit(
    theta: Sequence[float] | np.ndarray,
    score: Sequence[float] | np.ndarray,
    confidence: float = 0.95,
) -> PreferenceMap | None:
    """The map of (θ_i, J_i) and its optimum; None when the data cannot fix a parabola.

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
        optimum=_optimum(theta, score, confidence),
    )
