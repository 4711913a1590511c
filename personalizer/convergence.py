"""When a session has found its synergy: the rule the service and the reports state.

A session *converged* when θ̂ has stayed within ±`TOLERANCE` of its final value over the last
`WINDOW` scored reaches. It is a statement about the estimate having settled, not a proof
that it equals θ*: at high noise θ̂ can settle slowly somewhere else, which the report shows
beside it (scores over the session, the fitted preference map).
"""

from collections.abc import Sequence

import numpy as np

WINDOW = 25
"""Scored reaches over which θ̂ must have settled."""
TOLERANCE = 0.05
"""θ units: how far θ̂ may wander in that window."""
RULE = f"θ̂ within ±{TOLERANCE} of its final value over the last {WINDOW} scored reaches"


def spread(theta_hats: Sequence[float]) -> float | None:
    """Largest |θ̂_k − θ̂_final| over the last `WINDOW`; None with fewer reaches than that."""
    if len(theta_hats) < WINDOW:
        return None
    window = np.asarray(theta_hats[-WINDOW:], dtype=float)
    return float(np.abs(window - window[-1]).max())


def converged(theta_hats: Sequence[float]) -> bool:
    s = spread(theta_hats)
    return s is not None and s <= TOLERANCE
