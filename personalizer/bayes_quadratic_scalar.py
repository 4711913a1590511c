"""`bayes_quadratic` for one session, in plain Python floats: the live path's update.

The batched `bayes_quadratic.step` runs thousands of simulated sessions at once (the
benchmark), and for them numpy's per-call overhead is nothing; for the one session of a
reach it is nearly all the cost (a few hundred array calls on arrays of one). This module
is the same update written for one subject: the same equations (the batched module's
docstring; every line here names its counterpart), the same stored state, so a session can
move between the two at any reach, and the same figures to rounding (a test holds them to
1e-9 on seeded sessions).

Where plain floats would fail and numpy carries on (a division by zero, an overflow, a NaN
from absurd scores), the reach is taken by the batched step instead: both paths end in the
same state, so nothing but speed depends on which one ran.
"""

import dataclasses
import functools
import json
import math
from typing import Any, Self

import numpy as np

from personalizer import base
from personalizer import bayes_quadratic as batched
from personalizer.bayes_quadratic import BayesQuadraticPersonalizer, BayesQuadraticSettings

_C, _G, _Q, _K = range(4)


@functools.cache
def _samples(samples: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    z1, z2 = batched._normal_samples(samples)
    return tuple(z1.tolist()), tuple(z2.tolist())


@functools.cache
def _quasi_normal(m: int) -> float:
    return batched._quasi_normal(m)


def _clip(value: float, low: float, high: float) -> float:
    return min(max(value, low), high)


def _mix(weights: list[float], values: list[float]) -> float:
    out = weights[0] * values[0]
    for k in range(1, len(weights)):
        out = out + weights[k] * values[k]
    return out


def _change_costs(s: BayesQuadraticSettings, weights: list[float], st: dict[str, Any]) -> bool:
    """`batched._change_costs` for one subject, from the state before the reach."""
    mean = spread = 0.0
    for weight, m, c in zip(weights, st["mean"], st["cov"], strict=True):
        mean += weight * m[_K]
        spread += weight * (c[_K][_K] + m[_K] * m[_K])
    return mean < -s.change_cost_gate * math.sqrt(max(spread - mean * mean, 0.0))


def _weights(log_evidence: list[float]) -> list[float]:
    top = max(log_evidence)
    evidence = [math.exp(e - top) for e in log_evidence]
    total = evidence[0]
    for e in evidence[1:]:
        total = total + e
    return [e / total for e in evidence]


def _mixed(weights: list[float], mean: list[list[float]]) -> tuple[float, float, float]:
    """Σ_k π_k β_k of the constant, g and q (`_mix` of each, in its order, in one pass)."""
    w, m = weights[0], mean[0]
    c0, g0, q0 = w * m[0], w * m[_G], w * m[_Q]
    for k in range(1, len(weights)):
        w, m = weights[k], mean[k]
        c0, g0, q0 = c0 + w * m[0], g0 + w * m[_G], q0 + w * m[_Q]
    return c0, g0, q0


def _estimate(
    s: BayesQuadraticSettings,
    mean: list[list[float]],
    cov: list[Any],
    weights: list[float],
    g0: float,
    q0: float,
) -> tuple[float, float]:
    """`batched._estimate` for one subject, from the mixed g and q (`_mixed`)."""
    vgg = vgq = vqq = 0.0
    for k, (w, m, c) in enumerate(zip(weights, mean, cov, strict=True)):
        dg, dq = m[_G] - g0, m[_Q] - q0
        row = c[1]
        gg, gq, qq = w * (row[1] + dg * dg), w * (row[2] + dg * dq), w * (c[2][2] + dq * dq)
        # `_mix`'s sums: the first candidate's term itself, then the others added in turn
        vgg, vgq, vqq = (gg, gq, qq) if k == 0 else (vgg + gg, vgq + gq, vqq + qq)
    r = (s.theta_max - s.theta_min) / 2
    mid = (s.theta_min + s.theta_max) / 2
    if q0 < 0 and q0 * q0 > batched._SURE**2 * vqq:
        x_hat = -0.5 * (g0 / q0 - vgq / (q0 * q0) + g0 * vqq / (q0 * q0 * q0))
        ratio = g0 / q0
        var = 0.25 * (vgg - 2 * ratio * vgq + ratio * ratio * vqq) / (q0 * q0)
        if abs(x_hat) + batched._SURE * math.sqrt(max(var, 0.0)) < r:
            return x_hat + mid, math.sqrt(max(var, 0.0))
    x_hat, var = _sampled(s, g0, q0, vgg, vgq, vqq)
    return x_hat + mid, math.sqrt(max(var, 0.0))


def _sampled(
    s: BayesQuadraticSettings, g0: float, q0: float, vgg: float, vgq: float, vqq: float
) -> tuple[float, float]:
    """`batched._sampled` for one subject."""
    z1, z2 = _samples(s.samples)
    l11 = math.sqrt(max(vgg, 1e-12))
    l21 = vgq / l11
    l22 = math.sqrt(max(vqq - l21 * l21, 1e-12))
    r = (s.theta_max - s.theta_min) / 2
    a1, a2, a0 = -2 * l21, -2 * l22, -2 * q0
    wide_r = 2 * r
    argmax, inside = [], []
    for u, v in zip(z1, z2, strict=True):  # (the clips written out: this loop is the hot one)
        x = l11 * u + g0
        curvature = a1 * u + a2 * v + a0
        # q ≥ 0: the bound on g's side (a 0/0 on the lower one, where fmax puts a NaN)
        if curvature > 0:
            x = x / curvature
            x = wide_r if x > wide_r else (-wide_r if x < -wide_r else x)
        else:
            x = wide_r if x > 0 else -wide_r
        argmax.append(x)
        inside.append(r if x > r else (-r if x < -r else x))
    # exactly rounded sums: all samples on a bound give the bound itself, as numpy's do
    n = len(argmax)
    x_hat = math.fsum(inside) / n
    wide, square = math.fsum(argmax) / n, math.fsum(x * x for x in argmax) / n
    return x_hat, square - 2 * x_hat * wide + x_hat * x_hat


def _moved(
    s: BayesQuadraticSettings, mean: list[float], size: float, mid: float
) -> tuple[float, float]:
    """`batched._moved` for one candidate."""
    q = min(mean[_Q], -batched._DRIFT_CURVATURE)
    d1 = -2 * q * size
    return _clip(mean[_G] / (2 * q), -(s.theta_max - mid), -(s.theta_min - mid)) * d1, d1


def _learn(
    s: BayesQuadraticSettings, st: dict[str, Any], theta: float, y: float, first: bool, reach: int
):
    """`batched._learn` for one subject: `st` (the stored state's form) told reach `reach`."""
    d, mid = s.relative_degree, (s.theta_min + s.theta_max) / 2
    history = st["history"]
    x_old = history[d] - mid
    new_history = [theta, *history[:-1]]
    novelty = s.novelty_decay * st["novelty"] + abs(theta - history[0]) / s.max_step
    x = new_history[d] - mid
    x_square, x_old_square = x * x, x_old * x_old
    cusum = st["cusum"]
    if not first:
        level = max(cusum) / s.change_threshold
        size = s.drift + s.change_drift * max(2 * level - 1, 0.0)
        # `_moved`'s clip of the vertex, for every candidate
        low, high = -(s.theta_max - mid), -(s.theta_min - mid)
    nu = s.outlier_dof
    gaussian = math.isinf(nu)
    efficiency = batched._gaussian_efficiency(nu)
    early = max(0.0, 1 - reach / s.learning_reaches)
    noisier = (1 + s.learning_weight * early * early) ** 2
    prior_noise = s.sigma_weight * s.sigma_0**2
    sigma_weight = s.sigma_weight
    old_evidence, old_noise, old_weight = st["log_evidence"], st["noise_sum"], st["weight_sum"]
    prior_weights = _weights(old_evidence)
    lagged, means, covs, errors, variances = [], [], [], [], []
    log_evidence, noise_sums, weight_sums = [], [], []
    candidates = zip(
        s.lag_pole,
        s.lag_feedthrough,
        st["lagged"],
        st["mean"],
        st["cov"],
        old_evidence,
        old_noise,
        old_weight,
        strict=True,
    )
    # one candidate at a time, the 4 × 4 arithmetic written out (the hot loop of a reach)
    for pole, gamma, (r_lin, r_sq), m, cov, evidence, noise_sum, weight_sum in candidates:
        rest, fed = 1 - pole, 1 - gamma
        slow_linear = pole * r_lin + rest * x_old
        slow_square = pole * r_sq + rest * x_old_square
        lagged.append([slow_linear, slow_square])
        p1 = gamma * x + fed * slow_linear
        p2 = gamma * x_square + fed * slow_square
        p3 = novelty
        m0, m1, m2, m3 = m
        (c00, c01, c02, c03), (c10, c11, c12, c13), (c20, c21, c22, c23), (c30, c31, c32, c33) = cov
        if not first:  # `_moved`: the drift's move of the vertex, written out
            q = min(m2, -batched._DRIFT_CURVATURE)
            d1 = -2 * q * size
            vertex = m1 / (2 * q)
            vertex = low if low > vertex else vertex
            d0 = (high if high < vertex else vertex) * d1
            c00 = c00 + d0 * d0
            c01 = c10 = c01 + d0 * d1
            c11 = c11 + d1 * d1
        sigma2 = (prior_noise + noise_sum) / (sigma_weight + weight_sum) / efficiency
        q0 = c00 + c01 * p1 + c02 * p2 + c03 * p3
        q1 = c10 + c11 * p1 + c12 * p2 + c13 * p3
        q2 = c20 + c21 * p1 + c22 * p2 + c23 * p3
        q3 = c30 + c31 * p1 + c32 * p2 + c33 * p3
        spread = q0 + q1 * p1 + q2 * p2 + q3 * p3
        error = y - (m0 + m1 * p1 + m2 * p2 + m3 * p3)
        learnt = sigma2
        sigma2 = sigma2 * noisier
        variance = sigma2 + spread
        z2 = min(error * error / variance, batched._SCORE_LIMIT)
        if gaussian:
            weight, log_density = 1.0, -0.5 * math.log(variance) - 0.5 * z2
        else:
            weight = (nu + 1) / (nu + z2)
            log_density = -0.5 * math.log(variance) - 0.5 * (nu + 1) * math.log1p(z2 / nu)
        log_evidence.append(evidence + log_density if not first else evidence)
        innovation = sigma2 / weight + spread
        g0, g1, g2, g3 = q0 / innovation, q1 / innovation, q2 / innovation, q3 / innovation
        means.append([m0 + g0 * error, m1 + g1 * error, m2 + g2 * error, m3 + g3 * error])
        u01, u02, u03 = c01 - q0 * g1, c02 - q0 * g2, c03 - q0 * g3
        u12, u13, u23 = c12 - q1 * g2, c13 - q1 * g3, c23 - q2 * g3
        covs.append(
            [
                [c00 - q0 * g0, u01, u02, u03],
                [u01, c11 - q1 * g1, u12, u13],
                [u02, u12, c22 - q2 * g2, u23],
                [u03, u13, u23, c33 - q3 * g3],
            ]
        )
        errors.append(error)
        variances.append(variance)
        noise_sums.append(noise_sum + weight * z2 * learnt)
        weight_sums.append(weight_sum + weight)
    z = _clip(_mix(prior_weights, errors) / math.sqrt(_mix(prior_weights, variances)), -3, 3)
    misfit = st["misfit"]
    if not first:
        misfit = misfit + batched._MISFIT_RATE * (z * z - misfit)
        z = z / math.sqrt(misfit)
        k_c = s.change_allowance
        cusum = [max(cusum[0] + z - k_c, 0.0), max(cusum[1] - z - k_c, 0.0)]
        if not st["uncertainty"] < s.change_gate:
            cusum = [0.0, 0.0]
        elif cusum[0] > 0 and s.change_cost_gate > 0 and _change_costs(s, prior_weights, st):
            cusum[0] = 0.0
    if max(cusum) > s.change_threshold:
        for m, c in zip(means, covs, strict=True):
            d0, d1 = _moved(s, m, s.change_jump, mid)
            c[0][0] += d0 * d0
            c[0][1] += d0 * d1
            c[1][0] = c[0][1]
            c[1][1] += d1 * d1
        cusum = [0.0, 0.0]
    return st | {
        "history": new_history,
        "lagged": lagged,
        "novelty": novelty,
        "mean": means,
        "cov": covs,
        "noise_sum": noise_sums,
        "weight_sum": weight_sums,
        "log_evidence": log_evidence,
        "cusum": cusum,
        "misfit": misfit,
    }


def _standardised(score: float, ref: float, unit: float) -> float:
    return _clip((score - ref) / unit, -batched._SCORE_LIMIT, batched._SCORE_LIMIT)


def _score_unit(scores: list[float]) -> float:
    mean = sum(scores) / len(scores)
    unit = math.sqrt(sum((v - mean) * (v - mean) for v in scores) / (len(scores) - 1))
    return unit if math.isfinite(unit) and unit > 0 else 1.0


def learn(s: BayesQuadraticSettings, st: dict[str, Any], score: float):
    """The model part of `batched.step` for one subject: (the model told the reach, with
    the first reaches, S and J_1; θ̂; its sd; the filtered score, gradient and curvature)."""
    i, theta = st["iteration"], st["theta"]
    n_s = s.unit_reaches
    score_ref = score if i == 1 else st["score_ref"]
    first, unit, model = st["first"], st["unit"], st
    if i <= n_s:
        first = [list(pair) for pair in first]
        first[i - 1] = [theta, score]
    if i == n_s:
        unit = _score_unit([pair[1] for pair in first])
        for j in range(n_s):
            y = _standardised(first[j][1], score_ref, unit)
            model = _learn(s, model, first[j][0], y, j == 0, j + 1)
    elif i > n_s:
        model = _learn(s, model, theta, _standardised(score, score_ref, unit), False, i)
    weights = _weights(model["log_evidence"])
    mixed = _mixed(weights, model["mean"])
    theta_hat, uncertainty = _estimate(s, model["mean"], model["cov"], weights, *mixed[1:])
    if not (math.isfinite(theta_hat) and math.isfinite(uncertainty)):
        raise ArithmeticError("a non-finite estimate: the batched step holds the estimate")
    beta = [c * unit for c in mixed]
    x = theta - (s.theta_min + s.theta_max) / 2
    gradient = beta[1] + 2 * beta[2] * x
    filtered = score_ref + beta[0] + (beta[1] + beta[2] * x) * x
    model = model | {"first": first, "unit": unit, "score_ref": score_ref}
    return model, theta_hat, uncertainty, (filtered, gradient, 2 * beta[2])


def move(
    s: BayesQuadraticSettings,
    st: dict[str, Any],
    theta_hat: float,
    uncertainty: float,
    wide: bool = True,
):
    """`batched.move` for one subject: the target, the probe centre, the next θ, the mode."""
    i, a, max_step = st["iteration"], s.dither_amplitude, s.max_step
    theta = st["theta"]
    lo, hi = s.theta_min + a, s.theta_max - a
    holding = i <= s.init_iterations
    target = st["target"]
    draw = i - s.init_iterations - 1
    if not holding and draw % s.explore_hold == 0:
        z = _quasi_normal(draw // s.explore_hold)
        spread = max(uncertainty, s.explore_floor)
        offset = s.explore_scale * spread * z
        if z and s.wide_probe > 0 and i >= s.wide_from:
            kept = not wide or (
                s.change_cost_gate > 0 and _change_costs(s, _weights(st["log_evidence"]), st)
            )
            offset = math.copysign(abs(offset) if kept else max(abs(offset), s.wide_probe), z)
        target = _clip(theta_hat + _clip(offset, -s.explore_cap, s.explore_cap), lo, hi)
    centre = st["centre"]
    if not holding:
        centre = _clip(
            centre + s.optimizer_gain * (target - centre), centre - max_step, centre + max_step
        )
        centre = _clip(_clip(centre, theta - max_step, theta + max_step), lo, hi)
    probe = 0.0 if holding else a * math.sin(s.omega_o * (i + 1))
    next_theta = _clip(centre + probe, theta - max_step, theta + max_step)
    next_theta = _clip(next_theta, s.theta_min, s.theta_max)
    mode = "init" if holding else ("explore" if abs(target - theta_hat) > a else "exploit")
    return target, centre, next_theta, mode


def step(s: BayesQuadraticSettings, st: dict[str, Any], score: float):
    """`batched.step` for one subject: (the state after the reach, `base.StepResult`)."""
    model, theta_hat, uncertainty, (filtered, gradient, curvature) = learn(s, st, score)
    target, centre, next_theta, mode = move(s, st, theta_hat, uncertainty)
    after = model | {
        "iteration": st["iteration"] + 1,
        "theta": next_theta,
        "theta_hat": theta_hat,
        "uncertainty": uncertainty,
        "centre": centre,
        "target": target,
    }
    result = base.StepResult(
        theta=next_theta,
        theta_hat=theta_hat,
        filtered_score=filtered,
        gradient=gradient,
        curvature=curvature,
        mode=mode,
        uncertainty=uncertainty,
    )
    return after, result


_SETTINGS: dict[tuple[type, Any, str], Any] = {}
"""(algorithm, kind, the settings as JSON): the settings made of them, bounded."""


def _settings(batched: type[BayesQuadraticPersonalizer], state: dict[str, Any]) -> Any:
    """`batched.settings_of(state)`, made and checked once for each distinct settings (they
    are frozen; a live path resumes the same few tunings' settings every reach)."""
    try:  # the JSON text tells 8 from 8.0 and true from 1, as the settings' checks do
        key = (batched, state.get("kind"), json.dumps(state["settings"]))
    except (TypeError, ValueError):  # not JSON: made (and refused) as it is
        return batched.settings_of(state)
    made = _SETTINGS.get(key)
    if made is None:
        made = batched.settings_of(state)
        if len(_SETTINGS) >= 256:
            _SETTINGS.clear()
        _SETTINGS[key] = made
    return made


@functools.cache
def _state_fields(state_type: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(state_type))


def _stored(value: Any) -> Any:
    """A stored state's value as the batched round trip (one subject's array, `tolist`)
    leaves it: as it is where JSON holds it (a number, a list of numbers or of such lists, as
    a state is stored; numpy's round trip gives it back equal), through numpy otherwise."""
    if type(value) in (float, int, bool, list):
        return value
    return np.array([value])[0].tolist()


class ScalarBayesQuadratic:
    """`BayesQuadraticPersonalizer`'s API for one session, on the scalar update: the state
    is held in its stored form (`changing_state`), so storing it needs no conversion."""

    kind = BayesQuadraticPersonalizer.kind
    batched: type[BayesQuadraticPersonalizer] = BayesQuadraticPersonalizer
    """The batched algorithm this is the scalar update of (its state, its fallback)."""
    step = staticmethod(step)

    def __init__(self, settings: BayesQuadraticSettings, state: dict[str, Any]) -> None:
        self.settings = settings
        self._state = state
        self.last: base.StepResult | None = None

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> Self:
        """As the batched algorithm's `from_state` then `changing_state` (the same stored
        state, the same errors), without the round trip through numpy where a value is one
        it leaves as it was, and with the settings checked once (`_settings`)."""
        fields = _state_fields(cls.batched.state_type)
        return cls(_settings(cls.batched, state), {name: _stored(state[name]) for name in fields})

    @property
    def theta(self) -> float:
        return self._state["theta"]

    @property
    def theta_hat(self) -> float:
        return self._state["theta_hat"]

    @property
    def iteration(self) -> int:
        return self._state["iteration"]

    @property
    def changing_state(self) -> dict[str, Any]:
        return self._state

    @property
    def state(self) -> dict[str, Any]:
        return {"kind": self.kind, "settings": dataclasses.asdict(self.settings), **self._state}

    def update(self, score: float, theta: float | None = None) -> float:
        """As `base.Personalizer.update`."""
        if isinstance(score, bool) or not isinstance(score, (int, float)):
            raise ValueError(f"a score must be a finite number, got {score!r}")
        if not math.isfinite(score):
            raise ValueError(f"a score must be a finite number, got {score!r}")
        st = self._state
        if theta is not None:
            s = self.settings
            if not (math.isfinite(theta) and s.theta_min <= theta <= s.theta_max):
                raise ValueError(f"theta {theta!r} is outside the safe range")
            st = st | {"theta": float(theta)}
        try:
            self._state, self.last = type(self).step(self.settings, st, float(score))
        except (ArithmeticError, ValueError):  # math's domain errors: numpy carries on
            self._batched_update(st, float(score))
        return self.last.theta

    def _batched_update(self, st: dict[str, Any], score: float) -> None:
        p = self.batched.from_state(
            {"kind": self.kind, "settings": dataclasses.asdict(self.settings), **st}
        )
        p.update(score)
        self._state, self.last = p.changing_state, p.last
