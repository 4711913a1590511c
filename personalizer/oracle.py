"""The oracle: knows the patient's θ* and walks there at the step limit. The floor for regret.

It is not a personalizer (nothing that learns from scores could know θ*), so it is not in the
registry and has no class API: the benchmark builds it from the simulated patient, whose θ* it
is given, and runs it through the same reaches as the others::

    θ_1 = θ_0,   θ_{i+1} = θ_i + clip(θ* − θ_i, ±Δθ_max),   θ̂ = θ*

No probing, no learning: its regret is the least any session starting at θ_0 under the same
step limit can have.
"""

import dataclasses

import numpy as np

from personalizer import base
from personalizer.patients import GreyBoxPatient
from personalizer.simulate import Trajectory

_EXPLOIT = base.MODES.index("exploit")


@dataclasses.dataclass(frozen=True)
class OracleSettings(base.Limits):
    max_step: float = 0.1
    """Δθ_max, θ units: the same step limit as the personalizers."""


@dataclasses.dataclass(frozen=True)
class OracleState:
    iteration: int
    theta: np.ndarray
    """(n,) θ for the next reach."""
    theta_star: np.ndarray
    """(n,) every subject's θ*, given."""


def initial_state(settings: OracleSettings, theta_star: np.ndarray) -> OracleState:
    theta_star = np.clip(
        np.asarray(theta_star, dtype=float), settings.theta_min, settings.theta_max
    )
    return OracleState(1, np.full(theta_star.shape, settings.theta_0), theta_star)


def step(
    settings: OracleSettings, state: OracleState, scores: np.ndarray
) -> tuple[OracleState, base.StepOutput]:
    """One reach: the scores are ignored, θ moves toward θ* by at most Δθ_max."""
    theta = base.limit_step(state.theta, state.theta_star, settings.max_step)
    n = len(theta)
    output = base.StepOutput(
        theta=theta,
        theta_hat=state.theta_star,
        filtered_score=np.full(n, np.nan),
        gradient=np.full(n, np.nan),
        curvature=np.full(n, np.nan),
        mode=np.full(n, _EXPLOIT),
        uncertainty=np.zeros(n),
    )
    return OracleState(state.iteration + 1, theta, state.theta_star), output


def run(
    patient: GreyBoxPatient, settings: OracleSettings | None = None, iterations: int = 150
) -> Trajectory:
    """`iterations` reaches of every subject in `patient`, walking to its θ*."""
    settings = OracleSettings() if settings is None else settings
    state = initial_state(settings, patient.theta_star)
    rows = []
    for _ in range(iterations):
        theta = state.theta
        score = patient.reach(theta)
        state, out = step(settings, state, score)
        rows.append((theta, score, out))
    return Trajectory(
        theta=np.array([r[0] for r in rows]),
        score=np.array([r[1] for r in rows]),
        **{
            name: np.array([getattr(r[2], name) for r in rows])
            for name in ("theta_hat", "filtered_score", "gradient", "curvature", "mode")
        },
    )
