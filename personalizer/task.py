"""The reaching task of the paper (section V-A): safe synergy range and the per-reach score.

Symbols (paper, eq. 1-2):

========================  ======  =====================================================
symbol                    unit    meaning
========================  ======  =====================================================
θ                         —       synergy: elbow velocity / shoulder flexion velocity
e (``end_error_cm``)      cm      distance of the hand's end position from the target
t (``reach_time_s``)      s       reach time
e_max = 10                cm      error normaliser
t_max = 3                 s       time normaliser, and the time limit of one reach
========================  ======  =====================================================
"""

import dataclasses
import math

THETA_MIN = 0.8
"""Lowest synergy ever applied (paper: lets the elbow extend enough to reach)."""
THETA_MAX = 2.4
"""Highest synergy ever applied (paper: keeps the elbow at a safe speed)."""
THETA_HARD_MIN = 0.5
"""Lowest synergy any tuning or session may ever set as its range's lower limit."""
THETA_HARD_MAX = 3.0
"""Highest synergy any tuning or session may ever set as its range's upper limit.

`THETA_MIN`-`THETA_MAX` is the default range; a tuning or a session may choose another one
inside `THETA_HARD_MIN`-`THETA_HARD_MAX` (a study run to 2.6, say), never beyond it."""
THETA_0 = 1.0
"""Initial synergy of a first session."""
MAX_STEP = 0.1
"""θ units: the default largest change of θ between two reaches a patient is asked to accept."""
HARD_MAX_STEP = 0.25
"""θ units: the largest step any session may allow (the real sessions of the paper's method
stepped by up to 0.23)."""
MAX_PROBE = 0.05
"""θ units: the largest probe amplitude subjects accept (paper, section V)."""

END_ERROR_MAX_CM = 10.0
REACH_TIME_MAX_S = 3.0
"""A reach that takes longer is discarded and repeated (paper, section V-A)."""
COMPLETION_RADIUS_CM = 5.0
"""A reach is complete when the hand stops this close to the target (paper, section V-A)."""


@dataclasses.dataclass(frozen=True)
class SafeRange:
    """A session's safe range and step: every θ applied lies in [theta_min, theta_max], and
    moves at most `max_step` between two reaches. Raises `ValueError` outside the hard limits.
    """

    theta_min: float = THETA_MIN
    theta_max: float = THETA_MAX
    max_step: float = MAX_STEP

    def __post_init__(self) -> None:
        values = (self.theta_min, self.theta_max, self.max_step)
        if not all(math.isfinite(v) for v in values):
            raise ValueError("theta_min, theta_max and max_step must be finite numbers")
        if not THETA_HARD_MIN <= self.theta_min < self.theta_max <= THETA_HARD_MAX:
            raise ValueError(
                f"the range must lie within the hard limits {THETA_HARD_MIN}-{THETA_HARD_MAX}, "
                f"its lowest θ below its highest (got {self.theta_min}-{self.theta_max})"
            )
        if not 0 < self.max_step <= HARD_MAX_STEP:
            raise ValueError(f"max_step must be more than 0 and at most {HARD_MAX_STEP}")

    @classmethod
    def of(cls, session: object) -> "SafeRange":
        """The range a session row (or any object with these three attributes) holds."""
        return cls(session.theta_min, session.theta_max, session.max_step)

    @property
    def bounds(self) -> tuple[float, float]:
        return self.theta_min, self.theta_max

    def clamp(self, theta: float) -> float:
        """`theta` limited to the range."""
        return min(max(theta, self.theta_min), self.theta_max)

    def step_towards(self, theta: float, target: float) -> float:
        """`target`, reached from `theta` by at most `max_step`, in the range."""
        return self.clamp(min(max(target, theta - self.max_step), theta + self.max_step))


DEFAULT_RANGE = SafeRange()
"""The default range and step, 0.8-2.4 at 0.1 a reach."""


def clamp_theta(theta: float) -> float:
    """`theta` limited to the safe range; the last guard before a value reaches a task."""
    return min(max(theta, THETA_MIN), THETA_MAX)


def score(end_error_cm: float, reach_time_s: float) -> float:
    """The paper's score of one reach, eq. (2): two terms, each in 0-100, higher is better.

    ``J = 0.25·e_max² / max(0.25, e²) + 16.67·t_max / max(0.5, t)``

    Raises `ValueError` for a non-finite or negative error or time, or a time over `t_max`
    (such a reach is discarded, not scored).
    """
    for name, value in (("end_error_cm", end_error_cm), ("reach_time_s", reach_time_s)):
        if not math.isfinite(value) or value < 0:
            raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    if reach_time_s > REACH_TIME_MAX_S:
        raise ValueError(
            f"reach_time_s {reach_time_s} is over the {REACH_TIME_MAX_S} s limit: "
            "the reach is discarded and repeated, not scored"
        )
    accuracy = 0.25 * END_ERROR_MAX_CM**2 / max(0.25, end_error_cm**2)
    speed = 16.67 * REACH_TIME_MAX_S / max(0.5, reach_time_s)
    return accuracy + speed
