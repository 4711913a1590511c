"""A session's result: the recommended θ, its interval, and whether the evidence supports it.

The verdict is the one statement a clinician takes home, so it is stated only as strongly as
the session's own evidence allows:

- **not-found**: the data point outside what the session could learn. The estimate sits on
  the safe range's edge (the best θ may lie beyond it); or it lies outside the synergies the
  patient actually used, widened by at most the probe amplitude (a θ the patient never tried
  is never recommended as found); or the scores, fitted by the preference map, have no
  interior optimum (the map is not concave).
- **converged**: confident, not only settled. θ̂ has stayed within ±`SETTLE_TOLERANCE` of its
  final value over the last `WINDOW` scored reaches *and* the personalizer's own 95 % interval
  is no wider than ±`CONFIDENT_HALF_WIDTH`. A personalizer that reports no uncertainty can
  settle but never be confident.
- **not-converged**: anything else (too few reaches, still moving, or still unsure).

The thresholds are checked by their precision in the benchmark (of the sessions called
converged, the share that end within ±0.1 of θ*), not chosen by taste.

The interval is θ̂ ± 1.96 sd (the posterior's sd as the personalizer reports it), cut to the
safe range.
"""

import dataclasses
from collections.abc import Sequence
from typing import Literal

import numpy as np

from personalizer import preference_map, task

WINDOW = 25
"""Scored reaches over which θ̂ must have settled."""
SETTLE_TOLERANCE = 0.05
"""θ units: how far θ̂ may wander in that window."""
CONFIDENT_HALF_WIDTH = 0.1
"""θ units: the widest 95 % half-interval still called confident."""
Z_95 = 1.959963984540054
EDGE_TOLERANCE = 1e-6
"""θ units: θ̂ this close to its clipped edge (bound minus the probe) counts as on it."""

RULE = (
    f"θ̂ within ±{SETTLE_TOLERANCE} of its final value over the last {WINDOW} scored reaches, "
    f"and its 95 % interval within ±{CONFIDENT_HALF_WIDTH}"
)

Verdict = Literal["converged", "not-converged", "not-found"]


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
    """Largest |θ̂_k − θ̂_final| over the last `WINDOW` scored reaches; None before then."""
    applied_range: tuple[float, float] | None
    """Lowest and highest θ the session applied on a scored reach."""


def spread(theta_hats: Sequence[float]) -> float | None:
    if len(theta_hats) < WINDOW:
        return None
    window = np.asarray(theta_hats[-WINDOW:], dtype=float)
    return float(np.abs(window - window[-1]).max())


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
    theta = float(np.clip(theta_hats[-1], theta_min, theta_max))
    sd = sds[-1]
    lower = upper = None
    if sd is not None:
        lower = max(theta_min, theta - Z_95 * sd)
        upper = min(theta_max, theta + Z_95 * sd)
    tried = (float(min(applied)), float(max(applied)))
    settled = spread(theta_hats)

    def result(verdict: Verdict, reason: str) -> Result:
        return Result(theta, sd, lower, upper, verdict, reason, settled, tried)

    edge = probe_amplitude + EDGE_TOLERANCE
    if theta <= theta_min + edge or theta >= theta_max - edge:
        limit = theta_min if theta <= theta_min + edge else theta_max
        return result(
            "not-found", f"the estimate is at the safe limit {limit:.2f}: the best θ may lie beyond"
        )
    if not tried[0] - probe_amplitude - EDGE_TOLERANCE <= theta <= tried[1] + probe_amplitude:
        return result(
            "not-found",
            f"the estimate {theta:.3f} lies outside the synergies the patient used "
            f"({tried[0]:.3f}–{tried[1]:.3f})",
        )
    fitted = preference_map.fit(applied, scores)
    if fitted is not None and fitted.theta_star is None:
        return result("not-found", "the scores show no best θ inside the range tried")
    if settled is None:
        return result(
            "not-converged", f"{len(theta_hats)} scored reaches; at least {WINDOW} are needed"
        )
    if settled > SETTLE_TOLERANCE:
        return result(
            "not-converged",
            f"the estimate moved by {settled:.3f} over the last {WINDOW} reaches",
        )
    if sd is None:
        return result("not-converged", "settled, but this personalizer reports no uncertainty")
    if Z_95 * sd > CONFIDENT_HALF_WIDTH:
        return result(
            "not-converged",
            f"settled, but the 95 % interval is ±{Z_95 * sd:.3f} (at most "
            f"±{CONFIDENT_HALF_WIDTH} is confident)",
        )
    return result(
        "converged", f"settled within ±{SETTLE_TOLERANCE}, 95 % interval ±{Z_95 * sd:.3f}"
    )


CONFIRM = 5
"""Scored reaches in a row the verdict must have been `converged` before a session stops."""


def stop_now(
    theta_hats: Sequence[float],
    sds: Sequence[float | None],
    applied: Sequence[float],
    scores: Sequence[float],
    *,
    probe_amplitude: float,
) -> bool:
    """Whether a session that stops when confident may stop after its latest scored reach:
    the verdict has been `converged` after each of the last `CONFIRM` of them."""
    n = len(theta_hats)
    return n >= WINDOW + CONFIRM - 1 and all(
        assess(
            theta_hats[:k], sds[:k], applied[:k], scores[:k], probe_amplitude=probe_amplitude
        ).verdict
        == "converged"
        for k in range(n - CONFIRM + 1, n + 1)
    )
