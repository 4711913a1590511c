"""A Bayesian personalizer: the patient's quadratic preference map, learnt from every reach.

The grey-box model (paper III) says more than a dither can measure: the steady-state score is
a concave quadratic in θ, and the score of a reach shows the synergies of the reaches before
it through a stable, unity-gain adaptation. This personalizer fits that model to the session's
whole (θ, score) history, with its uncertainty, and moves θ so as to keep learning where the
estimate is unsure (Thompson sampling), within the clinical limits. Real patients break the
model: other score scales, an optimum that moves, slow learners, maps that are not
quadratic. Each is met by a part of the model below, and where it cannot be met the reported
uncertainty says so rather than staying small.

**Units.** Scores are read in the session's own unit: the first ``N_S`` reaches are buffered,
their sample standard deviation is S (score units), and from reach N_S on the model sees
``y_i = (J_i − J_1) / S``, the buffered reaches first. Every prior that would be in score
points (the map's coefficients, κ, σ_0) is in units of S, so scores a·J + b (a > 0) give the
same y and the same θ sequence up to rounding (a test pins 1e-9); the first N_S θ follow the
prior, which involves no score. (Where the first N_S scores are all equal there is no spread
to use and S = 1 score unit.)

**Model.** With x = θ − θ_m (θ_m the middle of the safe range)::

    y_i = β·φ_i + e_i,   β = (c, g, q, κ),   φ_i = (1, ξ_i, ξ²_i, m_i)
    u(θ) = J_1 + S (c + g x + q x²)            the steady-state map; θ* = θ_m − g / (2q)
    m_i  = ρ m_{i−1} + |θ_i − θ_{i−1}| / Δθ_max  how much θ has just changed ("novelty")

ξ_i and ξ²_i are x and x² seen through the adaptation, an impulse response h with Σ h = 1
(unity gain). h is not known per patient, so K candidate responses run side by side and are
averaged by their evidence (below). Candidate k sees a share γ_k of a change at the relative
degree d and the rest through a first-order lag of pole p_k, written as a recursion so that
any time constant costs the same (h truncated at 12 lags could not hold the 10–30 reaches
some people take)::

    r_{k,i} = p_k r_{k,i−1} + (1 − p_k) x_{i−d−1},   ξ_{k,i} = γ_k x_{i−d} + (1 − γ_k) r_{k,i}

(the same for x², with r² its own state). γ < 0 is the undershoot of subject B. The five
default candidates have time constants −1/ln p of 1.4 (with an undershoot), 0.8, 4.5, 12 and
33 reaches. κ·m_i is the cost
of a change itself (the first reaches at a new θ are worse, whichever way θ moved); the
grey-box model has κ = 0, people need not. The lags before the first reach are θ_0: a person
arrives practised at it (as the simulated ones do).

**Estimator.** Per candidate, a Kalman filter on β (Bayesian linear regression made
recursive) from a Gaussian prior, with:

- *outliers*: a Student-t likelihood with ν degrees of freedom, applied as the weight
  ``w = (ν + 1) / (ν + z²)`` of the reach (z: its standardised prediction error), which divides
  the observation variance: a reach that went wrong counts for little;
- *drift*: before each reach the covariance grows by ``δ_i² d dᵀ`` with ``d = ∂β/∂θ*``
  ``= (2 q̂ x̂*, −2 q̂, 0, 0)``: θ* performs a random walk of δ_i per reach, while the curvature,
  the peak score and everything else are kept (forgetting all of β would forget the curvature
  too);
- *change detection*: a two-sided CUSUM of the mixture's standardised prediction error
  ``C±_i = max(0, C±_{i−1} ± z̃_i − k_c)``, z̃ clipped to ±3 (one failed reach cannot raise it
  alone) and divided by the root of its own running mean square (rate 1/20; a σ̂ that is off
  does not raise it either). It runs only while the sd of θ̂ is below g_c: a belief still open
  is exploring anyway, and only a closed one needs re-opening. While C = max(C+, C−) is above
  h_c/2 the walk speeds up, ``δ_i = δ + δ_c (2C/h_c − 1)``; when C passes h_c, θ* is taken to
  have moved: the covariance grows by ``Δ_c² d dᵀ`` after that reach's update and C restarts.
  The uncertainty re-opens, the Thompson targets spread again and the session looks for the
  new θ*; a stationary patient's errors rarely sum to h_c, so it rarely pays for it.
  Where κ is negative by more than z_κ of its posterior sds (``change_cost_gate``; 0, no
  gate, by default) the upward side is held at 0. Such a patient pays for each change of θ
  for several reaches, more than κ·m says (a cost that saturates and outlasts the novelty's
  decay), so the model's level sits between its poor reaches after a move and its good
  ones once adapted; a run of the good ones is then a rise, read as θ* moved, and the
  re-opened belief sends the session on more moves. An optimum that moves away from where a
  closed belief keeps the session shows as a fall, which still counts;
- *noise level*: σ² (in units of S²) is estimated on line from the standardised prediction
  errors, ``σ̂² = (n_0 σ_0² + Σ w e² σ̂²/s) / ((n_0 + Σ w) c_ν)`` with s the prediction
  variance and ``c_ν = E[w z²]/E[w]`` for Gaussian z (0.84 for ν = 8): the weighted mean
  square alone would report Gaussian noise 16 % too small, and every sd with it;
- *learning* (w > 0, the ``bayes-learning`` tuning): a patient who learns the task during the
  session costs several times more on the first reaches, whatever θ, and their noise grows
  with the cost; reach i's observation variance is taken as ``σ̂² (1 + w (1 − i/R)²₊)²``, so
  the first reaches, made while the patient learns, count little against the learnt ones
  (σ̂ itself is estimated on the learnt scale). The unit S, measured on those first reaches,
  is then far above the learnt noise, so the tuning also gives σ_0 little weight (n_0 = 0.5).
  It assumes the learning is over by reach R; a patient who does not learn pays for it with
  a slower start (the stationary suite settles later);
- *adaptation*: candidate k's log evidence ``ℓ_k = Σ log t_ν(e_i; s_i)`` (the prediction
  errors' Student-t density) gives its posterior weight ``π_k ∝ exp(ℓ_k)``.

**Estimate.** The candidates' posteriors of (g, q) are merged into one Gaussian with the
mixture's mean and covariance. θ* is the argmax of the quadratic it describes: where q is
negative by more than 4 sd and −g/2q lies 4 sd inside the range, the argmax is the smooth
ratio and its mean and sd are the delta method's (second order); elsewhere they come from S_q
fixed quasi-random samples of (g, q) (the R2 sequence through the normal quantile,
standardised to mean 0, variance 1, correlation 0), each sample's argmax being on a bound when
it is not concave, so the estimate respects concavity without forcing it on the data. θ̂ is
the mean argmax over the safe range. Its sd (`uncertainty`) is measured around θ̂ on the
argmax over the range widened by half its width on each side: a θ* that may lie beyond a
bound, or a map with no optimum, is not reported as certain at the bound (an estimate on the
bound with uncertainty 0 would claim what the data cannot show); the sd is at most 1.6.

**Warm start** (`with_prior`). An accepted θ_p with sd s_p (`base.Prior`) becomes the prior of
θ*: ``g = −2 x_p q + ε`` with ε independent of q, so θ* = θ_m + x_p − ε/2q, and ε's sd is set
so that the prior's own θ̂ sd equals ``√(s_p² + τ²)`` (τ: how far θ* may have moved since).
The accepted θ came from a concave map, so q keeps its prior mean with 4 of its sds on the
concave side. The session starts at θ_p (the first target is θ̂), explores as little as that sd
allows, and change detection finds a θ* that has moved.

**Policy.** Every ``H`` reaches a target is drawn, Thompson-style:
``T = θ̂ + clip(s_T·max(σ_θ̂, f_T)·z_m, ±c_T)``, with z_m the m-th term of a golden-ratio
(quasi-random, reproducible) normal sequence (z_0 = 0: the first target is θ̂ itself). The
probe centre walks to it, then a small dither probes around the centre::

    C_{i+1} = clip(C_i + k (T − C_i), C_i ± Δθ_max, θ_i ± Δθ_max, [θ_min + a, θ_max − a])
    θ_{i+1} = clip(C_{i+1} + a sin(ω_o (i+1)), θ_i ± Δθ_max, [θ_min, θ_max])

so, by construction, θ stays in range, |θ_{i+1} − θ_i| ≤ Δθ_max and |θ − C| ≤ a (the probe).
The spread of the targets shrinks with σ_θ̂: the session explores while the estimate is
unsure, and settles when it is not. The floor f_T (``explore_floor``, 0 by default) keeps a
settled session looking: its targets still spread by s_T·f_T around θ̂, and a map sampled
only at its peak says almost nothing about where the peak is (below). From reach R_w
(``wide_from``) a target is moreover at least w (``wide_probe``, 0 by default) from θ̂, on
the side its draw gives: ``T = θ̂ + sign(z_m)·max(|s_T·max(σ_θ̂, f_T)·z_m|, w)``, capped at
c_T as before (below, "Wide probes"); where the change-cost gate shows that a change of θ costs the
patient (κ below −z_κ sds, from the state before the reach), or where the caller says so
(`bayes_evidence`: a patient the evidence calls a learner), the target is drawn as it is.

**Moving optima: what the scores show, and where this breaks.** At the optimum the map is
flat, so a θ* that moves by Δ while the session sits at the old one lowers the expected score
by only |λ0|·Δ²: on the tuning population a median 0.58 noise sd for Δ = 0.3 and 0.06 for
Δ = 0.1. The CUSUM above (k_c = 0.5) barely rises on such a shift, and any detector that
rises faster re-opens stationary sessions for nothing. Measured on the tuning population
(population seed 1, 30 people × 3 sessions, `bayes-evidence-local` with this filter on both
sides; within ±0.1 at 150 reaches, its default first): re-opening the belief at the very
reach of the jump (an oracle's detector) finds 92 % of the `jump` optima against 47 %, so the
detection, not the search after it, is what is missing. A larger walk δ = 0.003 / 0.01 /
0.02 finds `drift` 17 / 42 / 72 %, `jump` 47 / 69 / 81 %, `stationary` 92 / 93 / 87 % (settle
31 / 34 / 120), but the walk keeps σ_θ̂ above 0.05, so the verdict is never `converged` on a
stationary patient (43 / 0 / 0 % of sessions). A likelihood-ratio CUSUM for θ* moved by ±Δ
(its level drop and slope term, Δ = 0.2–0.3) re-opened 19–43 % of stationary sessions at
thresholds of 3–4 nats (within 83–91 %) and found 28 % of the jumps at 6 (δ = 0.01); probing either
side of θ̂ once it rose did not find them sooner. A sixth candidate response with its own
walk of 0.015–0.03, weighed by its evidence, found `drift` 33–39 %, `jump` 56–62 %, with
`stationary` at 92–93 %, for a quarter more CPU a reach. A warm start's prior with τ = 0.15
finds 84–88 % of the optima that moved by 0.3 since the accepted session, but its targets
leave ±0.15 of the accepted θ in every session (the warm start's goal is to stay there when
it was right). The floor f_T is what the default takes (`registry`): f_T = 0.055 with s_T =
1.9, on the tuning population (100 people × 3 sessions) `jump` 40.3 % (37.7 % without),
`drift` 19.7 % (17.0 %), `asymmetric` 48.0 % (42.0 %), the warm start after a move of 0.3
48.3 % (40.0 %), `realistic-warm` 79.0 % (75.7 %), `stationary` 92.7 % in both, and θ kept
within ±0.15 of a right accepted θ in 95.7 % of warm starts (98.7 %). So a θ* that moves
within a session, or between sessions by more than the accepted sd, is found again only in a
minority of sessions, and the sd is then too small (2-sd coverage 35–54 % on `drift` and
`jump`): what it assumes is a θ* that stays put, or moves by less than about 0.1.

**Wide probes: what a settled session buys.** A quadratic's vertex from reaches at θ* ± d
has the sd σ / (2|λ0| d √n): on the grey-box population, 150 reaches at ±0.1 would find θ*
within ±0.1 for 83 % of the people on average, at ±0.2 for 97 %; so a session that has
settled onto the floor's ±0.1 learns little more, above all where σ/|λ0| ≥ 0.2 (the
stationary suite's hard part). Its misses there are mostly confident ones (sd 0.04–0.06, |θ̂
− θ*| 0.1–0.2): the reaches near θ̂ barely show the curvature, so q stays near its prior (−8
S, some 1.7 times too curved for those people), which shrinks the sd and pulls θ̂ towards
the reaches made. Targets at least w from θ̂ buy the information at a regret of about |λ0|
w² a reach. Chosen on the tuning population (population seed 1, 100 people × 3 sessions, the
registered ``bayes-learning-fit`` before its misfit check, sent wide in every session, two
noise seeds averaged; within ±0.1 of `stationary` / `asymmetric`): the floor alone 93.7 /
47.7 %; w = 0.2, 0.22, 0.25 and 0.3 from reach 31: 95.0 / 55.8, 95.5 / 55.2, 95.5 / 53.3 and
95.2 / 47.7 % (a kinked map's quadratic vertex is biased by about 0.3 d towards its
shallower side, so wider costs it again). As the θ̂ ± w pair in turn (a symmetric two-point
design: every target's x² the same, so it shows the slope and not the curvature)
`stationary` gained 0–1.3 points; with the targets held 12–20 reaches instead of 10 once
wide, up to 2.8, but `realistic-60` lost 8–13 points. Sent wide, a learner's fit read the
wider reaches of a bathtub as surer than they are (2-sd coverage of `realistic` 97.0 → 79.7
%, `-lag` 93.3 → 80.0 %), so the evidence personalizers send a session wide only while its
learner share p is below one half; and a patient who pays for a change of θ (the kinematic
one) pays for the wide moves too (sent wide regardless, before the misfit check, the default
found 22 of its 30 optima, 27 without wide probes), so where the change-cost gate reads that
cost the target is drawn as it is (25 of 30; 26 without the probes). With both, and the
misfit check the default has since (its targets drawn with the widened sd), on the tuning
population (noise seed 0): `stationary` 93.3 → 93.7 % (its hard part 83.3 → 85.3 %),
`asymmetric` 50.0 → 53.7 %, the `realistic` family and `short` within 0.4 points of before,
the warm start after a move of 0.3 found again in 71.7 % (58.7 %). The wide targets cost the
patient: `stationary`'s regret rises by 34 % (6.3 to 8.4 times the oracle's; `bo-limited`
10.8), `asymmetric`'s by 16 %, the realistic family's not at all. R_w = 31 keeps every
session as it was over its first 31 reaches: a warm start stays within ±0.15 of its accepted
θ as before.

=========================  ============  ==================================================
symbol                     unit          setting / meaning
=========================  ============  ==================================================
a                          θ units       ``dither_amplitude``: probe amplitude, ≤ 0.05
ω_o                        rad/iter      ``omega_o``: probe frequency
k                          —             ``optimizer_gain``: share of the way to T per reach
Δθ_max                     θ units       ``max_step``: largest change of θ per reach, ≤ 0.25
d                          reaches       ``relative_degree``: first lag the score shows
γ_k, p_k                   —, —          ``lag_feedthrough``, ``lag_pole``: candidate h
N_S                        reaches       ``unit_reaches``: first scores whose spread is S
S                          score units   the session's unit (state ``unit``)
β_0, std                   S, S/θ, S/θ²  ``prior_mean``, ``prior_std`` of (c, g, q)
κ prior std                S             ``novelty_prior_std`` (prior mean 0)
ρ                          —             ``novelty_decay``
σ_0, n_0                   S, reaches    ``sigma_0``, ``sigma_weight``: prior of σ
ν                          —             ``outlier_dof``
δ                          θ/reach       ``drift``
k_c, h_c                   —, —          ``change_allowance``, ``change_threshold`` (CUSUM)
g_c                        θ units       ``change_gate``: the CUSUM runs while sd < g_c
δ_c                        θ/reach       ``change_drift``: extra walk as the CUSUM rises
z_κ                        sds           ``change_cost_gate``: κ below −z_κ sds: only falls count
Δ_c                        θ units       ``change_jump``: the move of θ* a detection opens
τ                          θ units       ``prior_floor``: between-session move of θ*
s_T, c_T, H                —, θ, reaches ``explore_scale``, ``explore_cap``, ``explore_hold``
f_T                        θ units       ``explore_floor``: the least sd targets are drawn with
w, R_w                     θ, reaches    ``wide_probe``, ``wide_from``: wide targets
S_q                        —             ``samples``: quasi-random posterior samples
w, R                       —, reaches    ``learning_weight``, ``learning_reaches``
=========================  ============  ==================================================

The defaults were chosen on the tuning populations only (`personalizer.scenarios`, population
seed 1, three sessions per person), never on A, B or the held-out populations. The prior is
set from the paper, not from the population: θ* anywhere in the safe range, curvature −2q
around the paper's two identified subjects (about 8 S with S near their noise) with a wide
spread, the score level free. s_T, H and c_T set the trade-off between finding θ* and the
regret of looking (the benchmark's regret). δ, k_c, h_c, δ_c and Δ_c trade following a moving θ*
against a steady θ̂ and a confident verdict when nothing moves: a larger δ makes the sd honest
under a slow drift but keeps it above the verdict's ±0.1 for stationary patients too; a lower
h_c finds jumps sooner and re-opens stationary sessions for nothing. The quasi-random
sequences (targets and posterior samples) are the same in every session, so a session is
reproducible from its scores alone.
"""

import dataclasses
import functools
import math
from typing import Any, ClassVar

import numpy as np
from scipy.special import ndtri

from personalizer import base, task

MAX_CANDIDATES, MAX_REACHES_KEPT, MAX_SAMPLES = 8, 64, 4096
"""What one session may cost: K candidate responses (state K·25 numbers), N_S reaches of the
unit and d + 1 of θ kept (state about 2·N_S + d numbers), S posterior samples (work K·S per
reach)."""

_GOLDEN = (math.sqrt(5) - 1) / 2
_R2 = (0.7548776662466927, 0.5698402909980532)
"""The R2 low-discrepancy sequence's steps (1/ρ, 1/ρ² for the plastic number ρ)."""
_SCORE_LIMIT = 1e100
"""Standardised scores (and squared standardised errors) are clipped here: no reach scores
near it, and beyond it the arithmetic would overflow. θ stays in range whatever the scores."""
_MISFIT_RATE = 0.05
_SURE = 4.0
"""Standard deviations of margin from which the argmax is taken as the smooth ratio −g/2q."""
_DRIFT_CURVATURE = 0.5
"""S/θ²: the least |q| used to point the drift direction (q̂ is a noisy estimate)."""
_EXPLORE, _EXPLOIT, _INIT = (base.MODES.index(m) for m in ("explore", "exploit", "init"))


@dataclasses.dataclass(frozen=True)
class BayesQuadraticSettings(base.Settings):
    """Tuning of `BayesQuadraticPersonalizer`; the symbols are the module doc's."""

    dither_amplitude: float = 0.02
    """a, θ units: amplitude of the probe around the centre C (subjects accept a ≤ 0.05)."""
    optimizer_gain: float = 1.0
    """k: share of the distance from C to the target covered per reach, before the step limit."""
    init_iterations: int = 0
    """Reaches held at θ_0 before the first move (the model needs no initialisation period)."""
    max_step: float = task.MAX_STEP
    """Δθ_max, θ units: the largest |θ_{i+1} − θ_i|, probe included (at most 0.25)."""
    relative_degree: int = 1
    """d, reaches: the score of reach i shows θ from reach i − d back (grey-box model: 1)."""
    lag_feedthrough: tuple[float, ...] = (-0.2, 0.9, 0.3, 0.15, 0.05)
    """γ_k: share of a change of the map seen at lag d, one entry per candidate response."""
    lag_pole: tuple[float, ...] = (0.5, 0.3, 0.8, 0.92, 0.97)
    """p_k: pole of the rest of candidate k's response (same length as ``lag_feedthrough``)."""
    unit_reaches: int = 4
    """N_S, reaches: the spread of the first N_S scores is the session's score unit S."""
    prior_mean: tuple[float, float, float] = (0.0, 0.0, -8.0)
    """Prior mean of (c, g, q) in units of S: score at θ_m minus the first; slope; curvature/2."""
    prior_std: tuple[float, float, float] = (6.0, 11.0, 6.0)
    """Prior standard deviations of (c, g, q): S, S/θ, S/θ²."""
    novelty_prior_std: float = 1.7
    """Prior sd of κ, S per unit of m (a full step Δθ_max just made gives m = 1)."""
    novelty_decay: float = 0.5
    """ρ: how much of the novelty of a change is left one reach later."""
    sigma_0: float = 1.0
    """σ_0, S: prior guess of the reach-to-reach noise."""
    sigma_weight: float = 4.0
    """n_0, reaches: weight of σ_0 against the measured prediction errors."""
    outlier_dof: float = 8.0
    """ν: degrees of freedom of the Student-t likelihood (math.inf: Gaussian, no robustness)."""
    drift: float = 0.003
    """δ, θ units per reach: standard deviation of the random walk assumed for θ*."""
    change_allowance: float = 0.5
    """k_c: standardised prediction error a change must exceed on average to count."""
    change_threshold: float = 6.0
    """h_c: the CUSUM level at which θ* is taken to have moved."""
    change_jump: float = 0.4
    """Δ_c, θ units: standard deviation of the move of θ* assumed when a change is detected."""
    change_gate: float = 0.1
    """θ units: the CUSUM runs only while the sd of θ̂ is below this (the belief has closed)."""
    change_drift: float = 0.04
    """θ units per reach: the random walk of θ* added in proportion to the CUSUM's level."""
    change_cost_gate: float = 0.0
    """z_κ, sds: where κ (the cost of a change of θ) is negative by more than z_κ of its
    posterior sds, the CUSUM's upward side is held at 0: only a fall of the scores counts
    (0: no gate, a rise always counts too)."""
    prior_floor: float = 0.0
    """τ, θ units: how far θ* may have moved since an accepted session (added to its sd)."""
    explore_scale: float = 1.6
    """s_T: Thompson targets are drawn with s_T times the posterior sd of θ*."""
    explore_cap: float = 0.3
    """c_T, θ units: the largest distance of a target from θ̂."""
    explore_floor: float = 0.0
    """f_T, θ units: the least sd the targets are drawn with (a session keeps looking)."""
    explore_hold: int = 10
    """H, reaches: a target is kept this long (adaptation settles; the move costs less)."""
    wide_probe: float = 0.0
    """w, θ units: from reach ``wide_from`` on, the least distance of a target from θ̂."""
    wide_from: int = 31
    """R_w: the first reach whose target is at least w from θ̂ (a warm start stays near its θ
    before it)."""
    samples: int = 32
    """S: quasi-random samples of the posterior used for θ̂ and its sd."""
    learning_weight: float = 0.0
    """w: how much noisier the first reach is than a learnt one (sd ratio 1 + w; 0: none)."""
    learning_reaches: float = 30.0
    """R, reaches: the reach from which the noise is a learnt patient's."""

    BOUNDS: ClassVar[base.Bounds] = {
        "dither_amplitude": (0.001, task.MAX_PROBE),
        "optimizer_gain": (1e-3, 1.0),
        "max_step": (1e-3, task.HARD_MAX_STEP),
        "relative_degree": (0, MAX_REACHES_KEPT),
        "lag_feedthrough": (-10.0, 10.0),
        "lag_pole": (0.0, 0.999),
        "unit_reaches": (2, MAX_REACHES_KEPT),
        "prior_mean": (-1e3, 1e3),
        "prior_std": (1e-3, 1e3),
        "novelty_prior_std": (1e-3, 1e3),
        "novelty_decay": (0.0, 0.999),
        "sigma_0": (1e-3, 1e3),
        "sigma_weight": (1e-3, 1e4),
        "outlier_dof": (0.1, math.inf),
        "drift": (0.0, 1.0),
        "change_allowance": (0.0, 100.0),
        "change_threshold": (1e-3, math.inf),
        "change_jump": (0.0, 2.5),
        "change_gate": (0.0, 2.5),
        "change_drift": (0.0, 1.0),
        "change_cost_gate": (0.0, 1000.0),
        "prior_floor": (0.0, 2.5),
        "explore_scale": (0.0, 100.0),
        "explore_cap": (0.0, 2.5),
        "explore_floor": (0.0, 2.5),
        "explore_hold": (1, 1000),
        "wide_probe": (0.0, 2.5),
        "wide_from": (1, 100_000),
        "samples": (3, MAX_SAMPLES),
        "learning_weight": (0.0, 100.0),
        "learning_reaches": (1.0, 1000.0),
    }

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0 < self.max_step <= task.HARD_MAX_STEP:
            raise ValueError(f"max_step must be in (0, {task.HARD_MAX_STEP}]")
        if not self.dither_amplitude <= task.MAX_PROBE:
            raise ValueError(f"dither_amplitude must be at most {task.MAX_PROBE}")
        if len(self.lag_feedthrough) != len(self.lag_pole) or not self.lag_pole:
            raise ValueError("lag_feedthrough and lag_pole need one entry per candidate")
        if not all(0 <= p < 1 for p in self.lag_pole):
            raise ValueError("lag_pole entries must be in [0, 1)")
        if self.relative_degree < 0:
            raise ValueError("relative_degree must be >= 0")
        if self.unit_reaches < 2:
            raise ValueError("unit_reaches must be at least 2 (a spread needs two scores)")
        if len(self.prior_mean) != 3 or len(self.prior_std) != 3:
            raise ValueError("prior_mean and prior_std have three entries: c, g, q")
        positive = (
            *self.prior_std,
            self.novelty_prior_std,
            self.sigma_0,
            self.sigma_weight,
            self.outlier_dof,
            self.explore_hold,
            self.samples,
            self.change_threshold,
        )
        if min(positive) <= 0:
            raise ValueError(
                "prior sds, sigma_0, sigma_weight, outlier_dof, explore_hold, samples and "
                "change_threshold must be > 0"
            )
        nonnegative = (
            self.drift,
            self.explore_scale,
            self.explore_cap,
            self.change_allowance,
            self.change_jump,
            self.prior_floor,
        )
        if min(nonnegative) < 0 or self.learning_weight < 0:
            raise ValueError(
                "drift, explore_scale, explore_cap, change_allowance, change_jump, "
                "prior_floor and learning_weight must be >= 0"
            )
        if not self.learning_reaches > 0:
            raise ValueError("learning_reaches must be > 0")
        if not 0 <= self.novelty_decay < 1:
            raise ValueError("novelty_decay must be in [0, 1)")
        if len(self.lag_pole) > MAX_CANDIDATES:
            raise ValueError(f"at most {MAX_CANDIDATES} candidate responses")
        if max(self.unit_reaches, self.relative_degree) > MAX_REACHES_KEPT:
            raise ValueError(f"unit_reaches and relative_degree must be at most {MAX_REACHES_KEPT}")
        if self.samples > MAX_SAMPLES:
            raise ValueError(f"samples must be at most {MAX_SAMPLES}")


@dataclasses.dataclass(frozen=True)
class BayesQuadraticState:
    iteration: int
    """Index of the next reach, from 1."""
    theta: np.ndarray
    """(n,) θ for the next reach."""
    theta_hat: np.ndarray
    """(n,) θ̂: posterior mean of θ*."""
    uncertainty: np.ndarray
    """(n,) posterior standard deviation of θ*, θ units."""
    centre: np.ndarray
    """(n,) C: the probe centre."""
    target: np.ndarray
    """(n,) T: where C is heading."""
    first: np.ndarray
    """(n, N_S, 2) θ and score of the first N_S reaches (what the unit S is measured on)."""
    unit: np.ndarray
    """(n,) S, score units (0 until reach N_S)."""
    score_ref: np.ndarray
    """(n,) J_1, the first score (0 before it)."""
    history: np.ndarray
    """(n, d + 1) θ of the last d + 1 learnt reaches, the latest first."""
    lagged: np.ndarray
    """(n, K, 2) r_k and r²_k: the slow part of each candidate response, of x and x²."""
    novelty: np.ndarray
    """(n,) m."""
    mean: np.ndarray
    """(n, K, 4) posterior mean of β in units of S, per candidate response."""
    cov: np.ndarray
    """(n, K, 4, 4) posterior covariance of β."""
    noise_sum: np.ndarray
    """(n, K) Σ w e² σ̂²/s."""
    weight_sum: np.ndarray
    """(n, K) Σ w."""
    log_evidence: np.ndarray
    """(n, K) ℓ_k."""
    cusum: np.ndarray
    """(n, 2) the upward and downward CUSUM of the standardised prediction errors."""
    misfit: np.ndarray
    """(n,) running mean square of the standardised prediction errors (1 when σ̂ is right)."""


def _midpoint(settings: BayesQuadraticSettings) -> float:
    return (settings.theta_min + settings.theta_max) / 2


@functools.lru_cache(maxsize=16)
def _normal_samples(samples: int) -> tuple[np.ndarray, np.ndarray]:
    """S quasi-random standard-normal pairs (the R2 sequence through the normal quantile),
    standardised so that their means, variances and correlation are exactly 0, 1 and 0 (a
    few dozen points of the sequence are off by up to a tenth, which would shrink or widen
    every sd by as much)."""
    m = np.arange(1, samples + 1)
    z1, z2 = (ndtri((0.5 + m * step) % 1.0) for step in _R2)
    z1 = z1 - z1.mean()
    z2 = z2 - z2.mean()
    z2 = z2 - z1 * (z1 @ z2) / (z1 @ z1)
    return z1 / z1.std(), z2 / z2.std()


def _quasi_normal(m: int) -> float:
    """The m-th term of a golden-ratio normal sequence: 0, −1.18, 0.63, −0.37, 1.91, …"""
    return float(ndtri((0.5 + m * _GOLDEN) % 1.0))


def _mix(weights: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Σ_k π_k v_k over the candidates (axis 0), one candidate at a time: a fixed order."""
    out = weights[0] * values[0]
    for k in range(1, len(weights)):
        out = out + weights[k] * values[k]
    return out


def _estimate(
    settings: BayesQuadraticSettings, mean: np.ndarray, cov: np.ndarray, weights: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """θ̂ and its sd from the candidates' posteriors, `mean` (4, K, n), `cov` (4, 4, K, n) and
    `weights` (K, n): the argmax of the quadratic whose (g, q) follow the moment-matched
    mixture, by the delta method where that argmax is smooth, from samples elsewhere.

    θ̂ is the mean of the argmax over the safe range; the sd is measured around θ̂ on the
    argmax over a range widened by half its width on each side, so a θ* that may lie beyond a
    bound is not reported as certain at it."""
    g0, q0 = _mix(weights, mean[1]), _mix(weights, mean[2])
    dg, dq = mean[1] - g0, mean[2] - q0
    vgg = _mix(weights, cov[1, 1] + dg * dg)
    vgq = _mix(weights, cov[1, 2] + dg * dq)
    vqq = _mix(weights, cov[2, 2] + dq * dq)
    r = (settings.theta_max - settings.theta_min) / 2
    # Where the curvature is surely negative and the peak surely inside, the argmax is the
    # smooth ratio −g/2q: its mean and sd to second order (the delta method) need no samples.
    with np.errstate(divide="ignore", invalid="ignore"):  # q0 = 0 rows are sampled below
        x_hat = -0.5 * (g0 / q0 - vgq / (q0 * q0) + g0 * vqq / (q0 * q0 * q0))
        ratio = g0 / q0
        var = 0.25 * (vgg - 2 * ratio * vgq + ratio * ratio * vqq) / (q0 * q0)
    sure = (q0 < 0) & (q0 * q0 > _SURE**2 * vqq)
    with np.errstate(invalid="ignore"):
        sure &= np.abs(x_hat) + _SURE * np.sqrt(np.maximum(var, 0.0)) < r
    rows = np.flatnonzero(~sure)
    if len(rows):
        x_hat[rows], var[rows] = _sampled(
            settings, g0[rows], q0[rows], vgg[rows], vgq[rows], vqq[rows]
        )
    return x_hat + _midpoint(settings), np.sqrt(np.maximum(var, 0.0))


def _sampled(
    settings: BayesQuadraticSettings,
    g0: np.ndarray,
    q0: np.ndarray,
    vgg: np.ndarray,
    vgq: np.ndarray,
    vqq: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """x̂ and var from S quasi-random samples of (g, q): the argmax may be on a bound."""
    z1, z2 = _normal_samples(settings.samples)
    l11 = np.sqrt(np.maximum(vgg, 1e-12))
    l21 = vgq / l11
    l22 = np.sqrt(np.maximum(vqq - l21 * l21, 1e-12))
    r = (settings.theta_max - settings.theta_min) / 2
    x = np.multiply.outer(l11, z1)
    x += g0[:, None]
    curvature = np.multiply.outer(-2 * l21, z1)
    curvature += np.multiply.outer(-2 * l22, z2)
    curvature += -2 * q0[:, None]
    # The argmax over x in [−2r, 2r]: the peak −g/2q clipped when q < 0; when q ≥ 0 the bound
    # on the side of g's sign, which is what g / (+0) = ±inf clipped gives. (fmax/fmin: a 0/0
    # sample lands on a bound instead of spreading a NaN.)
    np.fmax(curvature, 0.0, out=curvature)
    with np.errstate(divide="ignore", invalid="ignore"):
        np.divide(x, curvature, out=x)
    np.fmax(x, -2 * r, out=x)
    np.fmin(x, 2 * r, out=x)
    x_hat = np.mean(np.clip(x, -r, r), axis=-1)
    wide_mean = np.mean(x, axis=-1)
    np.multiply(x, x, out=x)
    return x_hat, np.mean(x, axis=-1) - 2 * x_hat * wide_mean + x_hat * x_hat


def _prior(settings: BayesQuadraticSettings) -> tuple[np.ndarray, np.ndarray]:
    mean = np.array([*settings.prior_mean, 0.0])
    cov = np.diag(np.array([*settings.prior_std, settings.novelty_prior_std]) ** 2)
    return mean, cov


def _components(state: BayesQuadraticState) -> tuple[np.ndarray, np.ndarray]:
    """The state's β posterior as (4, K, n) and (4, 4, K, n): one contiguous row per
    component and candidate, so the filter's arithmetic runs over whole rows of subjects."""
    return (
        np.ascontiguousarray(state.mean.transpose(2, 1, 0)),
        np.ascontiguousarray(state.cov.transpose(2, 3, 1, 0)),
    )


def _subjects_first(mean: np.ndarray, cov: np.ndarray) -> dict[str, np.ndarray]:
    """The inverse of `_components` (views: no copy)."""
    return {"mean": mean.transpose(2, 1, 0), "cov": cov.transpose(3, 2, 0, 1)}


def _theta_estimate(settings: BayesQuadraticSettings, state: BayesQuadraticState):
    """θ̂ and its sd of a state's posterior (see `_estimate`)."""
    mean, cov = _components(state)
    return _estimate(settings, mean, cov, _weights(state.log_evidence.T))


def initial_state(settings: BayesQuadraticSettings, n: int) -> BayesQuadraticState:
    k = len(settings.lag_pole)
    prior_mean, prior_cov = _prior(settings)
    theta = np.full(n, settings.theta_0)
    a = settings.dither_amplitude
    centre = np.clip(theta, settings.theta_min + a, settings.theta_max - a)
    x_0 = settings.theta_0 - _midpoint(settings)
    state = BayesQuadraticState(
        iteration=1,
        theta=theta,
        theta_hat=np.zeros(n),
        uncertainty=np.zeros(n),
        centre=centre,
        target=centre.copy(),
        first=np.zeros((n, settings.unit_reaches, 2)),
        unit=np.zeros(n),
        score_ref=np.zeros(n),
        history=np.full((n, settings.relative_degree + 1), settings.theta_0),
        lagged=np.broadcast_to(np.array([x_0, x_0 * x_0]), (n, k, 2)).copy(),
        novelty=np.zeros(n),
        mean=np.broadcast_to(prior_mean, (n, k, 4)).copy(),
        cov=np.broadcast_to(prior_cov, (n, k, 4, 4)).copy(),
        noise_sum=np.zeros((n, k)),
        weight_sum=np.zeros((n, k)),
        log_evidence=np.zeros((n, k)),
        cusum=np.zeros((n, 2)),
        misfit=np.ones(n),
    )
    theta_hat, uncertainty = _theta_estimate(settings, state)
    return dataclasses.replace(state, theta_hat=theta_hat, uncertainty=uncertainty)


def with_prior(
    settings: BayesQuadraticSettings, state: BayesQuadraticState, prior: base.Prior
) -> BayesQuadraticState:
    """The initial belief on θ* set to the accepted N(θ_p, sd² + τ²), the curvature's kept."""
    sd = math.hypot(prior.sd, settings.prior_floor)
    x_p = prior.theta - _midpoint(settings)
    q_mean = settings.prior_mean[2]
    # the accepted θ came from a concave map (a not-found result cannot be accepted as found):
    # q's prior keeps its mean with four sds of it on the concave side
    q_sd = min(settings.prior_std[2], abs(q_mean) / 4)

    def belief(epsilon_sd: float) -> BayesQuadraticState:
        # g = −2 x_p q + ε, ε ~ N(0, ε_sd²) independent of q: θ* = θ_m + x_p − ε / 2q
        mean, cov = state.mean.copy(), state.cov.copy()
        mean[..., 1] = -2 * x_p * q_mean
        cov[..., 1, 1] = (2 * x_p * q_sd) ** 2 + epsilon_sd**2
        cov[..., 1, 2] = cov[..., 2, 1] = -2 * x_p * q_sd**2
        cov[..., 2, 2] = q_sd**2
        return dataclasses.replace(state, mean=mean, cov=cov)

    # ε's sd is scaled once so that the sd of θ* the prior gives is the accepted one (1/q's
    # spread would otherwise widen it by about a fifth)
    _, first_sd = _theta_estimate(settings, belief(2 * abs(q_mean) * sd))
    prior_state = belief(2 * abs(q_mean) * sd * sd / first_sd)
    theta_hat, uncertainty = _theta_estimate(settings, prior_state)
    return dataclasses.replace(prior_state, theta_hat=theta_hat, uncertainty=uncertainty)


def _moved(
    settings: BayesQuadraticSettings, mean: np.ndarray, size: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray]:
    """(d_0, d_1) of d = size · ∂β/∂θ* at the current estimate: θ* moving by `size` (θ units,
    per subject) while the curvature and the peak score stay moves c and g only."""
    q = np.minimum(mean[2], -_DRIFT_CURVATURE)
    lo, hi = settings.theta_min - _midpoint(settings), settings.theta_max - _midpoint(settings)
    d1 = -2 * q * size
    return np.clip(mean[1] / (2 * q), -hi, -lo) * d1, d1


@functools.cache
def _gaussian_efficiency(nu: float) -> float:
    """E[w z²] / E[w] for Gaussian z and the Student-t weight w = (ν + 1)/(ν + z²): how much
    the weighted mean square of the errors underestimates the variance of Gaussian noise
    (0.84 for ν = 8), by Gauss–Hermite quadrature."""
    if math.isinf(nu):
        return 1.0
    z, w = np.polynomial.hermite_e.hermegauss(64)
    weight = (nu + 1) / (nu + z * z)
    return float(np.sum(w * weight * z * z) / np.sum(w * weight))


@functools.cache
def _candidates(settings: BayesQuadraticSettings) -> tuple[np.ndarray, np.ndarray]:
    """p_k and γ_k as (K, 1) columns."""
    return np.array(settings.lag_pole)[:, None], np.array(settings.lag_feedthrough)[:, None]


def _learn(
    settings: BayesQuadraticSettings,
    state: BayesQuadraticState,
    theta: np.ndarray,
    y: np.ndarray,
    first: bool,
    reach: int,
) -> BayesQuadraticState:
    """The model told reach `reach` (from 1): θ applied, y its score in units of S relative
    to J_1."""
    d, mid = settings.relative_degree, _midpoint(settings)
    poles, gamma = _candidates(settings)
    x_old = state.history[:, d] - mid
    lagged = state.lagged.transpose(2, 1, 0)
    slow_linear = poles * lagged[0] + (1 - poles) * x_old
    slow_square = poles * lagged[1] + (1 - poles) * (x_old * x_old)
    history = np.concatenate([theta[:, None], state.history[:, :-1]], axis=1)
    novelty = (
        settings.novelty_decay * state.novelty
        + np.abs(theta - state.history[:, 0]) / settings.max_step
    )
    x = history[:, d] - mid
    phi = (
        None,
        gamma * x + (1 - gamma) * slow_linear,
        gamma * (x * x) + (1 - gamma) * slow_square,
        novelty,
    )

    mean, packed = _components(state)
    cov = [list(row) for row in packed]
    cusum = state.cusum.T
    if not first:
        # θ* walks, faster while the CUSUM says the predictions are drifting off
        level = np.maximum(cusum[0], cusum[1]) / settings.change_threshold
        size = settings.drift + settings.change_drift * np.maximum(2 * level - 1, 0.0)
        # cov + d dᵀ: only the c and g rows change (new arrays; the state's stay as they were)
        d0, d1 = _moved(settings, mean, size)
        cov[0][0] = cov[0][0] + d0 * d0
        cov[0][1] = cov[1][0] = cov[0][1] + d0 * d1
        cov[1][1] = cov[1][1] + d1 * d1
    noise_sum, weight_sum = state.noise_sum.T, state.weight_sum.T
    sigma2 = (
        (settings.sigma_weight * settings.sigma_0**2 + noise_sum)
        / (settings.sigma_weight + weight_sum)
        / _gaussian_efficiency(settings.outlier_dof)
    )
    # P φ, φᵀ P φ and φᵀ β, with φ_0 = 1
    cov_phi = [
        cov[a][0] + cov[a][1] * phi[1] + cov[a][2] * phi[2] + cov[a][3] * phi[3] for a in range(4)
    ]
    spread = cov_phi[0] + cov_phi[1] * phi[1] + cov_phi[2] * phi[2] + cov_phi[3] * phi[3]
    error = y - (mean[0] + mean[1] * phi[1] + mean[2] * phi[2] + mean[3] * phi[3])
    # a learner's first reaches are noisier: their variance is scaled by (1 + w (1 − i/R)²₊)²
    early = max(0.0, 1 - reach / settings.learning_reaches)
    learnt = sigma2
    sigma2 = sigma2 * (1 + settings.learning_weight * early * early) ** 2
    variance = sigma2 + spread
    z2 = np.minimum(error * error / variance, _SCORE_LIMIT)
    nu = settings.outlier_dof
    if math.isinf(nu):
        weight, log_density = np.ones_like(z2), -0.5 * np.log(variance) - 0.5 * z2
    else:
        weight = (nu + 1) / (nu + z2)
        log_density = -0.5 * np.log(variance) - 0.5 * (nu + 1) * np.log1p(z2 / nu)
    log_evidence = state.log_evidence.T
    prior_weights = _weights(log_evidence)
    if not first:
        log_evidence = log_evidence + log_density

    # change detection: a CUSUM of the mixture's standardised prediction error, clipped (one
    # outlier cannot raise it alone) and measured against its own running mean square (a σ̂
    # that is off does not raise it either); it runs only while the belief has closed
    z = np.clip(_mix(prior_weights, error) / np.sqrt(_mix(prior_weights, variance)), -3, 3)
    misfit = state.misfit
    if not first:
        misfit = misfit + _MISFIT_RATE * (z * z - misfit)
        z = z / np.sqrt(misfit)
        k_c = settings.change_allowance
        cusum = np.maximum(cusum + np.stack([z - k_c, -z - k_c]), 0.0)
        if settings.change_cost_gate > 0:
            costly = _change_costs(settings.change_cost_gate, prior_weights, mean[3], cov[3][3])
            cusum[0] = np.where(costly, 0.0, cusum[0])
        cusum = np.where(state.uncertainty < settings.change_gate, cusum, 0.0)

    innovation = sigma2 / weight + spread
    gain = [c / innovation for c in cov_phi]
    mean = np.stack([mean[a] + gain[a] * error for a in range(4)])
    updated = np.empty_like(packed)
    for a in range(4):
        for b in range(a, 4):
            np.multiply(cov_phi[a], gain[b], out=updated[a, b])
            np.subtract(cov[a][b], updated[a, b], out=updated[a, b])
            if b > a:
                updated[b, a] = updated[a, b]
    changed = np.maximum(cusum[0], cusum[1]) > settings.change_threshold
    if np.any(changed):
        d0, d1 = _moved(settings, mean, np.where(changed, settings.change_jump, 0.0))
        updated[0, 0] += d0 * d0
        updated[0, 1] += d0 * d1
        updated[1, 0] = updated[0, 1]
        updated[1, 1] += d1 * d1
        cusum = np.where(changed, 0.0, cusum)
    return dataclasses.replace(
        state,
        history=history,
        lagged=np.stack([slow_linear, slow_square]).transpose(2, 1, 0),
        novelty=novelty,
        **_subjects_first(mean, updated),
        noise_sum=(noise_sum + weight * z2 * learnt).T,
        weight_sum=(weight_sum + weight).T,
        log_evidence=log_evidence.T,
        cusum=cusum.T,
        misfit=misfit,
    )


def _change_costs(
    gate: float, weights: np.ndarray, kappa: np.ndarray, kappa_var: np.ndarray
) -> np.ndarray:
    """Where the mixture's κ (from the candidates' means and variances, (K, n) each) is
    negative by more than `gate` of its sds: a change of θ costs this patient."""
    mean = _mix(weights, kappa)
    spread = _mix(weights, kappa_var + kappa * kappa) - mean * mean
    return mean < -gate * np.sqrt(np.maximum(spread, 0.0))


def _weights(log_evidence: np.ndarray) -> np.ndarray:
    """π_k ∝ exp(ℓ_k) from (K, n) log evidences."""
    top = log_evidence[0]
    for k in range(1, len(log_evidence)):
        top = np.maximum(top, log_evidence[k])
    evidence = np.exp(log_evidence - top)
    total = evidence[0]
    for k in range(1, len(evidence)):
        total = total + evidence[k]
    return evidence / total


def _standardised(scores: np.ndarray, ref: np.ndarray, unit: np.ndarray) -> np.ndarray:
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return np.clip((scores - ref) / unit, -_SCORE_LIMIT, _SCORE_LIMIT)


def _score_unit(scores: np.ndarray) -> np.ndarray:
    """S: the sample sd of the first scores (1 where they are all equal: no spread to use)."""
    with np.errstate(over="ignore", invalid="ignore"):
        centred = scores - np.mean(scores, axis=-1, keepdims=True)
        unit = np.sqrt(np.sum(centred * centred, axis=-1) / (scores.shape[-1] - 1))
    return np.where(np.isfinite(unit) & (unit > 0), unit, 1.0)


def move(
    settings: BayesQuadraticSettings,
    state: BayesQuadraticState,
    theta_hat: np.ndarray,
    uncertainty: np.ndarray,
    wide: np.ndarray | bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The policy (module doc): the target T, the probe centre C, the next θ and the mode,
    from the estimate after reach `state.iteration` (made at `state.theta`); `wide` False
    where the session's targets are not to be sent at least w from θ̂."""
    i, theta = state.iteration, state.theta
    a, max_step = settings.dither_amplitude, settings.max_step
    lo, hi = settings.theta_min + a, settings.theta_max - a
    holding = i <= settings.init_iterations
    target = state.target
    draw = i - settings.init_iterations - 1
    if not holding and draw % settings.explore_hold == 0:
        z = _quasi_normal(draw // settings.explore_hold)
        spread = np.maximum(uncertainty, settings.explore_floor)
        offset = settings.explore_scale * spread * z
        if z and settings.wide_probe > 0 and i >= settings.wide_from:
            kept = ~np.asarray(wide)
            if settings.change_cost_gate > 0:  # a patient who pays for a change is not sent wide
                weights = _weights(state.log_evidence.T)
                kappa, kappa_var = state.mean[:, :, 3].T, state.cov[:, :, 3, 3].T
                kept = kept | _change_costs(settings.change_cost_gate, weights, kappa, kappa_var)
            away = np.where(kept, np.abs(offset), np.maximum(np.abs(offset), settings.wide_probe))
            offset = math.copysign(1.0, z) * away
        cap = settings.explore_cap
        target = np.clip(theta_hat + np.clip(offset, -cap, cap), lo, hi)
    centre = state.centre
    if not holding:
        centre = base.limit_step(
            centre, centre + settings.optimizer_gain * (target - centre), max_step
        )
        centre = np.clip(base.limit_step(theta, centre, max_step), lo, hi)
    probe = 0.0 if holding else a * math.sin(settings.omega_o * (i + 1))
    next_theta = base.limit_step(theta, centre + probe, max_step)
    next_theta = np.clip(next_theta, settings.theta_min, settings.theta_max)
    if holding:
        mode = np.full(len(theta), _INIT)
    else:
        mode = np.where(np.abs(target - theta_hat) > a, _EXPLORE, _EXPLOIT)
    return target, centre, next_theta, mode


def step(
    settings: BayesQuadraticSettings, state: BayesQuadraticState, scores: np.ndarray
) -> tuple[BayesQuadraticState, base.StepOutput]:
    """One reach's update for every subject; `scores` (n,) were measured at `state.theta`."""
    base.check_scores(scores)
    i, theta = state.iteration, state.theta
    n_s = settings.unit_reaches
    score_ref = scores.copy() if i == 1 else state.score_ref
    first, unit, model = state.first, state.unit, state
    if i <= n_s:
        first = first.copy()
        first[:, i - 1, 0], first[:, i - 1, 1] = theta, scores
    if i == n_s:
        unit = _score_unit(first[:, :, 1])
        for j in range(n_s):
            y = _standardised(first[:, j, 1], score_ref, unit)
            model = _learn(settings, model, first[:, j, 0], y, j == 0, j + 1)
    elif i > n_s:
        y = _standardised(scores, score_ref, unit)
        model = _learn(settings, model, theta, y, False, i)

    mean, cov = _components(model)
    weights = _weights(model.log_evidence.T)
    theta_hat, uncertainty = _estimate(settings, mean, cov, weights)
    # absurd scores can overflow a setting without robustness (ν = inf): then hold the estimate
    finite = np.isfinite(theta_hat) & np.isfinite(uncertainty)
    theta_hat = np.where(finite, theta_hat, state.theta_hat)
    uncertainty = np.where(finite, uncertainty, state.uncertainty)

    beta = [_mix(weights, mean[c]) * unit for c in range(3)]
    x = theta - _midpoint(settings)
    gradient = beta[1] + 2 * beta[2] * x
    filtered = score_ref + beta[0] + (beta[1] + beta[2] * x) * x

    target, centre, next_theta, mode = move(settings, state, theta_hat, uncertainty)

    new_state = dataclasses.replace(
        model,
        iteration=i + 1,
        theta=next_theta,
        theta_hat=theta_hat,
        uncertainty=uncertainty,
        centre=centre,
        target=target,
        first=first,
        unit=unit,
        score_ref=score_ref,
    )
    output = base.StepOutput(
        theta=next_theta,
        theta_hat=theta_hat,
        filtered_score=filtered,
        gradient=gradient,
        curvature=2 * beta[2],
        mode=mode,
        uncertainty=uncertainty,
    )
    return new_state, output


class BayesQuadraticPersonalizer(base.Personalizer):
    """The Bayesian quadratic-map personalizer for one patient (the `base.Personalizer` API).

    >>> p = BayesQuadraticPersonalizer()
    >>> p.theta                                    # the first reach is at θ_0
    1.0
    >>> next_theta = p.update(142.0)               # the score of that reach
    >>> p.last.uncertainty                         # posterior sd of θ*, θ units  # doctest: +SKIP
    """

    kind = "bayes-quadratic"
    uses_prior = True
    settings_type = BayesQuadraticSettings
    state_type = BayesQuadraticState

    @staticmethod
    def measured_at(settings: Any, state: Any, theta: np.ndarray) -> Any:
        """The next score is attributed to the θ actually applied (a held one)."""
        return dataclasses.replace(state, theta=theta)

    step = staticmethod(step)
    initial_state = staticmethod(initial_state)
    with_prior = staticmethod(with_prior)

    @staticmethod
    def next_theta(settings: BayesQuadraticSettings, state: BayesQuadraticState) -> np.ndarray:
        return state.theta
