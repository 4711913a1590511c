"""The grey-box extremum seeker of the paper (section IV): dither, filter, observer, optimizer.

One step, at reach i with score J_i measured at θ_i = θ̂_i + a·sin(ω_o i)::

    u_f,i     = F(J_i)                                    band-pass filter (IV-A)
    ẑ_{i+1}   = A ẑ_i + L (u_f,i − Ψ_o ẑ_i)               observer (IV-B), A = exp(ω_o Φ_o)
    û'_i      = [0, S1, C1, 0, 0] ẑ_{i+1} / (a·g1)         gradient, demodulated at i+1
    û''_i     = [0, 0, 0, S2, C2] ẑ_{i+1} / (a²·g2)        curvature
    Δ_i       = −û'/û''  if |û'| < −ε û''  else  c·û'      switching optimizer (IV-C)
    θ̂_{i+1}   = θ̂_i + k ω_o clip(Δ_i, ±Δ_max)              held for the first 8 reaches
    θ_{i+1}   = θ̂_{i+1} + a·sin(ω_o (i+1))                 dither (IV-D)

with ``Sn = sin(n ω_o (i+1) + φn)``, ``Cn = cos(n ω_o (i+1) + φn)`` and ``gn·exp(jφn)`` the
known response between θ and u_f at n·ω_o: the filter's ``F(e^{jnω})`` times the delay
``e^{−jnω d}`` of the patient's known relative degree d.

=====================  ============  =====================================================
symbol                 unit          setting / meaning
=====================  ============  =====================================================
a                      θ units       ``dither_amplitude``
ω_o                    rad/iter      ``omega_o``
F                      —             ``filter_centre`` (rad/iter), ``filter_quality``
L                      —             ``observer_gain``
ε                      θ units       ``newton_region``: |û'/û''| below it is a Newton step
c                      θ²/score      ``gradient_scale``: gradient-mode step per unit of û'
k                      —             ``optimizer_gain``
Δ_max                  θ units       ``step_limit`` (None: unlimited, as printed)
d                      iterations    ``relative_degree``
ẑ = [DC, S1-pair, S2-pair]  score    observer state: the harmonics of u_f
=====================  ============  =====================================================

Where we had to interpret the paper (each checked in ``tests/personalizer``):

1. *Observer discretisation.* The printed update ``ẑ_{i+1} = ω_o Φ_o ẑ_i + ω_o L(…)`` lacks the
   ``ẑ_i +`` term and is unstable. Adding it (forward Euler) is unstable too: its free
   oscillators grow by √(1+ω_o²) per reach. We use the exact discrete internal model
   A = exp(ω_o Φ_o) (rotations by ω_o and 2ω_o: sampled sinusoids are reproduced exactly) with
   the printed L as the per-reach gain. The error dynamics A − LΨ_o then have eigenvalue
   moduli 0.936, 0.936, 0.926, 0.926, 0 (stable); with ω_o·L instead they are 1.049 (unstable).
2. *Phase.* The observer tracks the harmonics of the *filtered* score, which lag the dither by
   the filter's phase and by d reaches (45° at ω_o and 90° at 2ω_o per reach: uncompensated, a
   90° lag zeroes the curvature estimate and more flips its sign). Demodulating with the
   known phase φn and dividing by the known gain gn makes û', û'' estimates of the map's own
   derivatives. Only what is known is compensated: the filter and the relative degree
   (paper's Condition 2), not the patient's individual dynamics.
3. *Filter.* "H = 0.5, Q = 5.0" is not defined further. We read it as MATLAB's/scipy's
   ``iirpeak(w0=0.5, Q=5)``, w0 in units of Nyquist: a resonator at π/2 = 2ω_o. That is the
   ``paper`` tuning. The filter is started at rest on the first score (``lfilter_zi``) so the
   mean score (~100) does not ring through it.
4. *Dither.* Only a·sin(ω_o i) is added to θ; the second harmonic the observer uses comes
   from the map's curvature (f(θ̂ + a sin) holds −a²f''/4·cos(2ω_o i)).
5. *Gradient mode.* ``Δ = û'`` in score units makes k ω_o û' a step of several θ units for
   these maps (|u'| ≈ 200 per θ unit at θ_0): the paper's gradient branch cannot be taken
   literally. ``gradient_scale`` c turns û' into θ units (c = 1/|u''| of a typical person is a
   Newton step with a nominal curvature) and ``step_limit`` bounds |Δ| in both modes; the
   ``paper`` tuning has c = 1 and no limit.
6. *Bounds.* θ̂ is clipped to [θ_min + a, θ_max − a] so that θ̂ + dither stays in range and θ̂
   never winds up past a bound.

The controller the paper's authors ran in their study is another reading of the same section,
differing at almost every point above: ``paper-as-run`` (`personalizer.paper_as_run`), whose
module doc tables the printed text, this reading and what ran side by side.
"""

import cmath
import dataclasses
import functools
import math
from typing import ClassVar

import numpy as np

from personalizer import base
from personalizer.signals import Biquad, rotate

_NEWTON, _GRADIENT, _INIT = base.MODES.index("newton"), base.MODES.index("gradient"), 0


@dataclasses.dataclass(frozen=True)
class GreyBoxSettings(base.Settings):
    """Tuning of `GreyBoxPersonalizer`; the defaults are the product's tuning (see README).

    Chosen on a tuning population (`population(100, seed=1)`, 4 noise seeds each, noise × 0,
    0.5 and 1), never on A, B or the held-out population the README reports.
    """

    optimizer_gain: float = 0.1
    """k, dimensionless (paper: 0.05; 0.1 settles A and B sooner noise-free, see README)."""
    filter_centre: float = math.sqrt(2) * math.pi / 4
    """Centre of the band-pass, rad/iteration (default: the dither band's geometric centre)."""
    filter_quality: float = 2.0
    """Q of the band-pass, dimensionless."""
    observer_gain: tuple[float, float, float, float, float] = (1.5, 0.25, 0.25, 2.0, -2.0)
    """L, per reach: observer gain on the filtered-score prediction error."""
    newton_region: float = 0.1
    """ε, θ units: a Newton step is taken where |û'| < −ε·û''."""
    gradient_scale: float = 1 / 400
    """c, θ²/score: Δ = c·û' in gradient mode (1/400: Newton at a nominal curvature of 400)."""
    step_limit: float | None = 0.5
    """Δ_max, θ units: largest |Δ| per update (so |θ̂ change| ≤ k ω_o Δ_max); None: no limit."""
    relative_degree: int = 1
    """d, reaches: delay from θ to the score in the grey-box model (paper's Condition 2)."""

    BOUNDS: ClassVar[base.Bounds] = {
        "filter_centre": (0.05, 3.0),
        "filter_quality": (0.1, 100.0),
        "observer_gain": (-100.0, 100.0),
        "newton_region": (1e-6, 10.0),
        "gradient_scale": (1e-6, 10.0),
        "step_limit": (1e-3, 10.0),
        "relative_degree": (0, 16),
    }

    def __post_init__(self) -> None:
        super().__post_init__()
        if len(self.observer_gain) != 5:
            raise ValueError("observer_gain has five entries")
        if self.step_limit is not None and self.step_limit <= 0:
            raise ValueError("step_limit must be > 0 or None")
        if self.gradient_scale <= 0 or self.newton_region <= 0:
            raise ValueError("gradient_scale and newton_region must be > 0")


PAPER = GreyBoxSettings(
    optimizer_gain=0.05,
    filter_centre=math.pi / 2,
    filter_quality=5.0,
    gradient_scale=1.0,
    step_limit=None,
)
"""The paper's tuning as printed (section IV-E), with interpretations 1-4 of the module doc."""


@dataclasses.dataclass(frozen=True)
class GreyBoxState:
    iteration: int
    """Index of the next reach, from 1."""
    theta_hat: np.ndarray
    """(n,) θ̂ for the next reach."""
    filter_state: np.ndarray
    """(n, 2) band-pass registers."""
    observer_state: np.ndarray
    """(n, 5) ẑ: DC, first-harmonic pair, second-harmonic pair."""


def initial_state(settings: GreyBoxSettings, n: int) -> GreyBoxState:
    return GreyBoxState(
        iteration=1,
        theta_hat=base.clip_theta_hat(settings, np.full(n, settings.theta_0)),
        filter_state=np.zeros((n, 2)),
        observer_state=np.zeros((n, 5)),
    )


@functools.lru_cache(maxsize=16)
def _design(settings: GreyBoxSettings) -> tuple[Biquad, complex, complex]:
    """The band-pass and the known θ → u_f response at ω_o and 2ω_o (made once per tuning)."""
    band_pass = Biquad.bandpass(settings.filter_centre, settings.filter_quality)
    h1, h2 = (
        band_pass.response(n * settings.omega_o)
        * cmath.exp(-1j * n * settings.omega_o * settings.relative_degree)
        for n in (1, 2)
    )
    return band_pass, h1, h2


def optimizer_step(
    settings: GreyBoxSettings, gradient: np.ndarray, curvature: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Δ of the switching optimizer (IV-C) and whether it was a Newton step, per subject.

    Absurd scores can overflow the estimates; `base.advance` keeps θ̂ in bounds regardless.
    """
    newton = np.abs(gradient) < -settings.newton_region * curvature
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        delta = np.where(newton, -gradient / curvature, settings.gradient_scale * gradient)
    if settings.step_limit is not None:
        delta = np.clip(delta, -settings.step_limit, settings.step_limit)
    return delta, newton


def step(
    settings: GreyBoxSettings, state: GreyBoxState, scores: np.ndarray
) -> tuple[GreyBoxState, base.StepOutput]:
    """One reach's update for every subject; `scores` (n,) were measured at θ of `state`."""
    base.check_scores(scores)
    i, w, a = state.iteration, settings.omega_o, settings.dither_amplitude
    band_pass, h1, h2 = _design(settings)
    filter_state = band_pass.at_rest(scores) if i == 1 else state.filter_state
    filter_state, filtered = band_pass.step(filter_state, scores)

    z = state.observer_state
    dc, s1, c1, s2, c2 = (z[:, k] for k in range(5))
    error = filtered - (dc + s1 - 0.25 * c2)
    s1, c1 = rotate(s1, c1, w)
    s2, c2 = rotate(s2, c2, 2 * w)
    gain = settings.observer_gain
    z = np.stack(
        [dc + gain[0] * error]
        + [x + g * error for x, g in zip((s1, c1, s2, c2), gain[1:], strict=True)],
        axis=1,
    )

    phase1, phase2 = w * (i + 1) + np.angle(h1), 2 * w * (i + 1) + np.angle(h2)
    gradient = (math.sin(phase1) * z[:, 1] + math.cos(phase1) * z[:, 2]) / (a * abs(h1))
    curvature = (math.sin(phase2) * z[:, 3] + math.cos(phase2) * z[:, 4]) / (a * a * abs(h2))

    delta, newton = optimizer_step(settings, gradient, curvature)
    holding = i <= settings.init_iterations
    theta_hat = state.theta_hat
    if not holding:
        theta_hat = base.advance(settings, theta_hat, settings.optimizer_gain * w * delta)
    mode = np.full(len(scores), _INIT) if holding else np.where(newton, _NEWTON, _GRADIENT)

    new_state = GreyBoxState(i + 1, theta_hat, filter_state, z)
    output = base.StepOutput(
        theta=base.applied_theta(settings, theta_hat, i + 1),
        theta_hat=theta_hat,
        filtered_score=filtered,
        gradient=gradient,
        curvature=curvature,
        mode=mode,
    )
    return new_state, output


class GreyBoxPersonalizer(base.Personalizer):
    """The paper's grey-box personalizer for one patient (the `base.Personalizer` API).

    >>> p = GreyBoxPersonalizer()
    >>> p.theta                                    # apply this synergy on the next reach
    1.0141421356237309
    >>> next_theta = p.update(142.0)               # the score of that reach
    """

    kind = "grey-box"
    settings_type = GreyBoxSettings
    state_type = GreyBoxState
    step = staticmethod(step)
    initial_state = staticmethod(initial_state)
