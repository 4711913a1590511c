"""Open-loop replay: the θ a personalizer would have set on a session recorded elsewhere.

`replay(name, recorded_thetas, recorded_scores)` starts personalizer `name` at the recorded
first θ and gives it the recorded scores in order, each as the score of the reach it asked
for: it runs free, on its own θ, and never sees the recorded θ after the first. What it
returns is the θ it set for each reach (the first is the recorded one). Set beside the
recorded θ, that says how far a method is from the one that ran, or what another would have
done with the same patient's scores; the scores themselves came from the recorded θ, so far
from them a replay answers a question the session never asked.
"""

from collections.abc import Sequence

import numpy as np

from personalizer import base, registry


def replay(
    name: str,
    recorded_thetas: Sequence[float],
    recorded_scores: Sequence[float],
    theta_min: float | None = None,
    theta_max: float | None = None,
) -> np.ndarray:
    """The θ personalizer `name` sets for each recorded reach, free-running from the first
    recorded θ, inside [`theta_min`, `theta_max`] (None: the personalizer's own limit).

    Raises `ValueError` for an unknown name, a range past the hard limits, sequences of
    different or zero length, a first θ outside the range, or a score that is not finite.
    """
    thetas = np.asarray(recorded_thetas, dtype=float)
    scores = np.asarray(recorded_scores, dtype=float)
    if thetas.ndim != 1 or thetas.shape != scores.shape or len(thetas) == 0:
        raise ValueError("one recorded θ per recorded score, and at least one reach")
    base.check_scores(scores)
    limits = {"theta_min": theta_min, "theta_max": theta_max}
    limits = {k: v for k, v in limits.items() if v is not None}
    first = float(thetas[0])
    p = registry.create(name, **limits)
    lo, hi = p.settings.theta_min, p.settings.theta_max
    if not lo <= first <= hi:
        raise ValueError(f"the first recorded θ {first} is outside the range [{lo}, {hi}]")
    p = type(p)(p.settings, theta_0=first)
    proposed = [p.theta]
    for score in scores[:-1]:
        proposed.append(p.update(float(score)))
    return np.array(proposed)
