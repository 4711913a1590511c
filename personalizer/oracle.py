"""The oracle: knows the patient's θ* and walks there at the step limit. The floor for regret.

It is not a personalizer (nothing that learns from scores could know θ*), so it is not in the
registry and has no class API: it is a loop of the closed-loop driver (`simulate.drive`) that
reads the simulated patients' θ* before each reach, and runs through the same reaches as the
others::

    θ_1 = θ_0,   θ_{i+1} = θ_i + clip(θ* − θ_i, ±Δθ_max),   θ̂ = θ*

No probing, no learning: its regret is the least any session starting at θ_0 under the same
step limit can have.
"""

import dataclasses
from typing import Any, ClassVar

import numpy as np

from personalizer import base
from personalizer.simulate import Trajectory, drive

_EXPLOIT = base.MODES.index("exploit")


@dataclasses.dataclass(frozen=True)
class OracleSettings(base.Limits):
    max_step: float = 0.1
    """Δθ_max, θ units: the same step limit as the personalizers."""

    BOUNDS: ClassVar[base.Bounds] = {"max_step": (0.001, 2.5)}


class Oracle:
    """The oracle as a `simulate.Loop` over `patients`, aiming at the θ* of the next reach
    (so it follows an optimum that moves during the session). `start` (one θ per session)
    replaces θ_0 where the sessions start elsewhere (a warm start from an accepted θ)."""

    def __init__(
        self,
        patients: Any,
        settings: OracleSettings | None = None,
        start: np.ndarray | None = None,
    ) -> None:
        self.patients = patients
        self.settings = OracleSettings() if settings is None else settings
        theta_0 = self.settings.theta_0 if start is None else start
        shape = np.shape(patients.theta_star)
        self.theta = np.array(np.broadcast_to(theta_0, shape), dtype=float)

    @property
    def theta_hat(self) -> np.ndarray:
        return self._target()

    def _target(self) -> np.ndarray:
        s = self.settings
        return np.clip(np.asarray(self.patients.theta_star, dtype=float), s.theta_min, s.theta_max)

    def update(self, scores: np.ndarray) -> base.StepOutput:
        """One reach: the scores are ignored, θ moves toward θ* by at most Δθ_max."""
        target = self._target()
        self.theta = base.limit_step(self.theta, target, self.settings.max_step)
        n = len(self.theta)
        nothing = np.full(n, np.nan)
        return base.StepOutput(
            theta=self.theta,
            theta_hat=target,
            filtered_score=nothing,
            gradient=nothing,
            curvature=nothing,
            mode=np.full(n, _EXPLOIT),
            uncertainty=np.zeros(n),
        )


def run(patients: Any, settings: OracleSettings | None = None, iterations: int = 150) -> Trajectory:
    """`iterations` reaches of every subject in `patients`, walking to its θ*."""
    return drive(patients, Oracle(patients, settings), iterations)
