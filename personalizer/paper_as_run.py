"""The paper's extremum seeker as its authors ran it in the published study (``paper-as-run``).

`greybox` holds the method as the paper prints it (``paper``, with the interpretations its
module doc lists) and our tuning of it (``grey-box``). The study's recorded sessions (θ, the
cost, the filter output and both estimates of every reach) are explained by a different
controller, the one the authors' public implementation of the adaptation core runs. This is
that controller. The authors minimised a cost J; the product maximises a score, so J = −score
here and the gain k is negative (descent on J is ascent on the score).

One update at reach t (from 1), J_t = −score_t measured at θ_t::

    u_t      = y_{t−1}                                   the filter's previous output (y_0 = 0)
    y_t      = F(J_t)                                    band-pass, registers start at zero
    ẑ_t      = ω_o·(R ẑ_{t−1} + L (u_t − Ψ ẑ_{t−1}))     observer, Ψ = [1, 1, 0, 0, −¼]
    ĝ_t      = [0, S1, C1, 0, 0] ẑ_t / a                 dJ/dθ estimate
    ĥ_t      = [0, 0, 0, S2, C2] ẑ_t / a²                d²J/dθ² estimate
    x_t      = x_{t−1} − k ω_o ĝ_t/ĥ_t   if |ĝ_t| < −ε ĥ_t     ("Newton": in effect a freeze)
             = x_{t−1} + k ω_o ĝ_t       otherwise
    x_t     += a·sin(ω_o t)                              the dither accumulates in x
    θ_{t+1}  = clamp(x_t, θ_min, θ_max)                  x itself is never bounded

with ``Sn = sin(n ω_o t)``, ``Cn = cos(n ω_o t)``, x_0 = θ_0 and R = exp(Φ_o): rotations of
the two oscillator pairs by ``observer_angle`` and twice it a step (1 and 2 rad: the
continuous Φ_o sampled at T = 1, not at the dither's ω_o). With the dither summed into x, θ
carries ``a/(2 sin(ω_o/2))·sin(ω_o(t + ½) − π/2)`` = 1.307·a lagging the demodulation
reference of the next reach by 90° + ω_o/2 = 112.5°, around a centre 1.207·a above the
optimizer's own sum; that centre is reported as θ̂.

=====================  ==========  ==========================================================
symbol                 unit        setting / meaning
=====================  ==========  ==========================================================
a                      θ units     ``dither_amplitude`` (0.06 in the study's main sessions)
ω_o                    rad/reach   ``omega_o``: dither and demodulation frequency
F                      —           ``filter_centre`` ω_c (rad/reach), ``filter_quality`` Q
—                      reaches     ``filter_delay``: 1, the observer reads y_{t−1}; 0: y_t
R                      rad         ``observer_angle``: rotation of the first pair per update
L                      —           ``observer_gain``: dead-beat (all five poles at 0)
ε                      θ units     ``newton_region``
k                      θ²/J        ``optimizer_gain`` (< 0: minimises J)
—                      —           ``integrated_dither``: True, the dither is summed into x;
                                   False: θ_{t+1} = clamp(x_t + a·sin(ω_o t)), x without it
θ_min, θ_max           θ units     the range θ is clamped to (0.8–2.6 in the study)
=====================  ==========  ==========================================================

``filtered_score``, ``gradient`` and ``curvature`` are reported in the product's sign, as
score: −u_t, −ĝ_t and −ĥ_t.

Where the printed text, our reading of it (``paper``) and what ran (``paper-as-run``) differ:

==============  =======================  ==========================  =========================
point           printed                  ``paper``                   ``paper-as-run``
==============  =======================  ==========================  =========================
objective       score, gradient ascent   the score, k > 0            the cost J, k < 0
filter          2nd-order band-pass,     ``iirpeak`` at 2ω_o = π/2   bilinear band-pass at
                "H = 0.5, Q = 5"         (prewarped), Q = 5          ω_c = √2·π/4, Q = 5, no
                                                                     prewarp
filter start    not said                 at rest on the first score  zero: the first cost
                                                                     enters as a step
timing          u_f of the same reach    the same reach              the previous update's
                                                                     filter output (one
                                                                     reach more delay)
observer        ẑ ← ω_oΦ_oẑ + ω_oL(…)   ẑ ← exp(ω_oΦ_o)ẑ + L(…)     ẑ ← ω_o(exp(Φ_o)ẑ + L(…))
update          (unstable as printed)    (rotations π/4, π/2)        (rotations 1, 2 rad, all
                                                                     scaled by ω_o)
observer gain   [1.5, .25, .25, 2, −2]   as printed                  dead-beat [0.3840, 0.6067,
                                                                     −0.2273, −0.8977, −1.0302]
demodulation    Ψ'ẑ/a, Ψ''ẑ/a²,          filter and relative-degree  as printed, at reach t,
                sin/cos(nω_o i)          phase and gain compensated  uncompensated
gradient step   Δ = û'                   Δ = û' (c = 1), unlimited   Δ = ĝ, unlimited
k               0.05                     0.05                        −0.0008 (pilots −0.0005)
Newton branch   −û'/û'' where            as printed                  as printed on J: at most
                |û'| < −εû''                                         6·10⁻⁵ a reach, a freeze
dither          [aS1, aS2], a = 0.02     a·sin(ω_o i) on θ̂,         a·sin(ω_o t) summed into
                                         a = 0.02                    x, a = 0.06 (pilots 0.10,
                                                                     0.08, 0.06)
first period    8 reaches, no update     θ̂ held 8 reaches           no hold
bounds          θ ∈ [0.8, 2.4]           θ̂ kept in [0.8+a, 2.4−a]   θ = clamp(x, 0.8, 2.6), no
                                                                     anti-windup
==============  =======================  ==========================  =========================

The product's limits still apply around it: the range is checked against the hard limits
(`base.THETA_BOUNDS`), and a session gives it the session's range instead of 0.8–2.6 and
limits every step to the session's step. Where those are narrower than the study's, θ is
clamped there while x goes on as it would (no anti-windup, as in the study).
"""

import dataclasses
import functools
import math
from typing import ClassVar

import numpy as np

from personalizer import base
from personalizer.signals import Biquad, rotate

_NEWTON, _GRADIENT = base.MODES.index("newton"), base.MODES.index("gradient")

STUDY_THETA_MAX = 2.6
"""Highest θ of the study's sessions; the default upper limit of ``paper-as-run``."""


@dataclasses.dataclass(frozen=True)
class PaperAsRunSettings(base.Limits):
    """The controller of the study's main sessions; every default is what ran."""

    theta_max: float = STUDY_THETA_MAX
    dither_amplitude: float = 0.06
    """a, θ units."""
    omega_o: float = math.pi / 4
    """ω_o, rad/reach: one dither period every 8 reaches."""
    optimizer_gain: float = -0.0008
    """k, θ² per cost unit: negative, a descent on J = −score."""
    newton_region: float = 0.1
    """ε, θ units."""
    filter_centre: float = math.sqrt(2) * math.pi / 4
    """ω_c, rad/reach: the geometric centre of ω_o and 2ω_o."""
    filter_quality: float = 5.0
    """Q of the band-pass."""
    filter_delay: int = 1
    """Reaches between the filter's output and the observer's reading of it (0 or 1)."""
    observer_angle: float = 1.0
    """rad per update: the first oscillator pair's rotation (the second turns twice as far)."""
    observer_gain: tuple[float, float, float, float, float] = (
        0.3840,
        0.6067,
        -0.2273,
        -0.8977,
        -1.0302,
    )
    """L: the dead-beat gain for rotations of 1 and 2 rad, to four decimals."""
    integrated_dither: bool = True
    """Whether the dither is summed into the optimizer's state (True: what the study's sessions
    show). False puts it on top of x instead, as the adaptation manager of the authors' public
    code reads."""

    BOUNDS: ClassVar[base.Bounds] = {
        "dither_amplitude": (0.001, 0.25),
        "omega_o": (0.01, math.pi),
        "optimizer_gain": (-1.0, 1.0),
        "newton_region": (1e-6, 10.0),
        "filter_centre": (0.01, math.pi),
        "filter_quality": (0.1, 100.0),
        "filter_delay": (0, 1),
        "observer_angle": (0.01, math.pi),
        "observer_gain": (-100.0, 100.0),
    }

    def __post_init__(self) -> None:
        super().__post_init__()
        if len(self.observer_gain) != 5:
            raise ValueError("observer_gain has five entries")
        if self.filter_delay not in (0, 1):
            raise ValueError("filter_delay is 0 or 1 reach")
        if not isinstance(self.integrated_dither, bool):
            raise ValueError("integrated_dither is true or false")
        a = self.dither_amplitude
        if not (a > 0 and self.theta_min + 2 * a < self.theta_max):
            raise ValueError("dither_amplitude must be > 0 and fit inside [theta_min, theta_max]")
        for name in ("omega_o", "filter_centre", "observer_angle"):
            if not 0 < getattr(self, name) <= math.pi:
                raise ValueError(f"{name} must be in (0, π] rad")
        if not 0.1 <= self.filter_quality <= 100:
            raise ValueError("filter_quality must be in [0.1, 100]")
        if not 0 < self.newton_region < math.inf:
            raise ValueError("newton_region must be a finite number > 0")
        if not all(math.isfinite(v) for v in (self.optimizer_gain, *self.observer_gain)):
            raise ValueError("optimizer_gain and observer_gain must be finite")


@dataclasses.dataclass(frozen=True)
class PaperAsRunState:
    iteration: int
    """Index of the next reach, from 1."""
    theta_bar: np.ndarray
    """(n,) x: the optimizer's state, unbounded (the dither summed in when integrated)."""
    theta_hat: np.ndarray
    """(n,) the centre θ oscillates about, in range (θ_0 before the first update)."""
    filter_state: np.ndarray
    """(n, 2) band-pass registers."""
    filter_output: np.ndarray
    """(n,) the band-pass output of the last update (what a delayed observer reads next)."""
    observer_state: np.ndarray
    """(n, 5) ẑ: DC, first-harmonic pair, second-harmonic pair, in cost units."""


def initial_state(settings: PaperAsRunSettings, n: int) -> PaperAsRunState:
    return PaperAsRunState(
        iteration=1,
        theta_bar=np.full(n, settings.theta_0),
        theta_hat=np.full(n, settings.theta_0),
        filter_state=np.zeros((n, 2)),
        filter_output=np.zeros(n),
        observer_state=np.zeros((n, 5)),
    )


@functools.lru_cache(maxsize=16)
def band_pass(settings: PaperAsRunSettings) -> Biquad:
    return Biquad.bilinear_bandpass(settings.filter_centre, settings.filter_quality)


def observe(settings: PaperAsRunSettings, z: np.ndarray, u: np.ndarray) -> np.ndarray:
    """ẑ after one update on the filtered cost `u` (n,): ω_o·(R ẑ + L (u − Ψ ẑ))."""
    dc, s1, c1, s2, c2 = (z[:, k] for k in range(5))
    error = u - (dc + s1 - 0.25 * c2)
    s1, c1 = rotate(s1, c1, settings.observer_angle)
    s2, c2 = rotate(s2, c2, 2 * settings.observer_angle)
    parts = [
        x + g * error for x, g in zip((dc, s1, c1, s2, c2), settings.observer_gain, strict=True)
    ]
    return settings.omega_o * np.stack(parts, axis=1)


def _oscillation(settings: PaperAsRunSettings, iteration: int) -> float:
    """What the summed dither adds to x after update `iteration`, less its mean."""
    w = settings.omega_o
    return -settings.dither_amplitude * math.cos(w * (iteration + 0.5)) / (2 * math.sin(w / 2))


def step(
    settings: PaperAsRunSettings, state: PaperAsRunState, scores: np.ndarray
) -> tuple[PaperAsRunState, base.StepOutput]:
    """One reach's update for every subject; `scores` (n,) were measured at θ of `state`."""
    base.check_scores(scores)
    t, w, a = state.iteration, settings.omega_o, settings.dither_amplitude
    cost = -scores
    filter_state, filtered = band_pass(settings).step(state.filter_state, cost)
    observed = state.filter_output if settings.filter_delay else filtered
    z = observe(settings, state.observer_state, observed)
    gradient = (math.sin(w * t) * z[:, 1] + math.cos(w * t) * z[:, 2]) / a
    curvature = (math.sin(2 * w * t) * z[:, 3] + math.cos(2 * w * t) * z[:, 4]) / (a * a)

    newton = np.abs(gradient) < -settings.newton_region * curvature
    k = settings.optimizer_gain * w
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        change = np.where(newton, -k * gradient / curvature, k * gradient)
        change = np.nan_to_num(change, nan=0.0, posinf=0.0, neginf=0.0)
        dither = a * math.sin(w * t) if settings.integrated_dither else 0.0
        theta_bar = np.nan_to_num(state.theta_bar + change + dither)
    centre = theta_bar - _oscillation(settings, t) if settings.integrated_dither else theta_bar
    theta_hat = np.clip(centre, settings.theta_min, settings.theta_max)

    new_state = PaperAsRunState(t + 1, theta_bar, theta_hat, filter_state, filtered, z)
    output = base.StepOutput(
        theta=next_theta(settings, new_state),
        theta_hat=theta_hat,
        filtered_score=-observed,
        gradient=-gradient,
        curvature=-curvature,
        mode=np.where(newton, _NEWTON, _GRADIENT),
    )
    return new_state, output


def next_theta(settings: PaperAsRunSettings, state: PaperAsRunState) -> np.ndarray:
    """θ of the next reach: x clamped to the range (plus the last update's dither when the
    dither is not summed into x)."""
    x = state.theta_bar
    if not settings.integrated_dither:
        x = x + settings.dither_amplitude * math.sin(settings.omega_o * (state.iteration - 1))
    return np.clip(x, settings.theta_min, settings.theta_max)


class PaperAsRunPersonalizer(base.Personalizer):
    """The study's extremum seeker for one patient.

    >>> p = PaperAsRunPersonalizer()
    >>> p.theta                                    # θ_0: no dither on the first reach
    1.0
    >>> next_theta = p.update(-0.5)                # the score of that reach (−cost)
    """

    kind = "paper-as-run"
    settings_type = PaperAsRunSettings
    state_type = PaperAsRunState
    step = staticmethod(step)
    initial_state = staticmethod(initial_state)
    next_theta = staticmethod(next_theta)
