"""A session's result: the recommended θ, its interval, and whether the evidence supports it.

The verdict is the one statement a clinician takes home, so it is stated only as strongly as
the session's own evidence allows:

- **not-found**: the data point outside what the session could learn. The estimate sits on
  the safe range's edge (the best θ may lie beyond it); or it lies outside the synergies the
  patient actually used, widened by at most the probe amplitude (a θ the patient never tried
  is never recommended as found); or the scores, fitted by the least-squares quadratic
  (`preference_map`), show a map with no interior optimum: convex, its curvature λ0 more than
  1.96 standard errors above 0. (A fit that is convex only within its noise, as a session
  kept near a known θ gives, says nothing either way; counting any λ0 ≥ 0 would call a quarter
  of warm-started sessions not-found.)
- **converged**: confident, not only settled, and not contradicted by the session's latest
  reaches. θ̂ has stayed within ±`settle_tolerance` of its final value over the last `window`
  scored reaches, the personalizer's own 95 % interval is no wider than
  ±`confident_half_width`, *and* the least-squares quadratic through the last `RECENT` scored
  reaches alone has a slope at θ̂ within `recent_z` standard errors of 0 (the thresholds of a
  `Rule`; `DEFAULT` is the product's). The last check reads the session, not the
  personalizer: an estimate left behind by an optimum that moved, on a map sharp enough for
  the recent scores to show it rising on one side, is not called converged however sure its
  sd. A personalizer that reports no uncertainty can settle but never be confident.
- **not-converged**: anything else (too few reaches, still moving, or still unsure).

The thresholds are set by their precision (of the sessions called converged, the share that
end within ±0.1 of θ*) and their recall (of the sessions that end there, the share called
converged), measured by `synergyfit benchmark --tune-verdict` on the tuning seeds of the
scenario suite (docs/verdict.md). Where the personalizer's sd is overconfident (an optimum
that drifts or jumps, a lopsided map) the wrong calls stay: at the suite's noise the recent
reaches' slope at a wrong θ̂ (0.10–0.25 off) is within noise of a right one's, as are the
other checks tried (the recent fit's own optimum, a fit whose optimum moves with time, θ̂
against the θ applied, the whole session's vertex; docs/verdict.md), so the recent check
changes at most one grey-box session's call in a thousand and no threshold here tells
those wrong calls apart.

The interval is θ̂ ± 1.96 sd (the posterior's sd as the personalizer reports it), cut to the
safe range. The rules are evaluated for whole batches of sessions after every reach at once
(`evidence`: running sums of the normal equations, computed once for the whole-session and
the recent fit), which is what the benchmark and the stop rule use; `assess` reads the last
reach of one session from it.
"""

import dataclasses
from collections.abc import Sequence
from typing import Literal

import numpy as np

from personalizer import task

RECENT = 30
"""Scored reaches the recent-evidence check fits on its own."""


@dataclasses.dataclass(frozen=True)
class Rule:
    """The thresholds of `converged` and of the stop.

    The defaults are scored by `benchmark.verdict_tuning` on the tuning seeds of the scenario
    suite with the default personalizer (docs/verdict.md): no rule of its grid holds the
    precision bar in every scenario, and these rank first among the rules that call at least
    a quarter of the right sessions converged (within the ranking's noise of the first);
    `recent_z` 4 ranks first of ∞ (off), 4, 3 and 2 with the other thresholds here.
    """

    window: int = 15
    """Scored reaches over which θ̂ must have settled."""
    settle_tolerance: float = 0.05
    """θ units: how far θ̂ may wander in that window."""
    confident_half_width: float = 0.1
    """θ units: the widest 95 % half-interval still called confident."""
    confirm: int = 5
    """Scored reaches in a row the verdict must have been `converged` before a session stops."""
    recent_z: float = 4.0
    """The largest |slope| / SE at θ̂ of the last `RECENT` reaches' own quadratic still
    called converged (inf: the check is off)."""

    def __str__(self) -> str:
        return (
            f"θ̂ within ±{self.settle_tolerance} of its final value over the last "
            f"{self.window} scored reaches, its 95 % interval within "
            f"±{self.confident_half_width}, and the last {RECENT} reaches' own slope at θ̂ "
            f"within {self.recent_z:g} standard errors of 0"
        )


DEFAULT = Rule()
"""The product's rule."""
WINDOW, SETTLE_TOLERANCE = DEFAULT.window, DEFAULT.settle_tolerance
CONFIDENT_HALF_WIDTH, CONFIRM = DEFAULT.confident_half_width, DEFAULT.confirm
RULE = str(DEFAULT)
"""The product's rule in words (what a report prints)."""
Z_95 = 1.959963984540054
EDGE_TOLERANCE = 1e-6
"""θ units: θ̂ this close to its clipped edge (bound minus the probe) counts as on it."""
MIN_FIT = 4
"""Fewest scored reaches with a quadratic fit (`preference_map.MIN_REACHES`)."""

Verdict = Literal["converged", "not-converged", "not-found"]
VERDICTS: tuple[Verdict, ...] = ("not-converged", "converged", "not-found")
"""The verdicts in the order of `Evidence.verdict`'s codes."""


@dataclasses.dataclass(frozen=True)
class Evidence:
    """Every rule's inputs after each scored reach: arrays (reaches, sessions)."""

    theta: np.ndarray
    """θ̂ cut to the safe range."""
    sd: np.ndarray
    """Reported sd of θ̂, NaN where none."""
    lowest: np.ndarray
    highest: np.ndarray
    """The lowest and highest θ applied so far."""
    on_edge: np.ndarray
    untried: np.ndarray
    """θ̂ outside [lowest − probe, highest + probe]."""
    not_concave: np.ndarray
    """The quadratic fitted to the scores so far is convex beyond its noise: λ0 more than
    1.96 standard errors above 0."""
    recent_z: np.ndarray
    """|slope| / SE at θ̂ of the quadratic through the last `RECENT` scored reaches alone
    (NaN while it is not determined)."""
    spread: np.ndarray
    """Largest |θ̂_k − θ̂| over the rule's window of estimates; NaN before it is full."""
    verdict: np.ndarray
    """Index into `VERDICTS`."""


@dataclasses.dataclass(frozen=True)
class _Fit:
    """Least-squares quadratics J ≈ λ0 x² + λ1 x + λ2 (x: θ less the safe range's middle), one
    after each reach: arrays (reaches, sessions)."""

    lam: tuple[np.ndarray, np.ndarray, np.ndarray]
    scale: np.ndarray
    """Residual variance over det: the covariance of (λ0, λ1, λ2) is `scale` × the adjugate."""
    adjugate: tuple[np.ndarray, ...]
    """a00, a01, a11 of the normal matrix's adjugate (the entries the checks read)."""
    determined: np.ndarray


def _running_sums(applied: np.ndarray, scores: np.ndarray) -> np.ndarray:
    """The normal equations' running sums after each reach, stacked (9, reaches, sessions):
    Σx⁴, Σx³, Σx², Σx, Σ1, Σyx², Σyx, Σy, Σy² with x the θ applied less the safe range's
    middle (better conditioned) and y the score less the session's first (the same fit)."""
    x = applied - (task.THETA_MIN + task.THETA_MAX) / 2
    y = scores - scores[:1]
    x2 = x * x
    terms = (x2 * x2, x2 * x, x2, x, np.ones_like(x), y * x2, y * x, y, y * y)
    return np.cumsum(np.stack(terms), axis=1)


def _last(sums: np.ndarray, window: int) -> np.ndarray:
    """`_running_sums` over the last `window` reaches (all of them while there are fewer)."""
    recent = sums.copy()
    recent[:, window:] -= sums[:, :-window]
    return recent


def _fit(sums: np.ndarray) -> _Fit:
    """The quadratic of each set of sums: solved by the adjugate of the symmetric 3 × 3
    matrix [[s4 s3 s2], [s3 s2 s1], [s2 s1 s0]]."""
    s4, s3, s2, s1, s0, t2, t1, t0, yy = sums
    a00, a01, a02 = s2 * s0 - s1 * s1, s2 * s1 - s3 * s0, s3 * s1 - s2 * s2
    a11, a12, a22 = s4 * s0 - s2 * s2, s3 * s2 - s4 * s1, s4 * s2 - s3 * s3
    det = s4 * a00 + s3 * a01 + s2 * a02
    determined = (s0 > MIN_FIT - 0.5) & (det > 1e-12 * np.maximum(s4 * s2 * s0, 1e-300))
    with np.errstate(divide="ignore", invalid="ignore"):
        lam0 = (a00 * t2 + a01 * t1 + a02 * t0) / det
        lam1 = (a01 * t2 + a11 * t1 + a12 * t0) / det
        lam2 = (a02 * t2 + a12 * t1 + a22 * t0) / det
        residual = yy - (lam0 * t2 + lam1 * t1 + lam2 * t0)
        scale = np.maximum(residual, 0.0) / (s0 - 3) / det
    return _Fit((lam0, lam1, lam2), scale, (a00, a01, a11), determined)


def _convexity_z(sums: np.ndarray) -> np.ndarray:
    """λ0 / SE(λ0) of the least-squares quadratic through the (θ, J) pairs so far, after
    each reach (NaN while it is not determined)."""
    fit = _fit(sums)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = fit.lam[0] / np.sqrt(fit.scale * fit.adjugate[0])
    return np.where(fit.determined, z, np.nan)


def _recent_slope_z(theta: np.ndarray, sums: np.ndarray) -> np.ndarray:
    """|slope| / SE(slope) at θ̂ of the quadratic through the last `RECENT` scored reaches
    alone, after each reach (NaN while it is not determined): how plainly the recent scores
    still rise on one side of θ̂."""
    fit = _fit(_last(sums, RECENT))
    (lam0, lam1, _), (a00, a01, a11) = fit.lam, fit.adjugate
    c = theta - (task.THETA_MIN + task.THETA_MAX) / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        variance = fit.scale * (4 * c * c * a00 + 4 * c * a01 + a11)
        z = np.abs(2 * lam0 * c + lam1) / np.sqrt(variance)
    return np.where(fit.determined & (fit.scale > 0), z, np.nan)


def evidence(
    theta_hat: np.ndarray,
    sd: np.ndarray,
    applied: np.ndarray,
    scores: np.ndarray,
    *,
    probe_amplitude: float,
    theta_min: float = task.THETA_MIN,
    theta_max: float = task.THETA_MAX,
    rule: Rule = DEFAULT,
) -> Evidence:
    """The rules after every scored reach of many sessions: arrays (reaches, sessions) of
    θ̂ and its sd (NaN: none) after each reach, the θ applied on it and its score."""
    theta_hat, sd, applied, scores = (
        np.asarray(a, dtype=float) for a in (theta_hat, sd, applied, scores)
    )
    theta = np.clip(theta_hat, theta_min, theta_max)
    lowest = np.minimum.accumulate(applied, axis=0)
    highest = np.maximum.accumulate(applied, axis=0)
    edge = probe_amplitude + EDGE_TOLERANCE
    on_edge = (theta <= theta_min + edge) | (theta >= theta_max - edge)
    untried = (theta < lowest - edge) | (theta > highest + edge)
    sums = _running_sums(applied, scores)
    not_concave = _convexity_z(sums) > Z_95
    found_nothing = on_edge | untried | not_concave
    recent_z = _recent_slope_z(theta, sums)
    spread, verdict = _verdicts(theta, sd, recent_z, found_nothing, rule)
    return Evidence(
        theta, sd, lowest, highest, on_edge, untried, not_concave, recent_z, spread, verdict
    )


def _verdicts(
    theta: np.ndarray,
    sd: np.ndarray,
    recent_z: np.ndarray,
    found_nothing: np.ndarray,
    rule: Rule,
) -> tuple[np.ndarray, np.ndarray]:
    """The spread over the rule's window and the verdict codes, after each reach."""
    spread = np.full(theta.shape, np.nan)
    w = rule.window
    if len(theta) >= w:
        window = np.lib.stride_tricks.sliding_window_view(theta, w, axis=0)
        spread[w - 1 :] = np.maximum(
            window.max(axis=-1) - theta[w - 1 :], theta[w - 1 :] - window.min(axis=-1)
        )
    confident = (spread <= rule.settle_tolerance) & (Z_95 * sd <= rule.confident_half_width)
    confident &= ~(recent_z > rule.recent_z)
    return spread, np.where(found_nothing, 2, np.where(confident, 1, 0))


def under(e: Evidence, rule: Rule) -> Evidence:
    """The same evidence read by another rule (its window and thresholds): what the tuning
    scores many rules with, the rules' common inputs computed once."""
    found_nothing = e.on_edge | e.untried | e.not_concave
    spread, verdict = _verdicts(e.theta, e.sd, e.recent_z, found_nothing, rule)
    return dataclasses.replace(e, spread=spread, verdict=verdict)


@dataclasses.dataclass(frozen=True)
class Result:
    """What a session found, with the evidence a report states."""

    theta: float
    """The recommendation: θ̂ after the last scored reach, in the safe range."""
    sd: float | None
    """Standard deviation of θ̂ (θ units); None where the personalizer reports none."""
    lower: float | None
    upper: float | None
    """The 95 % interval, cut to the safe range; None without an sd."""
    verdict: Verdict
    reason: str
    """Why, in a clinician's words."""
    spread: float | None
    """Largest |θ̂_k − θ̂_final| over the rule's window of scored reaches; None before then."""
    applied_range: tuple[float, float] | None
    """Lowest and highest θ the session applied on a scored reach."""


def _one(*series: Sequence[float | None], **options: float) -> Evidence:
    """`evidence` for one session given as lists (None: no sd)."""
    columns = (
        np.array([np.nan if v is None else v for v in s], dtype=float)[:, None] for s in series
    )
    return evidence(*columns, **options)


def _reason(e: Evidence, theta_min: float, theta_max: float, rule: Rule) -> str:
    theta, sd, spread = float(e.theta[-1, 0]), float(e.sd[-1, 0]), float(e.spread[-1, 0])
    if e.on_edge[-1, 0]:
        limit = theta_min if theta - theta_min < theta_max - theta else theta_max
        return f"the estimate is at the safe limit {limit:.2f}: the best θ may lie beyond"
    if e.untried[-1, 0]:
        return (
            f"the estimate {theta:.3f} lies outside the synergies the patient used "
            f"({e.lowest[-1, 0]:.3f}–{e.highest[-1, 0]:.3f})"
        )
    if e.not_concave[-1, 0]:
        return "the scores show no best θ inside the range tried"
    if np.isnan(spread):
        return f"{len(e.theta)} scored reaches; at least {rule.window} are needed"
    if spread > rule.settle_tolerance:
        return f"the estimate moved by {spread:.3f} over the last {rule.window} reaches"
    if np.isnan(sd):
        return "settled, but this personalizer reports no uncertainty"
    if Z_95 * sd > rule.confident_half_width:
        return (
            f"settled, but the 95 % interval is ±{Z_95 * sd:.3f} (at most "
            f"±{rule.confident_half_width} is confident)"
        )
    recent_z = float(e.recent_z[-1, 0])
    if recent_z > rule.recent_z:
        return (
            f"settled and sure, but the last {RECENT} reaches alone still rise away from the "
            f"estimate (slope {recent_z:.1f} standard errors from 0)"
        )
    return f"settled within ±{rule.settle_tolerance}, 95 % interval ±{Z_95 * sd:.3f}"


def assess(
    theta_hats: Sequence[float],
    sds: Sequence[float | None],
    applied: Sequence[float],
    scores: Sequence[float],
    *,
    probe_amplitude: float,
    theta_min: float = task.THETA_MIN,
    theta_max: float = task.THETA_MAX,
) -> Result:
    """The result of a session from its scored reaches, in order.

    `theta_hats` and `sds` are the estimate and its sd after each scored reach, `applied` the θ
    applied on it and `scores` its score; `probe_amplitude` how far the personalizer's own
    probe moves θ from θ̂ (0 for one without a probe).
    """
    if not len(theta_hats) == len(sds) == len(applied) == len(scores):
        raise ValueError("theta_hats, sds, applied and scores must be of the same length")
    if not theta_hats:
        return Result(
            task.THETA_0, None, None, None, "not-converged", "no scored reaches", None, None
        )
    e = _one(
        theta_hats,
        sds,
        applied,
        scores,
        probe_amplitude=probe_amplitude,
        theta_min=theta_min,
        theta_max=theta_max,
    )
    theta, sd = float(e.theta[-1, 0]), sds[-1]
    lower = upper = None
    if sd is not None:
        lower, upper = max(theta_min, theta - Z_95 * sd), min(theta_max, theta + Z_95 * sd)
    spread = None if np.isnan(e.spread[-1, 0]) else float(e.spread[-1, 0])
    return Result(
        theta,
        sd,
        lower,
        upper,
        VERDICTS[int(e.verdict[-1, 0])],
        _reason(e, theta_min, theta_max, DEFAULT),
        spread,
        (float(e.lowest[-1, 0]), float(e.highest[-1, 0])),
    )


def stopped(verdict: np.ndarray, rule: Rule = DEFAULT) -> np.ndarray:
    """After each reach, whether a session that stops when confident may stop there: its
    verdict has been `converged` after each of the rule's last `confirm` reaches."""
    converged = (verdict == 1).astype(int)
    run = np.cumsum(converged, axis=0)
    run[rule.confirm :] -= run[: -rule.confirm].copy()
    return run >= rule.confirm


def stop_now(
    theta_hats: Sequence[float],
    sds: Sequence[float | None],
    applied: Sequence[float],
    scores: Sequence[float],
    *,
    probe_amplitude: float,
    theta_min: float = task.THETA_MIN,
    theta_max: float = task.THETA_MAX,
) -> bool:
    """Whether a session that stops when confident may stop after its latest scored reach:
    the verdict (on the session's range) has been `converged` after each of the last
    `DEFAULT.confirm` of them."""
    if not theta_hats:
        return False
    e = _one(
        theta_hats,
        sds,
        applied,
        scores,
        probe_amplitude=probe_amplitude,
        theta_min=theta_min,
        theta_max=theta_max,
    )
    return bool(stopped(e.verdict)[-1, 0])
