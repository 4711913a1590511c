"""Open-loop replay: the θ a personalizer would have set on a session recorded elsewhere.

`proposals(name, recorded_thetas, recorded_scores)` starts personalizer `name` at the
recorded first θ and gives it the recorded scores in order, each as the score of the reach it
asked for: it runs free, on its own θ, and never sees the recorded θ after the first (unlike
`recorded.replay`, which tells it every recorded θ and lets it choose none). A failed reach
(score None) was repeated at the same θ: the personalizer does not see it and proposes the
same θ again. What it returns is the θ it set for each reach, the first being the recorded
one. Set beside the recorded θ, that says how far a method is from the one that ran, or what
another would have done with the same scores; the scores came from the recorded θ, so far
from them a replay answers a question the session never asked.
"""

from collections.abc import Sequence

import numpy as np

from personalizer import base, registry


def proposals(
    name: str,
    recorded_thetas: Sequence[float],
    recorded_scores: Sequence[float | None],
    theta_min: float | None = None,
    theta_max: float | None = None,
) -> np.ndarray:
    """The θ personalizer `name` sets for each recorded reach, free-running from the first
    recorded θ, inside [`theta_min`, `theta_max`] (None: the personalizer's own limit).

    Raises `ValueError` for an unknown name, a range past the hard limits, sequences of
    different or zero length, a first θ outside the range, or a score that is not finite.
    """
    if len(recorded_thetas) != len(recorded_scores) or len(recorded_thetas) == 0:
        raise ValueError("one recorded θ per recorded score, and at least one reach")
    scored = np.array([s for s in recorded_scores if s is not None], dtype=float)
    base.check_scores(scored)
    if name not in registry.TUNINGS:
        raise ValueError(f"unknown personalizer {name!r}; choose from {sorted(registry.TUNINGS)}")
    _, defaults = registry.TUNINGS[name]
    lo = defaults.theta_min if theta_min is None else theta_min
    hi = defaults.theta_max if theta_max is None else theta_max
    first = float(recorded_thetas[0])
    if not lo <= first <= hi:
        raise ValueError(f"the first recorded θ {first} is outside the range [{lo}, {hi}]")
    p = registry.create(name, theta_min=lo, theta_max=hi, theta_0=first)
    proposed = []
    for score in recorded_scores:
        proposed.append(p.theta)
        if score is not None:
            p.update(float(score))
    return np.array(proposed)
