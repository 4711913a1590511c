"""The black-box extremum seeker the paper compares against (its ref. [Garcia-Rosas 2018 ACC]).

Classic perturbation-based ES, with no model of the patient's learning::

    J_hp,i    = HP(J_i)                       first-order high-pass: removes the mean score
    ĝ_i       = (2/a)·J_hp,i·sin(ω_o i)       demodulation by the dither itself
    θ̂_{i+1}   = θ̂_i + k·a/2·ĝ_i  = θ̂_i + k·J_hp,i·sin(ω_o i)    integration
    θ_{i+1}   = θ̂_{i+1} + a·sin(ω_o (i+1))

Averaged over a dither period, ĝ is the map's gradient times cos(φ) with φ the patient's
phase lag at ω_o: nothing compensates it, which is why the tuning depends on the person. The
paper uses the grey-box a and ω_o and k = 0.005. Interpretations: the high-pass corner is not
given (we use ω_o/4, well below the dither: |HP| = 0.97 at ω_o); the first 8 reaches
initialise the filter, as for the grey box; `gradient` reports ĝ (a noisy, per-reach
estimate), there is no curvature.
"""

import dataclasses
import functools
import math
from typing import ClassVar

import numpy as np

from personalizer import base
from personalizer.signals import Biquad


@dataclasses.dataclass(frozen=True)
class BlackBoxSettings(base.Settings):
    """Tuning of `BlackBoxPersonalizer` (the paper's, section IV-E)."""

    optimizer_gain: float = 0.005
    """k, per score unit: integrator gain."""
    highpass_corner: float = math.pi / 16
    """Corner of the high-pass, rad/iteration."""

    BOUNDS: ClassVar[base.Bounds] = {"highpass_corner": (0.01, 3.0)}


@dataclasses.dataclass(frozen=True)
class BlackBoxState:
    iteration: int
    """Index of the next reach, from 1."""
    theta_hat: np.ndarray
    """(n,) θ̂ for the next reach."""
    filter_state: np.ndarray
    """(n, 2) high-pass registers."""


def initial_state(settings: BlackBoxSettings, n: int) -> BlackBoxState:
    return BlackBoxState(
        iteration=1,
        theta_hat=base.clip_theta_hat(settings, np.full(n, settings.theta_0)),
        filter_state=np.zeros((n, 2)),
    )


@functools.lru_cache(maxsize=16)
def _highpass(corner: float) -> Biquad:
    return Biquad.highpass(corner)


def step(
    settings: BlackBoxSettings, state: BlackBoxState, scores: np.ndarray
) -> tuple[BlackBoxState, base.StepOutput]:
    """One reach's update for every subject; `scores` (n,) were measured at θ of `state`."""
    base.check_scores(scores)
    i, a = state.iteration, settings.dither_amplitude
    highpass = _highpass(settings.highpass_corner)
    filter_state = highpass.at_rest(scores) if i == 1 else state.filter_state
    filter_state, filtered = highpass.step(filter_state, scores)
    demodulated = filtered * math.sin(settings.omega_o * i)

    holding = i <= settings.init_iterations
    theta_hat = state.theta_hat
    if not holding:
        theta_hat = base.advance(settings, theta_hat, settings.optimizer_gain * demodulated)
    mode = base.MODES.index("init" if holding else "gradient")
    output = base.StepOutput(
        theta=base.applied_theta(settings, theta_hat, i + 1),
        theta_hat=theta_hat,
        filtered_score=filtered,
        gradient=2 / a * demodulated,
        curvature=np.full(len(scores), np.nan),
        mode=np.full(len(scores), mode),
    )
    return BlackBoxState(i + 1, theta_hat, filter_state), output


class BlackBoxPersonalizer(base.Personalizer):
    """The earlier black-box gradient extremum seeker, for comparison."""

    kind = "black-box"
    settings_type = BlackBoxSettings
    state_type = BlackBoxState
    step = staticmethod(step)
    initial_state = staticmethod(initial_state)
